# Copyright 2026 The gear_vib_sim Authors
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
The six-degree-of-freedom model of the gear pair: Chen & Shao (2011), section 3.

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
  mean angle deviation over a revolution is zero (:mod:`.propagation` solves for it).

First-order form: ``z' = A(phi) z`` with ``z = [q, q', 1]`` (:meth:`GearDynamics.
system_matrix`); outputs are linear in ``z`` (:func:`channel_rows`).  Units of the outputs:
m, m/s, m/s^2, rad, rad/s, N, N/m, s (:data:`CHANNEL_UNITS`).

Pure module: no ROS import.
"""
from __future__ import annotations

import math
from typing import Any, Mapping, Sequence

import numpy as np
import scipy.linalg

from .geometry import GearPair
from .params import ParameterError, resolve

__all__ = ['CHANNELS', 'CHANNEL_UNITS', 'STATE_NAMES', 'GearDynamics', 'channel_rows',
           'state_channels', 'state_derivative']

STATE_NAMES = ('pinion_x', 'pinion_y', 'gear_x', 'gear_y', 'pinion_angle', 'gear_angle')
NQ, NX, NZ = 6, 12, 13          # DOF, state size, state size with the constant 1 appended
TP = 4                         # index of theta_p in q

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


TWO_PI = 2.0 * math.pi
SIDE = 1e-11         # rad: how far inside an interval its one-sided end values are taken
SNAP = 1e-10         # rad: grid nodes closer than this to a discontinuity are moved onto it
SEARCH = 1e-12       # rad: a sample this close below a node counts as on the node


# -- the model ---------------------------------------------------------------------------
class GearDynamics:
    """
    Matrices of the 6-DOF model (Eqs. 21a-b, 22a-c) for one operating point.

    ``values``: parameter values (:mod:`gear_vib_sim.physics.params`; defaults: Tables 2 and 4).
    ``mesh``: a mesh stiffness model with ``pair`` and ``contacts(theta)``
    (:class:`gear_vib_sim.physics.stiffness.MeshStiffness`, built from ``values`` when None;
    the FE pair curves of :mod:`.fem_calibrated` with ``stiffness_model: fem_calibrated``).
    ``drive_damping_ratio``: damping ratio of the speed controller (1: critical; 0 leaves a
    conservative torsional spring, used by the energy test).
    """

    def __init__(self, values: Mapping[str, Any] | None = None, mesh=None, *,
                 drive_damping_ratio: float = 1.0):
        v = resolve(values)
        self.values = v
        if mesh is None and v['stiffness_model'] == 'fem_calibrated':
            from .fem_calibrated import mesh_model
            mesh = mesh_model(v, 'fem_calibrated')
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
        self.omega = v['pinion_speed_rpm'] * TWO_PI / 60.0
        jp, jg = v['pinion_inertia_kgm2'], v['gear_inertia_kgm2']
        mp, mg = v['pinion_mass_kg'], v['gear_mass_kg']
        self.mass = np.array([mp, mp, mg, mg, jp, jg])
        j_total = jp + jg * self.ratio ** 2
        w_c = TWO_PI * v['drive_bandwidth_hz']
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
        self._mesh_rows = np.stack([self.h0, self.mu * self.hx, self.mu * self.hp,
                                    self.mu * self.hg])
        # scaling for expm: ell metres of displacement, omega_ref for velocities
        self._ell = 1e-5
        self._wref = math.sqrt(max(kp / mp, kg / mg))
        pos = np.array([1.0, 1.0, 1.0, 1.0, rb1, rb2]) / self._ell
        self.scale = np.concatenate([pos, pos / self._wref])

    # -- mesh terms ------------------------------------------------------------------
    def mesh_terms(self, phi) -> np.ndarray:
        """
        (k, Lx, Lp, Lg) at nominal pinion angles ``phi``: stack of shape phi.shape + (4,).

        k = sum k_j; with w_j = k_j / k and lambda_j = +1 before the pitch point, -1 after:
        Lx = sum w_j lambda_j, Lp = sum w_j lambda_j s_j, Lg = sum w_j lambda_j (L - s_j),
        so that the friction force is mu N Lx and its moments mu N Lp, mu N Lg (Eq. 21b).
        """
        s, k, _ = self.mesh.contacts(np.asarray(phi, dtype=float))
        ktot = k.sum(axis=-1)
        lw = np.where(s < self.s_pitch, 1.0, -1.0) * k / np.where(ktot > 0, ktot, 1.0)[..., None]
        return np.stack([ktot, lw.sum(-1), (lw * s).sum(-1),
                         (lw * (self.line_length - s)).sum(-1)], axis=-1)

    def mesh_terms_at(self, phi: float) -> tuple[float, float, float, float]:
        """
        :meth:`mesh_terms` at one angle, in plain floats (see ``MeshStiffness.contacts_at``).

        The same sums over the two pair slots as :meth:`mesh_terms`; used by :meth:`rhs`,
        which the reference solver calls once per angle.
        """
        s0, s1, k0, k1 = self.mesh.contacts_at(phi)
        ktot = k0 + k1
        d = ktot if ktot > 0 else 1.0
        w0 = (1.0 if s0 < self.s_pitch else -1.0) * k0 / d
        w1 = (1.0 if s1 < self.s_pitch else -1.0) * k1 / d
        return (ktot, w0 + w1, w0 * s0 + w1 * s1,
                w0 * (self.line_length - s0) + w1 * (self.line_length - s1))

    def mesh_vector(self, terms) -> np.ndarray:
        """Generalised direction h of the mesh force N: rows of Eqs. 21b and 22b."""
        t = np.asarray(terms)
        return (self.h0 + self.mu * (t[..., 1, None] * self.hx + t[..., 2, None] * self.hp
                                     + t[..., 3, None] * self.hg))

    def system_matrix(self, terms, contact=True, drive_torque: float | None = None):
        """
        First-order matrix A of z' = A z, z = [q, q', 1] (Eqs. 21a-b and 22a-c).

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
            a[..., NQ + TP, NZ] = minv[TP]
        else:
            a[..., NQ + TP, NX] += drive_torque * minv[TP]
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

    def rhs(self, phi: float, x: np.ndarray, alpha: float = 0.0) -> np.ndarray:
        """
        Return x' for the true nonlinear model (Eqs. 21-22).

        x' for the true nonlinear model (N = max(0, k delta + cm delta'), Eqs. 21-22)
        at nominal pinion angle ``phi`` (any real) and state x (12,); ``alpha`` is the
        nominal pinion's angular acceleration (rad/s^2, :meth:`alpha_column`).
        """
        k, lx, lp, lg = self.mesh_terms_at(phi)
        q, qd = x[:NQ], x[NQ:]
        n = max(0.0, k * (self.g @ q) + self.cm * (self.g @ qd))
        # n * mesh_vector(terms): the rows h0, mu hx, mu hp, mu hg weighted by 1, Lx, Lp, Lg
        f = -self.stiffness_diag * q - self.damping_diag * qd + n * (
            np.array([1.0, lx, lp, lg]) @ self._mesh_rows)
        f[TP] += self.drive_torque_ff
        f[5] -= self.load
        out = np.concatenate([qd, f / self.mass])
        if alpha:
            out += alpha * self.alpha_column()[:NX]
        return out

    def alpha_column(self) -> np.ndarray:
        """
        Return dz/dt per unit nominal angular acceleration of the pinion (13,).

        The rotations are deviations from a nominal rotation; when that rotation speeds up
        at alpha (rad/s^2, the gear at alpha Z1/Z2) the deviations feel ``-alpha``, and the
        drive's feed-forward adds the inertial torque ``(Jp + Jg (Z1/Z2)^2) alpha`` to the
        pinion, so the pinion's net term is ``Jg (Z1/Z2)^2 / Jp alpha``: a speed-controlled
        drive that follows its speed profile (not in the paper, which runs at constant
        speed).
        """
        col = np.zeros(NZ)
        col[NQ + TP] = self.mass[5] * self.ratio ** 2 / self.mass[TP]
        col[NQ + 5] = -self.ratio
        return col

    drive_torque_ff = 0.0       # set by PeriodicModel (T0) for rhs()

    def discontinuities(self) -> np.ndarray:
        """Pinion angles in [0, 2 pi) of tooth entry, pitch-point crossing and tooth exit."""
        pr = self.pair
        rb1 = self.rb1
        step = pr.mesh_period_angle
        offs = [0.0, (pr.s_pitch - pr.s_start) / rb1, (pr.s_end - pr.s_start) / rb1]
        ang = (np.arange(pr.pinion.teeth)[:, None] * step + np.array(offs)).ravel()
        return np.unique(np.mod(ang, TWO_PI))

    def natural_frequency_max(self) -> float:
        """Largest undamped natural frequency (rad/s) at the mean mesh stiffness."""
        phi = np.linspace(0.0, TWO_PI, 720, endpoint=False)
        k = float(self.mesh_terms(phi)[:, 0].mean())
        kmat = np.diag(self.stiffness_diag) + k * np.outer(self.g, self.g)
        w2 = scipy.linalg.eigh(kmat, np.diag(self.mass), eigvals_only=True)
        return math.sqrt(max(w2.max(), 0.0))

    def energy(self, x, terms=None) -> np.ndarray:
        """
        Return the kinetic + elastic energy, J.

        Kinetic + elastic energy (bearings, drive spring, mesh k delta_+^2 / 2), J.
        """
        x = np.asarray(x)
        q, qd = x[..., :NQ], x[..., NQ:NX]
        e = 0.5 * (self.mass * qd ** 2).sum(-1) + 0.5 * (self.stiffness_diag * q ** 2).sum(-1)
        if terms is not None:
            d = np.maximum(q @ self.g, 0.0)
            e = e + 0.5 * np.asarray(terms)[..., 0] * d ** 2
        return e


