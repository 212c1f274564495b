"""Six-degree-of-freedom dynamics of the spur gear pair (Chen & Shao 2011, section 3).

Model (paper Eqs. 21a-b and 22a-c, Fig. 10, Table 4)
----------------------------------------------------
Degrees of freedom ``q = [x_p, y_p, x_g, y_g, theta_p, theta_g]``: translations of the
pinion and the gear on their bearings (``y`` along the line of action, positive in the
direction in which the pinion pushes the gear; ``x`` perpendicular to it) and the two
rotations, each counted positive in its own sense of rotation and taken as a DEVIATION from
the nominal rotation (pinion ``Omega t``, gear ``Omega t Z1/Z2``).

* Mesh deflection along the line of action ``delta = rb1 theta_p + y_p - rb2 theta_g - y_g``;
  mesh force ``N = k(t) delta + cm d(delta)/dt`` (>= 0: the teeth cannot pull); it acts
  ``-y`` on the pinion and ``+y`` on the gear.
* In double contact each pair ``j`` carries ``N_j = (k_j / k) N`` (its own stiffness
  share; the mesh damping is split in the same proportion, ``c_j = cm k_j / k``).
* Coulomb friction ``F_j = mu N_j`` perpendicular to the line of action, reversing at the
  pitch point: before it (``s_j < s_pitch``, the pinion flank is the slower one) friction
  drives the pinion (``+x`` on the pinion, torque ``+mu N_j s_j``) and brakes the gear
  (``-x``, torque ``-mu N_j (L - s_j)``); after it the signs flip.  Arms: ``s`` on the
  pinion, ``L - s`` on the gear (``L = T1 T2``); normal force arms ``rb1``, ``rb2``.
* Torques: pinion ``Tp - N rb1 + M_pf`` (Eq. 21b), gear ``N rb2 - Tg - M_gf``; bearings
  ``k_B``, ``c_B`` in x and y (Eq. 22b).
* The stiffness, contact positions and friction sign follow the NOMINAL pinion angle
  ``Omega t`` (standard in this literature; the vibration angle is microradians).
* Driving torque (not in the paper): ``Tp = T0 - k_d theta_p - c_d dtheta_p/dt``, a speed
  controller (the PI controller of a drive seen as a torsional spring and damper to the
  nominally rotating frame), critically damped at ``drive_bandwidth_hz`` on the total
  inertia ``Jp + Jg (Z1/Z2)^2``.  Its feed-forward ``T0`` is chosen so that the pinion's
  mean angle deviation over a revolution is zero: the mean driving torque then balances the
  load plus the friction losses at the nominal speed, and the periodic steady state is
  unique.  ``T0`` is reported as :attr:`PeriodicModel.drive_torque`.

Scheme
------
Without contact loss the model is linear and periodic in the pinion revolution (LTV).  A
revolution is cut into intervals on an angle grid that contains every tooth entry, tooth
exit and pitch-point crossing (the discontinuities of ``k`` and of the friction sign), so
that the coefficients are smooth inside each interval.  Each interval gets an exact-form
exponential propagator: fourth-order Magnus (two Gauss points, one commutator) on the
affine system, evaluated with ``scipy.linalg.expm`` batched over the intervals.  Their
product is the monodromy matrix ``M``; the periodic steady state is ``z0 = (I - M)^-1 eta``
(the run starts in it: no start-up transient).  After a parameter change the state is
carried over and written as the new periodic orbit plus a homogeneous transient, propagated
with block-local products of the interval propagators (each revolution with a transient is
computed as one block) and dropped once negligible (about 1 s, the controller mode).

Outputs are linear in the state.  When the samples per revolution are an integer (2000 rpm
at 51.2 kHz: 1536) the grid is aligned with the samples and each channel of the periodic
orbit is a table replayed by index.  Otherwise each channel is a cubic Hermite polynomial
per interval (value and time derivative at both ends, one-sided at the discontinuities)
evaluated at the sample angles.

Anti-alias filter (``anti_alias_cutoff_hz``, 0 = off): the sensor channels (``*_disp``,
``*_vel``, ``*_accel``) of the periodic orbit are filtered in continuous time by an ideal
zero-phase brick-wall at the cutoff: the line spectrum of the orbit up to the cutoff order
is integrated from the Hermite polynomials (:meth:`PeriodicModel._build_filter`) and
evaluated at the sample phases (an inverse FFT table at integer samples per revolution, a
band-limited quintic table otherwise).  The deviation from the periodic orbit (transients,
contact loss) is added unfiltered.  Noise comes after the filter.

Contact loss (``N < 0`` predicted anywhere on the grid of a revolution) switches that
revolution to a piecewise integration of the true nonlinear equations: the same contact
propagators, a free-flight propagator while the teeth are apart, and the switching instant
located on the cubic Hermite interpolant of the state.  The decision is taken per
revolution (never per chunk), so the output does not depend on how it is chunked.

Conventions for the outputs: a sample that falls exactly on a discontinuity takes the value
just after it.  Units: m, m/s, m/s^2, rad, rad/s, N, N/m, s (:data:`CHANNEL_UNITS`).

Pure module: no ROS import.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, Mapping, Sequence

import numpy as np
import scipy.linalg

from .geometry import GearPair
from .params import SPECS, ParameterError, check_value, resolve

__all__ = ['CHANNELS', 'CHANNEL_UNITS', 'STATE_NAMES', 'GearDynamics', 'PeriodicModel',
           'build_model',
           'Prepared', 'Simulator', 'solve_reference']

STATE_NAMES = ('pinion_x', 'pinion_y', 'gear_x', 'gear_y', 'pinion_angle', 'gear_angle')
NQ, NX, NZ = 6, 12, 13          # DOF, state size, state size with the constant 1 appended
_TP = 4                         # index of theta_p in q

_TRANSLATIONS = ('pinion_x', 'pinion_y', 'gear_x', 'gear_y')
CHANNELS: tuple[str, ...] = ('time_s',) + tuple(
    f'{b}_{q}' for b in _TRANSLATIONS for q in ('disp', 'vel', 'accel')) + (
    'pinion_angle', 'pinion_speed', 'gear_angle', 'gear_speed', 'transmission_error',
    'mesh_force', 'mesh_stiffness')
CHANNEL_UNITS: dict[str, str] = {
    'time_s': 's', **{f'{b}_disp': 'm' for b in _TRANSLATIONS},
    **{f'{b}_vel': 'm/s' for b in _TRANSLATIONS}, **{f'{b}_accel': 'm/s^2' for b in _TRANSLATIONS},
    'pinion_angle': 'rad', 'pinion_speed': 'rad/s', 'gear_angle': 'rad', 'gear_speed': 'rad/s',
    'transmission_error': 'm', 'mesh_force': 'N', 'mesh_stiffness': 'N/m'}

_TWO_PI = 2.0 * math.pi
_SIDE = 1e-11        # rad: how far inside an interval its one-sided end values are taken
_SNAP = 1e-10        # rad: grid nodes closer than this to a discontinuity are moved onto it
_SEARCH = 1e-12      # rad: a sample this close below a node counts as on the node
_DROP = 1e-13        # relative size below which a transient is dropped


# -- the model ---------------------------------------------------------------------------
class GearDynamics:
    """Matrices of the 6-DOF model (Eqs. 21a-b, 22a-c) for one operating point.

    ``values``: parameter values (:mod:`gear_vib_sim.params`; defaults: Tables 2 and 4).
    ``mesh``: a mesh stiffness model with ``pair`` and ``contacts(theta)``
    (:class:`gear_vib_sim.stiffness.MeshStiffness`, built from ``values`` when None).
    ``drive_damping_ratio``: damping ratio of the speed controller (1: critical; 0 leaves a
    conservative torsional spring, used by the energy test).
    """

    def __init__(self, values: Mapping[str, Any] | None = None, mesh=None, *,
                 drive_damping_ratio: float = 1.0):
        v = resolve(values)
        self.values = v
        if mesh is None:
            from .stiffness import Crack, MeshStiffness
            mesh = MeshStiffness(GearPair.from_params(v), Crack.from_params(v))
        self.mesh = mesh
        pair = mesh.pair
        self.pair = pair
        self.rb1 = pair.pinion.base_radius
        self.rb2 = pair.gear.base_radius
        self.line_length = pair.line_length
        self.s_pitch = pair.s_pitch
        self.ratio = pair.pinion.teeth / pair.gear.teeth      # gear speed / pinion speed
        self.omega = v['pinion_speed_rpm'] * _TWO_PI / 60.0
        jp, jg = v['pinion_inertia_kgm2'], v['gear_inertia_kgm2']
        mp, mg = v['pinion_mass_kg'], v['gear_mass_kg']
        self.mass = np.array([mp, mp, mg, mg, jp, jg])
        j_total = jp + jg * self.ratio ** 2
        w_c = _TWO_PI * v['drive_bandwidth_hz']
        self.drive_stiffness = j_total * w_c ** 2
        self.drive_damping = 2.0 * drive_damping_ratio * j_total * w_c
        kp, kg = v['pinion_bearing_stiffness_n_per_m'], v['gear_bearing_stiffness_n_per_m']
        cp, cg = v['pinion_bearing_damping_ns_per_m'], v['gear_bearing_damping_ns_per_m']
        self.stiffness_diag = np.array([kp, kp, kg, kg, self.drive_stiffness, 0.0])
        self.damping_diag = np.array([cp, cp, cg, cg, self.drive_damping, 0.0])
        self.mu = v['friction_coeff']
        self.cm = v['mesh_damping_ns_per_m']
        self.load = v['load_torque_nm']
        rb1, rb2 = self.rb1, self.rb2
        self.g = np.array([0.0, 1.0, 0.0, -1.0, rb1, -rb2])      # delta = g . q
        self.h0 = np.array([0.0, -1.0, 0.0, 1.0, -rb1, rb2])     # generalised N direction
        self.hx = np.array([1.0, 0.0, -1.0, 0.0, 0.0, 0.0])      # friction force (x)
        self.hp = np.array([0.0, 0.0, 0.0, 0.0, 1.0, 0.0])       # friction moment, pinion
        self.hg = np.array([0.0, 0.0, 0.0, 0.0, 0.0, -1.0])      # friction moment, gear
        # scaling for expm: ell metres of displacement, omega_ref for velocities
        self._ell = 1e-5
        self._wref = math.sqrt(max(kp / mp, kg / mg))
        pos = np.array([1.0, 1.0, 1.0, 1.0, rb1, rb2]) / self._ell
        self.scale = np.concatenate([pos, pos / self._wref])

    # -- mesh terms ------------------------------------------------------------------
    def mesh_terms(self, phi) -> np.ndarray:
        """(k, Lx, Lp, Lg) at nominal pinion angles ``phi``: stack of shape phi.shape + (4,).

        k = sum k_j; with w_j = k_j / k and lambda_j = +1 before the pitch point, -1 after:
        Lx = sum w_j lambda_j, Lp = sum w_j lambda_j s_j, Lg = sum w_j lambda_j (L - s_j),
        so that the friction force is mu N Lx and its moments mu N Lp, mu N Lg (Eq. 21b).
        """
        s, k, _ = self.mesh.contacts(np.asarray(phi, dtype=float))
        ktot = k.sum(axis=-1)
        lw = np.where(s < self.s_pitch, 1.0, -1.0) * k / np.where(ktot > 0, ktot, 1.0)[..., None]
        return np.stack([ktot, lw.sum(-1), (lw * s).sum(-1),
                         (lw * (self.line_length - s)).sum(-1)], axis=-1)

    def mesh_vector(self, terms) -> np.ndarray:
        """Generalised direction h of the mesh force N: rows of Eqs. 21b and 22b."""
        t = np.asarray(terms)
        return (self.h0 + self.mu * (t[..., 1, None] * self.hx + t[..., 2, None] * self.hp
                                     + t[..., 3, None] * self.hg))

    def system_matrix(self, terms, contact=True, drive_torque: float | None = None):
        """First-order matrix A of z' = A z, z = [q, q', 1] (Eqs. 21a-b and 22a-c).

        ``terms``: (..., 4) from :meth:`mesh_terms`.  ``contact``: False (or a boolean
        array) drops the mesh force (teeth apart).  ``drive_torque`` None appends a 14th
        column for a unit feed-forward torque T0 on the pinion (used to solve for T0).
        """
        t = np.asarray(terms, dtype=float)
        shape = t.shape[:-1]
        n = NZ if drive_torque is not None else NZ + 1
        a = np.zeros(shape + (n, n))
        idx = np.arange(NQ)
        a[..., idx, NQ + idx] = 1.0
        minv = 1.0 / self.mass
        a[..., NQ + idx, idx] = -self.stiffness_diag * minv
        a[..., NQ + idx, NQ + idx] = -self.damping_diag * minv
        on = np.asarray(contact, dtype=float)
        hm = self.mesh_vector(t) * minv * on[..., None]
        a[..., NQ:NX, :NQ] += hm[..., :, None] * (t[..., 0, None, None] * self.g)
        a[..., NQ:NX, NQ:NX] += hm[..., :, None] * (self.cm * self.g)
        a[..., NQ + 5, NX] = -self.load * minv[5]
        if drive_torque is None:
            a[..., NQ + _TP, NZ] = minv[_TP]
        else:
            a[..., NQ + _TP, NX] += drive_torque * minv[_TP]
        return a

    def system_matrix_rate(self, terms, rates) -> np.ndarray:
        """dA/dt for the mesh terms and their time derivatives ``rates`` (..., 4)."""
        t, r = np.asarray(terms), np.asarray(rates)
        da = np.zeros(t.shape[:-1] + (NZ, NZ))
        minv = 1.0 / self.mass
        hm = self.mesh_vector(t) * minv
        hd = self.mu * (r[..., 1, None] * self.hx + r[..., 2, None] * self.hp
                        + r[..., 3, None] * self.hg) * minv
        da[..., NQ:NX, :NQ] = (hd[..., :, None] * (t[..., 0, None, None] * self.g)
                               + hm[..., :, None] * (r[..., 0, None, None] * self.g))
        da[..., NQ:NX, NQ:NX] = hd[..., :, None] * (self.cm * self.g)
        return da

    def mesh_force_row(self, terms) -> np.ndarray:
        """Row n with N_candidate = n . z = k delta + cm delta' (the N of Eq. 22b if >= 0)."""
        t = np.asarray(terms)
        row = np.zeros(t.shape[:-1] + (NZ,))
        row[..., :NQ] = t[..., 0, None] * self.g
        row[..., NQ:NX] = self.cm * self.g
        return row

    def rhs(self, phi: float, x: np.ndarray) -> np.ndarray:
        """x' for the true nonlinear model (N = max(0, k delta + cm delta'), Eqs. 21-22)
        at nominal pinion angle ``phi`` (any real) and state x (12,)."""
        terms = self.mesh_terms(phi)
        q, qd = x[:NQ], x[NQ:]
        n = max(0.0, terms[0] * (self.g @ q) + self.cm * (self.g @ qd))
        f = -self.stiffness_diag * q - self.damping_diag * qd + n * self.mesh_vector(terms)
        f[_TP] += self.drive_torque_ff
        f[5] -= self.load
        return np.concatenate([qd, f / self.mass])

    drive_torque_ff = 0.0       # set by PeriodicModel (T0) for rhs()

    def discontinuities(self) -> np.ndarray:
        """Pinion angles in [0, 2 pi) of tooth entry, pitch-point crossing and tooth exit."""
        pr = self.pair
        rb1 = self.rb1
        step = pr.mesh_period_angle
        offs = [0.0, (pr.s_pitch - pr.s_start) / rb1, (pr.s_end - pr.s_start) / rb1]
        ang = (np.arange(pr.pinion.teeth)[:, None] * step + np.array(offs)).ravel()
        return np.unique(np.mod(ang, _TWO_PI))

    def natural_frequency_max(self) -> float:
        """Largest undamped natural frequency (rad/s) at the mean mesh stiffness."""
        phi = np.linspace(0.0, _TWO_PI, 720, endpoint=False)
        k = float(self.mesh_terms(phi)[:, 0].mean())
        kmat = np.diag(self.stiffness_diag) + k * np.outer(self.g, self.g)
        w2 = scipy.linalg.eigh(kmat, np.diag(self.mass), eigvals_only=True)
        return math.sqrt(max(w2.max(), 0.0))

    def energy(self, x, terms=None) -> np.ndarray:
        """Kinetic + elastic energy (bearings, drive spring, mesh k delta_+^2 / 2), J."""
        x = np.asarray(x)
        q, qd = x[..., :NQ], x[..., NQ:NX]
        e = 0.5 * (self.mass * qd ** 2).sum(-1) + 0.5 * (self.stiffness_diag * q ** 2).sum(-1)
        if terms is not None:
            d = np.maximum(q @ self.g, 0.0)
            e = e + 0.5 * np.asarray(terms)[..., 0] * d ** 2
        return e