# -- output rows -------------------------------------------------------------------------
def state_channels(channels: Sequence[str]) -> list[str]:
    return [c for c in channels if c != 'time_s']


def channel_rows(dyn: GearDynamics, names, a, terms, contact=True, da=None, rates=None):
    """
    Return the output rows C of the channels (and dC/dt).

    Rows C (..., n_ch, NZ) with channel = C z (angles and speeds without their nominal
    part), and dC/dt when ``da``/``rates`` are given.
    """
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


def state_derivative(dyn: GearDynamics, terms, z, contact, t0: float) -> np.ndarray:
    """
    Return z' = A z for a batch of states (Eqs. 21-22), without forming A.

    z' = A z for states z (n, 13) with mesh terms (n, 4) and contact flags (Eqs. 21-22),
    without forming A.
    """
    q, qd = z[:, :NQ], z[:, NQ:NX]
    n = (terms[:, 0] * (q @ dyn.g) + dyn.cm * (qd @ dyn.g)) * np.asarray(contact, float)
    f = -dyn.stiffness_diag * q - dyn.damping_diag * qd + n[:, None] * dyn.mesh_vector(terms)
    f[:, TP] += t0 * z[:, NX]
    f[:, 5] -= dyn.load * z[:, NX]
    return np.concatenate([qd, f / dyn.mass, np.zeros((len(z), 1))], axis=1)