# -- output rows -------------------------------------------------------------------------
def _state_channels(channels: Sequence[str]) -> list[str]:
    return [c for c in channels if c != 'time_s']


def _channel_rows(dyn: GearDynamics, names, a, terms, contact=True, da=None, rates=None):
    """Rows C (..., n_ch, NZ) with channel = C z (angles and speeds without their nominal
    part), and dC/dt when ``da``/``rates`` are given."""
    shape = a.shape[:-2]
    c = np.zeros(shape + (len(names), NZ))
    dc = None if da is None else np.zeros_like(c)
    on = np.asarray(contact, dtype=float)
    for i, name in enumerate(names):
        if name.endswith(('_disp', '_vel', '_accel')):
            body, kind = name.rsplit('_', 1)
            j = _TRANSLATIONS.index(body)
            if kind == 'disp':
                c[..., i, j] = 1.0
            elif kind == 'vel':
                c[..., i, NQ + j] = 1.0
            else:
                c[..., i, :] = a[..., NQ + j, :NZ]
                if dc is not None:
                    dc[..., i, :] = da[..., NQ + j, :NZ]
        elif name == 'pinion_angle':
            c[..., i, 4] = 1.0
        elif name == 'gear_angle':
            c[..., i, 5] = 1.0
        elif name == 'pinion_speed':
            c[..., i, NQ + 4] = 1.0
        elif name == 'gear_speed':
            c[..., i, NQ + 5] = 1.0
        elif name == 'transmission_error':
            c[..., i, :NQ] = dyn.g
        elif name == 'mesh_force':
            c[..., i, :] = dyn.mesh_force_row(terms) * on[..., None]
            if dc is not None:
                dc[..., i, :NQ] = np.asarray(rates)[..., 0, None] * dyn.g
        elif name == 'mesh_stiffness':
            c[..., i, NX] = np.asarray(terms)[..., 0] * on
            if dc is not None:
                dc[..., i, NX] = np.asarray(rates)[..., 0]
        else:
            raise ParameterError('channels', f'unknown channel {name!r}; known: '
                                             f'{", ".join(CHANNELS)}')
    return c if dc is None else (c, dc)


def _expm_scaled(dyn: GearDynamics, omegas: np.ndarray) -> np.ndarray:
    """expm of a batch of (n, m, m) exponents, balanced by the state scaling first."""
    m = omegas.shape[-1]
    d = np.concatenate([dyn.scale, np.ones(m - NX)])
    scaled = omegas * d[:, None] / d[None, :]
    out = scipy.linalg.expm(scaled)
    return out / d[:, None] * d[None, :]


_G1, _G2 = 0.5 - math.sqrt(3) / 6, 0.5 + math.sqrt(3) / 6


def _magnus(dyn: GearDynamics, phi0, phi1, contact=True, drive_torque=None) -> np.ndarray:
    """Propagators over [phi0, phi1] (arrays): fourth-order Magnus, two Gauss points
    (Eqs. 21-22 as z' = A(t) z with the coefficients smooth inside each interval)."""
    phi0, phi1 = np.asarray(phi0, dtype=float), np.asarray(phi1, dtype=float)
    dphi = phi1 - phi0
    h = dphi / dyn.omega
    t1 = dyn.mesh_terms(phi0 + _G1 * dphi)
    t2 = dyn.mesh_terms(phi0 + _G2 * dphi)
    a1 = dyn.system_matrix(t1, contact, drive_torque)
    a2 = dyn.system_matrix(t2, contact, drive_torque)
    hh = h[..., None, None]
    om = 0.5 * hh * (a1 + a2) + (math.sqrt(3) / 12) * hh ** 2 * (a2 @ a1 - a1 @ a2)
    return _expm_scaled(dyn, om)


def _side_terms(dyn: GearDynamics, phi0, phi1):
    """Mesh terms and their time derivatives at the right of phi0 and the left of phi1
    (one-sided, three-point differences inside the interval)."""
    dphi = phi1 - phi0
    d = np.minimum(dphi / 4.0, 1e-5)
    pts = np.stack([phi0 + _SIDE, phi0 + _SIDE + d, phi0 + _SIDE + 2 * d,
                    phi1 - _SIDE, phi1 - _SIDE - d, phi1 - _SIDE - 2 * d], axis=-1)
    t = dyn.mesh_terms(pts)
    dd = (d * 2.0 / dyn.omega)[:, None]
    tl, tr = t[:, 0], t[:, 3]
    rl = (-3 * t[:, 0] + 4 * t[:, 1] - t[:, 2]) / dd
    rr = (3 * t[:, 3] - 4 * t[:, 4] + t[:, 5]) / dd
    return tl, rl, tr, rr


# -- the periodic model of one operating point --------------------------------------------
_BLOCK = 32     # intervals per block of the block-local propagator products


class PeriodicModel:
    """Propagators, periodic steady state and output tables of one operating point.

    ``dyn``: the model; ``channels``: the channels to tabulate; ``sample_rate``: Hz;
    ``phase_offset``: the pinion angle of the samples modulo the sample spacing, to align
    the grid with the samples when a revolution holds an integer number of them (None: not
    known yet, use a uniform grid); ``steps_per_period``: grid intervals per period of the
    highest natural frequency (12: about 1e-6 relative error on a sample-aligned grid).
    """

    def __init__(self, dyn: GearDynamics, channels: Sequence[str], sample_rate: float,
                 phase_offset: float | None = 0.0, steps_per_period: float = 12.0,
                 anti_alias_cutoff_hz: float = 0.0):
        self.dyn = dyn
        self.channels = _state_channels(channels)
        self.sample_rate = float(sample_rate)
        self.dphi_sample = dyn.omega / self.sample_rate
        spr = _TWO_PI / self.dphi_sample
        self.samples_per_rev = int(round(spr)) if abs(spr - round(spr)) < 1e-9 * spr else None
        w_max = dyn.natural_frequency_max()
        h_max = _TWO_PI / (steps_per_period * w_max) * dyn.omega     # rad of pinion angle
        self._build_grid(h_max, phase_offset)
        self._build_propagators()
        self._build_sides()
        self.coef = None
        self.table = self.rows_h = self.transient_basis = None
        if self.phase_offset is not None:
            self._build_sample_tables_exact()
        else:
            self._build_hermite_tables()
        self._build_filter(float(anti_alias_cutoff_hz))
        del self._psi_h                      # (K + 1, 12, 12): not worth shipping around

    # -- grid ------------------------------------------------------------------------
    def _build_grid(self, h_max: float, phase_offset: float | None) -> None:
        dyn = self.dyn
        if self.samples_per_rev is not None and phase_offset is not None:
            p = self.samples_per_rev
            sub = max(1, int(math.ceil(self.dphi_sample / h_max)))
            base = phase_offset + self.dphi_sample * np.arange(p * sub) / sub
            self.phase_offset, self.substeps = float(phase_offset), sub
            self._base = (float(phase_offset), self.dphi_sample / sub, p * sub)
        else:
            n = max(8, int(math.ceil(_TWO_PI / h_max)))
            base = _TWO_PI * np.arange(n) / n
            self.phase_offset, self.substeps = None, None
            self._base = (0.0, _TWO_PI / n, n)
        disc = dyn.discontinuities()
        j = np.searchsorted(disc, base)
        for cand in (np.clip(j - 1, 0, len(disc) - 1), np.clip(j, 0, len(disc) - 1)):
            base = np.where(np.abs(base - disc[cand]) < _SNAP, disc[cand], base)
        nodes = np.unique(np.concatenate([base, disc, [0.0, _TWO_PI]]))
        nodes = nodes[(nodes >= 0.0) & (nodes <= _TWO_PI)]
        nodes = nodes[np.concatenate([[True], np.diff(nodes) > _SNAP])]
        nodes[-1] = _TWO_PI
        self.nodes = nodes
        self.n_int = len(nodes) - 1
        self.dt = np.diff(nodes) / dyn.omega
        self.inv_dphi = 1.0 / np.diff(nodes)

    # -- propagators and the periodic orbit --------------------------------------------
    def _build_propagators(self) -> None:
        """Magnus propagators per interval, the monodromy matrix, the periodic orbit
        z0 = (I - M)^-1 eta, and T0 such that the pinion's mean angle deviation is zero."""
        k = self.n_int
        phi14 = _magnus(self.dyn, self.nodes[:-1], self.nodes[1:], True, None)
        psi = np.empty((k + 1, NZ + 1, NZ + 1))
        psi[0] = np.eye(NZ + 1)
        for i in range(k):
            psi[i + 1] = phi14[i] @ psi[i]
        mono = psi[-1, :NX, :NX]
        lhs = np.eye(NX) - mono
        za = psi[:, :NX, :NX] @ np.linalg.solve(lhs, psi[-1, :NX, NX]) + psi[:, :NX, NX]
        zb = psi[:, :NX, :NX] @ np.linalg.solve(lhs, psi[-1, :NX, NZ]) + psi[:, :NX, NZ]

        def mean_angle(z):     # Hermite quadrature of theta_p over the revolution
            y, yd = z[:, _TP], z[:, NQ + _TP]
            return float(np.sum(self.dt / 2 * (y[:-1] + y[1:])
                                + self.dt ** 2 / 12 * (yd[:-1] - yd[1:]))) / self.dt.sum()

        t0 = -mean_angle(za) / mean_angle(zb)
        self.drive_torque = t0
        self.dyn.drive_torque_ff = t0
        self.phi = phi14[:, :NZ, :NZ].copy()
        self.phi[:, :NZ, NX] += t0 * phi14[:, :NZ, NZ]
        self.phi_h = np.ascontiguousarray(self.phi[:, :NX, :NX])
        self.monodromy = mono.copy()
        self.floquet_max = float(np.max(np.abs(np.linalg.eigvals(mono))))
        z = np.empty((k + 1, NZ))
        z[:, :NX] = za + t0 * zb
        z[:, NX] = 1.0
        self.z = z
        # block-local products: loc[j] = Phi(node j <- node B floor(j / B)), and the block
        # transitions; transients are propagated with O(K / B + B) small products
        loc = np.empty((k + 1, NX, NX))
        eye = np.eye(NX)
        blk = []
        for i in range(k + 1):
            if i % _BLOCK == 0:
                if i:
                    blk.append(phi14[i - 1, :NX, :NX] @ loc[i - 1])
                loc[i] = eye
            else:
                loc[i] = phi14[i - 1, :NX, :NX] @ loc[i - 1]
        self.loc = loc
        self.blk = np.array(blk).reshape(-1, NX, NX)
        self._psi_h = psi[:, :NX, :NX]       # for the transient bases; dropped after init

    def _build_sides(self) -> None:
        """One-sided mesh terms at the ends of each interval and the mesh force there."""
        dyn = self.dyn
        tl, rl, tr, rr = _side_terms(dyn, self.nodes[:-1], self.nodes[1:])
        self.terms_l, self.rates_l, self.terms_r, self.rates_r = tl, rl, tr, rr
        self.nrow_l, self.nrow_r = dyn.mesh_force_row(tl), dyn.mesh_force_row(tr)
        self.force_l = np.einsum('kj,kj->k', self.nrow_l, self.z[:-1])
        self.force_r = np.einsum('kj,kj->k', self.nrow_r, self.z[1:])
        self.min_force = float(min(self.force_l.min(), self.force_r.min()))
        # mesh force at both ends of every interval per unit deviation at node 0: a
        # revolution's transient keeps the teeth in contact iff force + basis @ e >= 0
        self.force_basis = np.concatenate([
            np.einsum('kj,kjl->kl', self.nrow_l[:, :NX], self._psi_h[:-1]),
            np.einsum('kj,kjl->kl', self.nrow_r[:, :NX], self._psi_h[1:])])
        self._force_both = np.concatenate([self.force_l, self.force_r])

    def transient_keeps_contact(self, e: np.ndarray) -> bool:
        """True if the trajectory with deviation e (12,) from the periodic orbit at the
        start of a revolution keeps a non-negative mesh force at every grid node of it
        (the linear time-varying model, Eq. 21 with N = k delta + c delta', holds)."""
        return float(np.min(self._force_both + self.force_basis @ e)) >= 0.0

    def transient_nodes(self, e: np.ndarray, i0: int) -> np.ndarray:
        """Homogeneous deviations at nodes i0..K from deviation e at node i0 (K-i0+1, 12)."""
        k = self.n_int
        out = np.empty((k + 1 - i0, NX))
        out[0] = e
        i = i0
        while i < k and (i + 1) % _BLOCK != 0:            # to the end of i0's block
            out[i + 1 - i0] = self.phi_h[i] @ out[i - i0]
            i += 1
        if i >= k:
            return out
        # block starts: node b * B carries the state; the other nodes of a block via loc
        i += 1
        out[i - i0] = self.phi_h[i - 1] @ out[i - 1 - i0]
        b0 = i // _BLOCK
        starts = [out[i - i0]]
        for b in range(b0, len(self.blk)):
            starts.append(self.blk[b] @ starts[-1])
        starts = np.array(starts)
        j = np.arange(i, k + 1)
        out[i - i0:] = np.einsum('jab,jb->ja', self.loc[j], starts[j // _BLOCK - b0])
        return out

    # -- output tables ----------------------------------------------------------------
    def _build_hermite_tables(self) -> None:
        """Cubic Hermite coefficients of the periodic orbit per interval and channel,
        (K, n_ch, 4), from the values and time derivatives at both (one-sided) ends."""
        dyn = self.dyn
        al = dyn.system_matrix(self.terms_l, True, self.drive_torque)
        ar = dyn.system_matrix(self.terms_r, True, self.drive_torque)
        dal = dyn.system_matrix_rate(self.terms_l, self.rates_l)
        dar = dyn.system_matrix_rate(self.terms_r, self.rates_r)
        cl, dcl = _channel_rows(dyn, self.channels, al, self.terms_l, True, dal, self.rates_l)
        cr, dcr = _channel_rows(dyn, self.channels, ar, self.terms_r, True, dar, self.rates_r)
        zl, zr = self.z[:-1], self.z[1:]
        h = self.dt[:, None]
        y0 = np.einsum('kcj,kj->kc', cl, zl)
        y1 = np.einsum('kcj,kj->kc', cr, zr)
        m0 = h * (np.einsum('kcj,kj->kc', dcl, zl)
                  + np.einsum('kcj,kj->kc', cl, np.einsum('kij,kj->ki', al, zl)))
        m1 = h * (np.einsum('kcj,kj->kc', dcr, zr)
                  + np.einsum('kcj,kj->kc', cr, np.einsum('kij,kj->ki', ar, zr)))
        coef = np.stack([y0, m0, 3 * (y1 - y0) - 2 * m0 - m1, 2 * (y0 - y1) + m0 + m1])
        self.coef = np.ascontiguousarray(coef.transpose(0, 2, 1))      # (4, n_ch, K)
        ncell = self.n_int
        cells = _TWO_PI * np.arange(ncell) / ncell
        first = np.searchsorted(self.nodes, cells + _SEARCH, side='right') - 1
        self._cell_first = np.clip(first, 0, self.n_int - 1).astype(np.intp)
        last = np.searchsorted(self.nodes, np.append(cells[1:], _TWO_PI), side='left')
        self._cell_passes = int(max(1, np.max(last - self._cell_first)))

    def _build_sample_tables_exact(self) -> None:
        """Sample-aligned tables: every sample is a grid node, its value is exact."""
        p = self.samples_per_rev
        phase = self.phase_offset + self.dphi_sample * np.arange(p)
        idx = np.searchsorted(self.nodes, phase + _SEARCH, side='right') - 1
        self.sample_node = idx
        dyn = self.dyn
        terms = self.terms_l[idx]
        a = dyn.system_matrix(terms, True, self.drive_torque)
        c = _channel_rows(dyn, self.channels, a, terms)         # (P, n_ch, NZ)
        self.table = np.ascontiguousarray(np.einsum('pcj,pj->cp', c, self.z[idx]))
        self.rows_h = np.ascontiguousarray(c[..., :NX].transpose(1, 2, 0))     # (n_ch, 12, P)
        # the samples of a revolution per unit deviation at its start (n_ch, P, 12): a
        # transient revolution is the table plus transient_basis @ e (homogeneous part of
        # Eq. 21: deviation at sample j = Psi(node of j <- node 0) e)
        self.transient_basis = np.ascontiguousarray(
            np.einsum('cjp,pjk->cpk', self.rows_h, self._psi_h[idx]))

    def sample_tables(self, phase_offset: float) -> np.ndarray | None:
        """Periodic channel table (n_ch, P) for samples at phase_offset + j dphi, or None
        if the grid is not aligned with them (then use :meth:`hermite`)."""
        if self.table is not None and abs(phase_offset - self.phase_offset) < _SNAP:
            return self.table
        return None

    def hermite(self, phase: np.ndarray, out: np.ndarray | None = None,
                coef: np.ndarray | None = None) -> np.ndarray:
        """Periodic orbit's channels at revolution phases (n,) -> (n_ch, n), into ``out``
        (unfiltered point values; ``coef``: a row subset of :attr:`coef`).

        The interval of each phase comes from a uniform cell table plus a few compares (the
        grid is uniform apart from the inserted discontinuities), cheaper than a search.
        """
        if self.coef is None:
            self._build_hermite_tables()
        ncell = len(self._cell_first)
        b = np.minimum((phase * (ncell / _TWO_PI)).astype(np.intp), ncell - 1)
        np.maximum(b, 0, out=b)
        i = self._cell_first[b]
        ps = phase + _SEARCH
        for _ in range(self._cell_passes):
            i += ps >= self.nodes[i + 1]
        u = (phase - self.nodes[i]) * self.inv_dphi[i]
        c = self.coef if coef is None else coef
        if out is None:
            out = np.empty((c.shape[1], len(phase)))
        np.multiply(c[3].take(i, axis=1), u, out=out)
        out += c[2].take(i, axis=1)
        out *= u
        out += c[1].take(i, axis=1)
        out *= u
        out += c[0].take(i, axis=1)
        return out

    # -- the anti-alias filter (continuous time, before sampling) ---------------------------
    def _build_filter(self, cutoff_hz: float) -> None:
        """Line spectrum of the sensor channels of the periodic orbit up to the cutoff.

        The ideal (zero-phase brick-wall) filter keeps shaft orders m with m f_shaft <=
        cutoff unchanged and removes the rest, so the filtered periodic orbit is the
        truncated Fourier series sum_{|m| <= M} c_m exp(i m phi).  The c_m are integrals of
        the per-interval cubic Hermite polynomials of the orbit (exact one-sided values and
        derivatives at every discontinuity, so the jumps and their 1/m tails are in them),
        computed by Gauss-Legendre quadrature per interval (exact to ~1e-14 for a cubic times
        exp(-i m phi) at the interval lengths used): an FFT over the uniform base grid plus a
        direct sum over the intervals split by a discontinuity.  The systematic low-pass of
        cubic Hermite interpolation on the uniform grid (about (m dphi)^4 / 720, 7e-5 at
        order 360 at 2000 rpm) is divided out.
        """
        self.anti_alias_cutoff_hz = cutoff_hz
        self.sensor_rows = [i for i, c in enumerate(self.channels)
                            if c.endswith(('_disp', '_vel', '_accel'))]
        self.other_rows = [i for i in range(len(self.channels)) if i not in self.sensor_rows]
        self.filtering = cutoff_hz > 0.0 and bool(self.sensor_rows)
        self.spectrum = self._fine = None
        self.orders_max = None
        if not self.filtering:
            return
        f_shaft = self.dyn.omega / _TWO_PI
        m_max = int(math.floor(cutoff_hz / f_shaft * (1.0 + 1e-12)))
        self.orders_max = m_max
        if self.coef is None:
            self._build_hermite_tables()
        self._coef_sensor = np.ascontiguousarray(self.coef[:, self.sensor_rows])
        self._coef_other = np.ascontiguousarray(self.coef[:, self.other_rows])
        self.spectrum = self._line_spectrum(self._coef_sensor, m_max)

    def _line_spectrum(self, coef: np.ndarray, m_max: int) -> np.ndarray:
        """c_m = 1/(2 pi) int_0^{2 pi} y(phi) exp(-i m phi) dphi, m = 0..m_max, of the
        piecewise cubic (4, n_ch, K) on the grid: (n_ch, m_max + 1) complex."""
        nodes, dphi = self.nodes, np.diff(self.nodes)
        phi0, delta, n_base = self._base
        n_ch = coef.shape[1]
        orders = np.arange(m_max + 1)
        ng = _gauss_points(m_max * float(dphi.max()))
        x, wg = np.polynomial.legendre.leggauss(ng)
        u, wg = 0.5 * (x + 1.0), 0.5 * wg
        y = coef[0][..., None] + u * (coef[1][..., None] + u * (
            coef[2][..., None] + u * coef[3][..., None]))                # (n_ch, K, ng)
        j = np.rint((nodes[:-1] - phi0) / delta)
        regular = ((np.abs(dphi - delta) < 1e-13)
                   & (np.abs(nodes[:-1] - (phi0 + j * delta)) < 1e-13))
        c = np.zeros((n_ch, m_max + 1), dtype=complex)
        if regular.any():           # uniform base intervals: one FFT per Gauss point
            g = np.zeros((n_ch, ng, n_base))
            g[:, :, j[regular].astype(np.intp) % n_base] = y[:, regular].transpose(0, 2, 1)
            big = np.fft.fft(g, axis=-1)[:, :, orders % n_base]          # (n_ch, ng, M+1)
            ph = np.exp(-1j * np.outer(phi0 + u * delta, orders)) * (wg * delta)[:, None]
            c += np.einsum('cgm,gm->cm', big, ph)
        irr = np.flatnonzero(~regular)
        if len(irr):                # intervals split by a discontinuity: direct sum
            pts = (nodes[irr, None] + u * dphi[irr, None]).ravel()
            yw = (y[:, irr] * (wg * dphi[irr, None])).reshape(n_ch, -1)
            step = max(1, int(4e6 // (m_max + 1)))
            for a in range(0, len(pts), step):
                e = np.exp(-1j * np.outer(pts[a:a + step], orders))
                c += yw[:, a:a + step] @ e
        c /= _TWO_PI
        if regular.any():           # the low-pass of cubic Hermite interpolation
            c /= _hermite_gain(orders * delta, u, wg)
        c[:, 0] = c[:, 0].real
        return c

    def filtered_samples(self, phase_offset: float) -> np.ndarray:
        """Filtered sensor channels (n_sensor, P) at the samples phase_offset + j dphi of
        one revolution (P samples per revolution, an integer)."""
        p = self.samples_per_rev
        m = self.orders_max
        if 2 * m >= p:
            raise ParameterError('anti_alias_cutoff_hz', 'must be below the Nyquist '
                                                         'frequency of sample_rate_hz')
        x = np.zeros((len(self.sensor_rows), p // 2 + 1), dtype=complex)
        x[:, :m + 1] = self.spectrum * np.exp(1j * np.arange(m + 1) * phase_offset) * p
        return np.fft.irfft(x, n=p, axis=-1)

    def _build_fine(self) -> None:
        """Band-limited table of the filtered sensor channels for any phase: quintic
        Hermite coefficients, one row (6, n_sensor) per cell, from the exact values and
        first and second derivatives of the truncated series at L uniform phases (L >= 14
        (M + 1), a power of two, at most 2^20; small enough to stay in cache).  Its error on
        a line of order m is at most (2 pi m / L)^6 / 46080 of it: 1.6e-7 at the cutoff
        order, 1e-8 at order 360 (the largest line) for 2137 rpm (L = 8192)."""
        m = self.orders_max
        n = 1 << max(10, int(math.ceil(math.log2(14 * (m + 1)))))
        n = min(n, 1 << 20)
        h = _TWO_PI / n
        x = np.zeros((len(self.sensor_rows), n // 2 + 1), dtype=complex)
        x[:, :m + 1] = self.spectrum * n
        ik = 1j * np.arange(m + 1) * h
        v = np.fft.irfft(x, n=n, axis=-1)
        x[:, :m + 1] *= ik
        d = np.fft.irfft(x, n=n, axis=-1)
        x[:, :m + 1] *= ik
        s2 = np.fft.irfft(x, n=n, axis=-1)
        v1, d1, s1 = (np.roll(a, -1, axis=1) for a in (v, d, s2))
        big_a = v1 - v - d - 0.5 * s2
        big_b = d1 - d - s2
        big_c = s1 - s2
        coef = [v, d, 0.5 * s2, 10 * big_a - 4 * big_b + 0.5 * big_c,
                -15 * big_a + 7 * big_b - big_c, 6 * big_a - 3 * big_b + 0.5 * big_c]
        # one row of 6 x n_sensor coefficients per cell: a sample reads one contiguous row
        self._fine = (n, np.ascontiguousarray(np.stack(coef).transpose(2, 0, 1)))

    def filtered(self, phase: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Filtered sensor channels (n_sensor, n) at revolution phases in [0, 2 pi)."""
        if self._fine is None:
            self._build_fine()
        n, tab = self._fine
        x = phase * (n / _TWO_PI)
        j = np.clip(x.astype(np.intp), 0, n - 1)
        u = x - j
        powers = np.empty((len(u), 1, 6))                        # 1, u, .., u^5
        powers[:, 0, 0] = 1.0
        powers[:, 0, 1] = u
        for k in range(2, 6):
            np.multiply(powers[:, 0, k - 1], u, out=powers[:, 0, k])
        y = (powers @ tab.take(j, axis=0))[:, 0, :]              # (n, n_sensor)
        if out is None:
            return np.ascontiguousarray(y.T)
        out[...] = y.T
        return out

    def output(self, phase: np.ndarray, out: np.ndarray) -> np.ndarray:
        """The channels as delivered (sensor channels filtered when the filter is on) of
        the periodic orbit at revolution phases, into out (n_ch, n)."""
        if not self.filtering:
            return self.hermite(phase, out)
        if not self.other_rows:
            return self.filtered(phase, out)
        out[self.other_rows] = self.hermite(phase, None, self._coef_other)
        out[self.sensor_rows] = self.filtered(phase)
        return out

    def state_at(self, phase: float) -> np.ndarray:
        """Exact state of the periodic orbit at a revolution phase."""
        i = self.interval_of(phase)
        return self.propagate(self.z[i], self.nodes[i], phase)

    def interval_of(self, phase: float) -> int:
        return int(np.clip(np.searchsorted(self.nodes, phase + _SEARCH, side='right') - 1,
                           0, self.n_int - 1))

    def propagate(self, z: np.ndarray, phi0: float, phi1: float, contact=True) -> np.ndarray:
        """Exact state at phi1 from z at phi0 inside one interval (one-off propagator)."""
        if phi1 - phi0 <= _SNAP:
            return z.copy()
        if contact:
            pr = _magnus(self.dyn, np.array([phi0]), np.array([phi1]), True,
                         self.drive_torque)[0]
        else:
            pr = self.free_propagator((phi1 - phi0) / self.dyn.omega)
        return pr @ z

    def free_propagator(self, dt: float) -> np.ndarray:
        """exp(A_free dt): the teeth apart (no mesh force)."""
        cache = self.__dict__.setdefault('_free_cache', {})
        key = round(dt * 1e15)
        if key not in cache:
            if len(cache) > 256:
                cache.clear()
            a = self.dyn.system_matrix(np.zeros(4), False, self.drive_torque)
            cache[key] = _expm_scaled(self.dyn, (a * dt)[None])[0]
        return cache[key]


def _gauss_points(w_max: float) -> int:
    """Gauss-Legendre points per interval that integrate cubic x exp(-i w u) on [0, 1] to
    1e-15 for |w| <= w_max (remainder (n!)^4 / ((2n+1) ((2n)!)^3) max|f^(2n)|)."""
    w = max(float(w_max), 1e-3)
    for n in range(3, 200):
        rem = math.exp(4 * math.lgamma(n + 1) - math.log(2 * n + 1) - 3 * math.lgamma(2 * n + 1))
        deriv = sum(math.comb(2 * n, k) * math.factorial(k) * w ** (2 * n - k) for k in range(4))
        if rem * deriv < 1e-15:
            return n
    return 200


def _hermite_gain(w: np.ndarray, u: np.ndarray, wg: np.ndarray) -> np.ndarray:
    """Fourier gain of cubic Hermite interpolation (exact values and derivatives at the
    nodes) of exp(i w u) on a uniform grid: int_0^1 p(u) exp(-i w u) du."""
    w = np.asarray(w, dtype=float)[:, None]
    h00, h10 = 2 * u ** 3 - 3 * u ** 2 + 1, u ** 3 - 2 * u ** 2 + u
    h01, h11 = 3 * u ** 2 - 2 * u ** 3, u ** 3 - u ** 2
    e = np.exp(1j * w)
    p = h00 + 1j * w * h10 + e * (h01 + 1j * w * h11)
    return (p * np.exp(-1j * w * u) * wg).sum(axis=1)


def _deriv(dyn: GearDynamics, terms, z, contact, t0: float) -> np.ndarray:
    """z' = A z for states z (n, 13) with mesh terms (n, 4) and contact flags (Eqs. 21-22),
    without forming A."""
    q, qd = z[:, :NQ], z[:, NQ:NX]
    n = (terms[:, 0] * (q @ dyn.g) + dyn.cm * (qd @ dyn.g)) * np.asarray(contact, float)
    f = -dyn.stiffness_diag * q - dyn.damping_diag * qd + n[:, None] * dyn.mesh_vector(terms)
    f[:, _TP] += t0 * z[:, NX]
    f[:, 5] -= dyn.load * z[:, NX]
    return np.concatenate([qd, f / dyn.mass, np.zeros((len(z), 1))], axis=1)


# -- trajectories over part of a revolution ----------------------------------------------
@dataclass
class _Track:
    """A trajectory as pieces between phases ``phi`` (n + 1): states at the ends ``z``
    (n + 1, 13), a contact flag per piece and one-sided mesh terms at both piece ends."""

    phi: np.ndarray
    z: np.ndarray
    contact: np.ndarray
    terms_l: np.ndarray
    terms_r: np.ndarray

    def state(self, model: PeriodicModel, phase: float) -> np.ndarray:
        """Exact state at a phase: propagate from the start of its piece in its mode."""
        j = int(np.clip(np.searchsorted(self.phi, phase + _SEARCH, side='right') - 1,
                        0, len(self.contact) - 1))
        return model.propagate(self.z[j], self.phi[j], phase, bool(self.contact[j]))

    def evaluate(self, model: PeriodicModel, phase: np.ndarray, channels) -> np.ndarray:
        """Channels (n_ch, n) at sample phases: cubic Hermite of the state with the exact
        derivatives at the piece ends, then the output rows at each sample's phase."""
        dyn, t0 = model.dyn, model.drive_torque
        n = len(self.contact)
        j = np.clip(np.searchsorted(self.phi, phase + _SEARCH, side='right') - 1, 0, n - 1)
        d0 = _deriv(dyn, self.terms_l, self.z[:-1], self.contact, t0)
        d1 = _deriv(dyn, self.terms_r, self.z[1:], self.contact, t0)
        dphi = np.diff(self.phi)
        h = (dphi / dyn.omega)[j, None]
        u = ((phase - self.phi[j]) / np.where(dphi > 0, dphi, 1.0)[j])[:, None]
        u2, u3 = u * u, u * u * u
        z = ((2 * u3 - 3 * u2 + 1) * self.z[j] + (u3 - 2 * u2 + u) * h * d0[j]
             + (3 * u2 - 2 * u3) * self.z[j + 1] + (u3 - u2) * h * d1[j])
        terms = dyn.mesh_terms(phase + _SIDE)
        force = np.einsum('nj,nj->n', dyn.mesh_force_row(terms), z)
        on = self.contact[j] & (force >= 0.0)
        a = dyn.system_matrix(terms, on, t0)
        rows = _channel_rows(dyn, _state_channels(channels), a, terms, on)
        return np.einsum('ncj,nj->cn', rows, z)


def _linear_track(model: PeriodicModel, z0: np.ndarray, phi0: float):
    """The LTV trajectory from z0 at phi0 to the end of the revolution, or None if the
    mesh force would go negative on the way (contact loss: use the nonlinear one).
    Returns (track, deviations at the nodes from the first full node on, its index)."""
    i = model.interval_of(phi0)
    first = None
    if phi0 - model.nodes[i] > _SNAP:            # start inside interval i
        z1 = model.propagate(z0, phi0, model.nodes[i + 1])
        tl = model.dyn.mesh_terms(np.array([phi0 + _SIDE]))
        first = (phi0, z0, z1, tl[0])
        if float(model.dyn.mesh_force_row(tl[0]) @ z0) < 0 or float(model.nrow_r[i] @ z1) < 0:
            return None
        i += 1
        e = z1[:NX] - model.z[i, :NX]
    else:
        e = z0[:NX] - model.z[i, :NX]
    en = model.transient_nodes(e, i)                       # (K - i + 1, 12)
    zn = model.z[i:].copy()
    zn[:, :NX] += en
    fl = np.einsum('kj,kj->k', model.nrow_l[i:], zn[:-1])
    fr = np.einsum('kj,kj->k', model.nrow_r[i:], zn[1:])
    if len(fl) and min(fl.min(), fr.min()) < 0.0:
        return None
    phi = model.nodes[i:]
    tl, tr = model.terms_l[i:], model.terms_r[i:]
    if first is not None:
        phi = np.concatenate([[first[0]], phi])
        zn = np.concatenate([first[1][None], zn])
        tl = np.concatenate([first[3][None], tl])
        tr = np.concatenate([model.terms_r[i - 1][None], tr])
    track = _Track(phi, zn, np.ones(len(phi) - 1, dtype=bool), tl, tr)
    return track, en, i


def _nonlinear_track(model: PeriodicModel, z0: np.ndarray, phi_start: float) -> _Track:
    """Integrate the nonlinear model (N = max(0, k delta + cm delta')) from phi_start to
    the end of the revolution.

    Teeth in contact: the interval propagators of the model; teeth apart: the free
    propagator.  A switch is located by bisection on the cubic Hermite interpolant of the
    state (root of k delta + cm delta'); the state there is then propagated exactly and the
    rest of the interval restarts in the new mode.  A contact-loss excursion shorter than
    one grid interval can be missed.
    """
    dyn, t0 = model.dyn, model.drive_torque
    nodes = model.nodes
    phis, zs, modes, tls, trs = [phi_start], [z0.copy()], [], [], []
    i = model.interval_of(phi_start)
    z = z0.copy()
    phi = phi_start
    frow = dyn.mesh_force_row
    while i < model.n_int:
        b = nodes[i + 1]
        inside = phi - nodes[i] > _SNAP
        tl = dyn.mesh_terms(phi + _SIDE) if inside else model.terms_l[i]
        tr = model.terms_r[i]
        nl = frow(tl) if inside else model.nrow_l[i]
        nr = model.nrow_r[i]
        contact = float(nl @ z) > 0.0
        a = phi
        for _ in range(6):                    # at most a few switches in one interval
            if contact and not inside and a == phi:
                z1 = model.phi[i] @ z
            else:
                z1 = model.propagate(z, a, b, contact)
            f1 = float(nr @ z1)
            if (f1 >= 0.0) == contact or b - a <= 4 * _SNAP:
                break
            d0 = _deriv(dyn, tl[None], z[None], [contact], t0)[0]
            d1 = _deriv(dyn, tr[None], z1[None], [contact], t0)[0]
            h = (b - a) / dyn.omega
            lo, hi = 0.0, 1.0
            for _ in range(48):
                u = 0.5 * (lo + hi)
                zu = ((2 * u ** 3 - 3 * u ** 2 + 1) * z + (u ** 3 - 2 * u ** 2 + u) * h * d0
                      + (3 * u ** 2 - 2 * u ** 3) * z1 + (u ** 3 - u ** 2) * h * d1)
                if (float(((1 - u) * nl + u * nr) @ zu) > 0.0) == contact:
                    lo = u
                else:
                    hi = u
            ae = a + hi * (b - a)
            ze = model.propagate(z, a, ae, contact)          # exact state at the switch
            te = dyn.mesh_terms(ae)
            phis.append(ae)
            zs.append(ze)
            modes.append(contact)
            tls.append(tl)
            trs.append(te)
            z, a, tl, nl = ze, ae, te, frow(te)
            contact = not contact
        phis.append(b)
        zs.append(z1)
        modes.append(contact)
        tls.append(tl)
        trs.append(tr)
        z, phi = z1, b
        i += 1
    return _Track(np.array(phis), np.array(zs), np.array(modes, dtype=bool),
                  np.array(tls), np.array(trs))


# -- reference solution ------------------------------------------------------------------
def solve_reference(dyn: GearDynamics, x0: np.ndarray, phase0: float, times: np.ndarray,
                    method: str = 'DOP853', rtol: float = 1e-10,
                    restart_at_discontinuities: bool = True):
    """Integrate the nonlinear model (Eqs. 21-22, :meth:`GearDynamics.rhs`) with
    ``scipy.integrate.solve_ivp`` from state ``x0`` (12,) at time 0 and nominal pinion
    angle ``phase0``.  Returns (states at ``times`` (n, 12), number of RHS evaluations).

    ``dyn.drive_torque_ff`` must hold T0 (set by :class:`PeriodicModel`).  With
    ``restart_at_discontinuities`` the integration restarts at every tooth entry, exit and
    pitch-point crossing and the right-hand side is evaluated inside the current stretch
    (a sample on a discontinuity takes the value after it); atol = rtol * state scale.
    """
    from scipy.integrate import solve_ivp
    times = np.asarray(times, dtype=float)
    t_end = float(times[-1])
    w = dyn.omega
    atol = rtol / dyn.scale
    if restart_at_discontinuities:
        disc = dyn.discontinuities()
        m0 = math.floor(phase0 / _TWO_PI)
        revs = np.arange(m0, m0 + int(t_end * w / _TWO_PI) + 3)
        bt = ((disc[None, :] + _TWO_PI * revs[:, None]).ravel() - phase0) / w
        bounds = np.unique(np.concatenate([[0.0], bt[(bt > 1e-15) & (bt < t_end)], [t_end]]))
    else:
        bounds = np.array([0.0, t_end])
    out = np.empty((len(times), NX))
    x = np.asarray(x0, dtype=float).copy()
    nfev = 0
    for ta, tb in zip(bounds[:-1], bounds[1:]):
        lo, hi = phase0 + w * ta + _SIDE, phase0 + w * tb - _SIDE

        def fun(t, y, lo=lo, hi=hi):
            return dyn.rhs(min(max(phase0 + w * t, lo), hi), y)

        last = tb == bounds[-1]
        sel = (times >= ta) & ((times <= tb) if last else (times < tb))
        te = times[sel]
        te2 = te if len(te) and te[-1] >= tb else np.append(te, tb)
        sol = solve_ivp(fun, (ta, tb), x, method=method, rtol=rtol, atol=atol, t_eval=te2)
        if not sol.success:
            raise RuntimeError(sol.message)
        nfev += sol.nfev
        out[sel] = sol.y[:, :len(te)].T
        x = sol.y[:, -1]
    return out, nfev


# -- the streaming simulator ----------------------------------------------------------------
def build_model(values: Mapping[str, Any], state_channels: Sequence[str], sample_rate: float,
                phase_offset: float | None, steps_per_period: float,
                options: Mapping[str, Any] | None = None) -> PeriodicModel:
    """The model of one operating point (module level, so a worker process can run it)."""
    from .validation import check_anti_alias
    check_anti_alias({'sample_rate_hz': sample_rate, **dict(values)})
    dyn = GearDynamics(values, **dict(options or {}))
    return PeriodicModel(dyn, state_channels, sample_rate, phase_offset, steps_per_period,
                         float(dyn.values.get('anti_alias_cutoff_hz', 0.0)))


@dataclass
class Prepared:
    """A validated operating point, ready for :meth:`Simulator.apply`.

    ``values``: all parameters after the change; ``base``: the parameters it was prepared
    from; ``changes``: the checked changes; ``model``: the new :class:`PeriodicModel`.
    """

    values: dict
    base: dict
    changes: dict
    model: PeriodicModel


@dataclass
class _Block:
    """Samples [n0, n1) of revolution m computed at once (a transient or contact loss):
    channel data (n_ch, n1 - n0), the trajectory (or its start z0 at phi0, to build it
    when a state inside the block is asked for), the deviation at the next revolution."""

    n0: int
    n1: int
    m: int
    data: np.ndarray
    track: _Track | None      # None: not needed yet (built from z0, phi0 on demand)
    e_next: np.ndarray
    z0: np.ndarray | None = None
    phi0: float = 0.0


class Simulator:
    """Streaming simulator of the 6-DOF model: :meth:`step` returns the next samples.

    ``values``: parameters (defaults: :mod:`gear_vib_sim.params`); ``channels``: names from
    :data:`CHANNELS` to produce (None: all; 'time_s' is always there);
    ``steps_per_period``: grid resolution (:class:`PeriodicModel`); ``model_options``:
    passed to :class:`GearDynamics` (``mesh``, ``drive_damping_ratio``).

    The run starts at time 0, nominal pinion angle 0 (tooth 0 entering the mesh), in the
    periodic steady state.  The output does not depend on how it is chunked.
    """

    def __init__(self, values: Mapping[str, Any] | None = None,
                 channels: Sequence[str] | None = None, *, steps_per_period: float = 12.0,
                 **model_options):
        self._values = resolve(values)
        chans = list(CHANNELS if channels is None else channels)
        for c in chans:
            if c not in CHANNELS:
                raise ParameterError('channels', f'unknown channel {c!r}; known: '
                                                 f'{", ".join(CHANNELS)}')
        self.channels = tuple(dict.fromkeys(['time_s'] + chans))
        self._state_ch = _state_channels(self.channels)
        self._options = model_options
        self._steps = steps_per_period
        self.sample_rate = self._values['sample_rate_hz']
        self._n = 0
        self._set_model(self._build(self._values, 0.0), n_anchor=0, theta=0.0, theta_gear=0.0)
        self._rev, self._checked, self._e, self._block = 0, -1, None, None
        self._noise_cfg = None
        self._setup_noise()

    # -- public -----------------------------------------------------------------------
    @property
    def params(self) -> dict:
        """The parameter values in effect (a copy)."""
        return dict(self._values)

    @property
    def time_s(self) -> float:
        """Time of the next sample, s."""
        return self._n / self.sample_rate

    @property
    def samples(self) -> int:
        """Number of samples produced so far (index of the next one)."""
        return self._n

    @property
    def model(self) -> PeriodicModel:
        return self._model

    @property
    def state(self) -> np.ndarray:
        """State at the next sample: [q, q'] (12,); rotations as deviations from the
        nominal rotation (rad, rad/s), translations in m and m/s."""
        return self._state_now()[:NX].copy()

    @state.setter
    def state(self, x) -> None:
        """Continue from the given state at the next sample (tests, restarts)."""
        x = np.asarray(x, dtype=float)
        if x.shape != (NX,) or not np.all(np.isfinite(x)):
            raise ParameterError('state', 'must be 12 finite numbers')
        self._restart(np.concatenate([x, [1.0]]))

    def prepare(self, changes: Mapping[str, Any], build: Callable | None = None) -> Prepared:
        """Validate ``changes`` and build the new operating point: the expensive part (mesh
        stiffness and propagators, 0.1-1 s), safe to run off the timer thread while
        :meth:`step` goes on.  Raises ParameterError and changes nothing on bad input.

        ``build(fn, *args)``: how to call :func:`build_model` (default: here); the
        simulator node passes one that runs it in a worker process, so that the build does
        not compete with publishing for the interpreter lock."""
        base = dict(self._values)
        checked = {}
        for name, value in dict(changes).items():
            checked[name] = check_value(name, value)
            spec = SPECS[name]
            if not spec.runtime and checked[name] != base[name]:
                raise ParameterError(name, f'cannot be changed at run time ({spec.why_fixed})')
        values = dict(base)
        values.update(checked)
        from .validation import check_anti_alias
        check_anti_alias(values)
        if all(values[k] == base[k] or k.startswith('noise_') for k in values):
            return Prepared(values, base, checked, self._model)
        offset = self._offset if (values['pinion_speed_rpm'] == base['pinion_speed_rpm']
                                  and self._aligned) else None
        return Prepared(values, base, checked, self._build(values, offset, build))

    @property
    def needs_realign(self) -> bool:
        """True when a revolution holds a whole number of samples but the model's grid is
        not on them (after a speed change: the samples' phase offset was not known when it
        was built).  :meth:`prepare_realign` builds the same operating point on the sample
        grid (exact sample tables, cheap transients)."""
        return self._model.samples_per_rev is not None and not self._aligned

    def prepare_realign(self, build: Callable | None = None) -> Prepared:
        """The current operating point rebuilt with its grid on the samples (see
        :attr:`needs_realign`); apply it like any :class:`Prepared`.  The physics is the
        same, so the switch leaves only a numerical transient (~1e-6 of the signal)."""
        values = dict(self._values)
        return Prepared(values, values, {}, self._build(values, self._offset, build))

    def apply(self, prepared: Prepared) -> None:
        """Switch to a prepared operating point at the next sample (cheap).  The state is
        carried over: displacements, angles and the physical speeds stay continuous (after
        a speed change the speed controller pulls the pinion to the new nominal speed).
        Raises ParameterError (and changes nothing) if the parameters changed since
        ``prepared`` was made: prepare again."""
        if prepared.base != self._values:
            raise ParameterError('prepared', 'stale: the parameters changed since prepare(); '
                                             'prepare the change again')
        old, new = self._model, prepared.model
        if new is old:
            self._values = prepared.values
            self._setup_noise()
            return
        z = self._state_now()
        n = self._n
        theta = float(self._theta(np.array([n]))[0])
        theta_g = float(self._theta_gear(np.array([n]))[0])
        z[NQ + 4] += old.dyn.omega - new.dyn.omega
        z[NQ + 5] += old.dyn.omega * old.dyn.ratio - new.dyn.omega * new.dyn.ratio
        self._values = prepared.values
        self._set_model(new, n_anchor=n, theta=theta, theta_gear=theta_g)
        self._setup_noise()
        self._restart(z)

    def update(self, changes: Mapping[str, Any]) -> None:
        """:meth:`prepare` then :meth:`apply`."""
        self.apply(self.prepare(changes))

    def step(self, n: int) -> dict[str, np.ndarray]:
        """The next ``n`` samples: {channel: float64 array (n,)}, 'time_s' first."""
        n = int(n)
        if n < 0:
            raise ValueError('n must be >= 0')
        out = np.empty((len(self._state_ch), n))
        pos = 0
        while pos < n:
            k = self._n
            m = int(self._rev_of(k))
            self._enter(m)
            b = self._block
            if b is not None and b.n0 <= k < b.n1:
                cnt = min(n - pos, b.n1 - k)
                out[:, pos:pos + cnt] = b.data[:, k - b.n0:k - b.n0 + cnt]
            else:                                   # periodic steady state: all in one go
                if self._e is not None or self._model.min_force < 0.0:
                    raise RuntimeError('internal: transient outside a block')
                cnt = n - pos
                self._periodic(out[:, pos:], k, cnt)
                self._rev = self._checked = int(self._rev_of(k + cnt - 1))
            pos += cnt
            self._n += cnt
        idx = np.arange(self._n - n, self._n)
        result = {'time_s': idx / self.sample_rate}
        for ci, c in enumerate(self._state_ch):
            result[c] = out[ci]
        self._add_nominal(result, idx)
        self._add_noise(result)
        return result

    # -- internals: models and anchors --------------------------------------------------
    def _build(self, values, offset, build: Callable | None = None) -> PeriodicModel:
        """build_model for this simulator's channels and grid, through ``build(fn, *args)``
        if given (the node's worker process), else here."""
        args = (values, self._state_ch, self.sample_rate, offset, self._steps, self._options)
        return build(build_model, *args) if build is not None else build_model(*args)

    def _set_model(self, model: PeriodicModel, n_anchor: int, theta: float,
                   theta_gear: float) -> None:
        self._model = model
        self._n_a, self._theta_a, self._theta_g_a = n_anchor, theta, theta_gear
        self._w_s = model.dyn.omega / self.sample_rate
        self._wg_s = self._w_s * model.dyn.ratio
        p = model.samples_per_rev
        self._table, self._aligned, self._offset = None, False, None
        self._table_raw = None
        if p is not None:
            m = math.floor((theta + _SEARCH) / _TWO_PI)
            ph = theta - _TWO_PI * m
            j = int(math.floor((ph + _SEARCH) / model.dphi_sample))
            off = max(ph - j * model.dphi_sample, 0.0)
            if j >= p:
                j, m = j - p, m + 1
            self._j_a, self._m_a, self._offset = j, m, off
            table = model.sample_tables(off)
            self._aligned = table is not None
            if table is None:
                table = model.hermite(off + model.dphi_sample * np.arange(p))
            self._table = self._table_raw = table
            if model.filtering:         # the sensor rows: the filtered periodic orbit
                self._table = table.copy()
                self._table[model.sensor_rows] = model.filtered_samples(off)
        else:
            if model.coef is None:
                model._build_hermite_tables()
            if model.filtering and model._fine is None:
                model._build_fine()

    def _theta(self, idx):
        return self._theta_a + self._w_s * (idx - self._n_a)

    def _theta_gear(self, idx):
        return self._theta_g_a + self._wg_s * (idx - self._n_a)

    def _rev_of(self, idx):
        """Revolution number of sample(s) idx."""
        p = self._model.samples_per_rev
        if p is not None:
            return self._m_a + (self._j_a + idx - self._n_a) // p
        return np.floor((self._theta(idx) + _SEARCH) / _TWO_PI).astype(np.int64)

    def _phase(self, idx):
        """Phase in the revolution (rad) of sample(s) idx."""
        p = self._model.samples_per_rev
        if p is not None:
            return ((self._j_a + idx - self._n_a) % p) * self._model.dphi_sample + self._offset
        th = self._theta(idx)
        return th - _TWO_PI * np.floor((th + _SEARCH) / _TWO_PI)

    def _rev_end(self, m: int) -> int:
        """Index of the first sample of revolution m + 1."""
        p = self._model.samples_per_rev
        if p is not None:
            return self._n_a + (m + 1 - self._m_a) * p - self._j_a
        g = self._n_a + int(math.floor((_TWO_PI * (m + 1) - self._theta_a) / self._w_s))
        while self._rev_of(g) > m:
            g -= 1
        while self._rev_of(g) <= m:
            g += 1
        return g

    # -- internals: transients and blocks ------------------------------------------------
    def _enter(self, m: int) -> None:
        """Bring the revolution bookkeeping to revolution m; a revolution with a transient
        or with contact loss is computed as one block when it is entered."""
        model = self._model
        while self._rev < m:
            b = self._block
            if b is not None and b.m == self._rev:
                self._e, self._block = b.e_next, None
            elif self._e is not None:
                self._e = model.monodromy @ self._e
            self._rev += 1
            self._drop_small()
        if self._checked < m:
            self._checked = m
            if self._block is None and (self._e is not None or model.min_force < 0.0):
                z0 = model.z[0].copy()
                if self._e is not None:
                    z0[:NX] += self._e
                self._make_block(z0, 0.0, self._rev_end(m - 1), m)

    def _drop_small(self) -> None:
        e = self._e
        if e is not None:
            sc = self._model.dyn.scale
            ref = float(np.linalg.norm(self._model.z[0, :NX] * sc)) + 1.0
            if float(np.linalg.norm(e * sc)) < _DROP * ref:
                self._e = None

    def _make_block(self, z0: np.ndarray, phi0: float, n0: int, m: int) -> None:
        model = self._model
        n1 = self._rev_end(m)
        idx = np.arange(n0, n1)
        if phi0 == 0.0 and self._aligned and model.transient_basis is not None:
            # a whole revolution on the sample grid: table + basis @ e, no propagation
            # (the cost of a transient revolution: one small matrix-vector product)
            e = z0[:NX] - model.z[0, :NX]
            if model.transient_keeps_contact(e):
                jj = (self._j_a + idx - self._n_a) % model.samples_per_rev
                data = self._table[:, jj] + (model.transient_basis @ e)[:, jj]
                self._block = _Block(n0, n1, m, data, None, model.monodromy @ e, z0, phi0)
                return
        phase = self._phase(idx) if len(idx) else np.zeros(0)
        res = _linear_track(model, z0, phi0)
        point = True                # data are point samples of the whole trajectory
        if res is None:
            track = _nonlinear_track(model, z0, phi0)
            data = track.evaluate(model, phase, self._state_ch)
            e_next = track.z[-1, :NX] - model.z[-1, :NX]
        else:
            track, en, i0 = res
            e_next = en[-1]
            if self._aligned and track.phi[0] == model.nodes[i0]:
                p = model.samples_per_rev
                jj = (self._j_a + idx - self._n_a) % p
                nodes = model.sample_node[jj] - i0
                data = self._table[:, jj] + np.einsum('clp,pl->cp', model.rows_h[:, :, jj],
                                                      en[nodes])
                point = False       # the filtered table plus the transient
            else:
                data = track.evaluate(model, phase, self._state_ch)
        if point and model.filtering and len(idx):
            # the periodic part filtered, the deviation from it (transient, contact loss)
            # as point samples: add filtered minus unfiltered periodic orbit
            rows = model.sensor_rows
            if self._table is not None:
                jj = (self._j_a + idx - self._n_a) % model.samples_per_rev
                data[rows] += self._table[rows][:, jj] - self._table_raw[rows][:, jj]
            else:
                data[rows] += (model.filtered(phase)
                               - model.hermite(phase, None, model._coef_sensor))
        self._block = _Block(n0, n1, m, data, track, e_next, z0, phi0)

    def _restart(self, z: np.ndarray) -> None:
        """Continue from state z (13,) at the next sample: the rest of this revolution is
        one block; its end state carries on as the transient of the next revolution."""
        n = self._n
        m = int(self._rev_of(n))
        self._rev, self._checked, self._e, self._block = m, m, None, None
        self._make_block(z, float(self._phase(n)), n, m)

    def _state_now(self) -> np.ndarray:
        k = self._n
        self._enter(int(self._rev_of(k)))
        phase = float(self._phase(k))
        b = self._block
        if b is not None and b.n0 <= k < b.n1:
            if b.track is None:
                res = _linear_track(self._model, b.z0, b.phi0)
                b.track = (res[0] if res is not None
                           else _nonlinear_track(self._model, b.z0, b.phi0))
            return b.track.state(self._model, phase)
        return self._model.state_at(phase)

    # -- internals: output assembly -------------------------------------------------------
    def _periodic(self, out: np.ndarray, k: int, cnt: int) -> None:
        """Samples k .. k+cnt of the periodic steady state into out (n_ch, cnt)."""
        if self._table is not None:
            p = self._model.samples_per_rev
            j0 = (self._j_a + k - self._n_a) % p
            tab = self._table
            if j0 + cnt <= p:
                out[:, :cnt] = tab[:, j0:j0 + cnt]
                return
            first = p - j0
            out[:, :first] = tab[:, j0:]
            full, rest = divmod(cnt - first, p)
            pos = first
            for _ in range(full):
                out[:, pos:pos + p] = tab
                pos += p
            out[:, pos:pos + rest] = tab[:, :rest]
            return
        self._model.output(self._phase(np.arange(k, k + cnt)), out[:, :cnt])

    def _add_nominal(self, result, idx) -> None:
        dyn = self._model.dyn
        if 'pinion_angle' in result:
            result['pinion_angle'] += self._theta(idx)
        if 'gear_angle' in result:
            result['gear_angle'] += self._theta_gear(idx)
        if 'pinion_speed' in result:
            result['pinion_speed'] += dyn.omega
        if 'gear_speed' in result:
            result['gear_speed'] += dyn.omega * dyn.ratio

    def _setup_noise(self) -> None:
        v = self._values
        cfg = (v['noise_seed'], v['noise_accel_mps2'], v['noise_disp_m'])
        if self._noise_cfg is None or self._noise_cfg[0] != cfg[0]:
            self._rngs = {c: np.random.default_rng([cfg[0], CHANNELS.index(c)])
                          for c in self._state_ch}
        self._noise_cfg = cfg

    def _add_noise(self, result) -> None:
        _, sa, sd = self._noise_cfg
        if sa == 0.0 and sd == 0.0:
            return
        for c in self._state_ch:
            sigma = sa if c.endswith('_accel') else sd if c.endswith('_disp') else 0.0
            if sigma > 0.0:
                result[c] += sigma * self._rngs[c].standard_normal(len(result[c]))
