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
Time stepping of the gear model for any nominal speed history, without periodic tables.

The periodic model (:mod:`.propagation`) tabulates one pinion revolution: its cost grows
as 1 / speed (a revolution at 1 rpm holds 3 million samples) and it needs a constant
speed.  This module integrates the same equations (Eqs. 21-22 with the same mesh
stiffness, damping and friction, :mod:`.equations`) step by step in time, for a nominal
speed that follows a :class:`.speed_profile.SpeedProfile` (constant, ramps, run-ups from
1 rpm), at a cost per simulated second that does not depend on the speed and with memory
that does not grow with the run.

Scheme
------
* Steps of h = 1 / (sample_rate x substeps) in time, ``substeps`` per sample chosen so that
  h is at most 1/12 of the period of the highest natural frequency (as the periodic
  model's grid), and at least 2 when the anti-alias filter is on; sample instants are step
  nodes.
* The propagator of a step is the fourth-order Magnus one of ``A14`` (two Gauss points
  and their commutator), where ``A14`` is the system matrix of ``z = [q, q', 1]``
  with a 14th column for the nominal angular acceleration alpha (the deviations from a
  nominal rotation that accelerates feel ``-alpha``; the drive's feed-forward adds the
  inertial torque ``(Jp + Jg (Z1/Z2)^2) alpha``).  Where ``h ||A14||`` (2-norm, state
  scaled) reaches pi, the Magnus series no longer converges and the commutator term
  dominates the exponent instead of correcting it (light shafts under mesh damping: a
  mesh mode that decays 1e4-1e5 times faster than a step): the propagator is then the
  commutator-free fourth-order product of two exponentials (Blanes & Moan), each the
  exact propagator of a frozen, damped system.  These propagators depend on the mesh
  angle only, so they are tabulated once per model over one mesh period of healthy teeth
  plus the periods in which the cracked tooth is in contact (a few thousand 14 x 14
  exponentials), split at every tooth entry, exit and pitch-point crossing, and
  interpolated in angle inside each piece (cubic, 4 nodes).  A step that crosses a discontinuity is
  split there and its two parts are computed exactly.
* The steps of a block are chained by a block scan (products within sub-blocks by batched
  matrix products, then across sub-blocks), so numpy does the work in a few large calls.
* Contact loss and recontact (the mesh force ``N`` changes sign): the instant is located
  inside the step by regula falsi on ``N`` of a Taylor propagation of the step's frozen
  system (three rounds), the step is split there and continues with the free-flight (or
  the meshing) propagator, so the error stays second order in h.
* The feed-forward drive torque is the quasi-static one (mean of the torque that balances
  the load through the mesh, friction included, over a revolution); the speed controller
  of :class:`.equations.GearDynamics` corrects the rest.
* Anti-alias filter (``anti_alias_cutoff_hz`` > 0): the sensor channels' means over each
  step (exact for accelerations and velocities, Euler-Maclaurin for displacements) are
  decimated by a linear-phase Kaiser FIR, flat to the cut-off, 80 dB down from
  ``sample_rate - cutoff``, convolved with a 7-tap equaliser of the step mean's sinc
  droop; its delay is compensated (the model runs that many samples ahead).  The step
  mean attenuates what folds from near multiples of the step rate; in the FIR's
  transition band (cut-off to ``sample_rate - cutoff``) lines pass partly, where the
  periodic model's exact filter removes them.

Pure module: no ROS import.
"""
from __future__ import annotations

import importlib.util
import math
from typing import Sequence

import numpy as np

from .equations import (GearDynamics, NQ, NX, NZ, SEARCH, SIDE, state_channels,
                        state_derivative, TP, TWO_PI)
from .propagation import UnstableModel
from .speed_profile import SpeedProfile

__all__ = ['SteppingModel', 'SteppingStream', 'quasi_static_drive_torque', 'COMPILED',
           'warm_up']


def _box_equaliser() -> np.ndarray:
    """
    Return the symmetric 7-tap filter whose response is ``1 / sinc(x)`` to the sixth order.

    x is the frequency over the step rate: the filter undoes the droop of the step means
    (a box filter).  Its response ``c0 + 2 sum_m c_m cos(2 pi m x)`` matches the series
    ``x pi / sin(x pi) = 1 + (pi x)^2 / 6 + 7 (pi x)^4 / 360 + 31 (pi x)^6 / 15120 + ...``
    term by term: a residual of 2.5e-5 at x = 0.133 (the default cut-off), 3e-6 at 0.1.
    """
    series = (1.0, 1.0 / 6.0, 7.0 / 360.0, 31.0 / 15120.0)
    lhs = np.array([[1.0, 2.0, 2.0, 2.0]] + [[0.0] + [m ** (2 * n) for m in (1, 2, 3)]
                                             for n in (1, 2, 3)])
    rhs = np.array([1.0] + [series[n] * (-1) ** n * math.factorial(2 * n) / 2 ** (2 * n + 1)
                            for n in (1, 2, 3)])
    c = np.linalg.solve(lhs, rhs)
    return np.concatenate([c[:0:-1], c])


_BOX_EQUALISER = _box_equaliser()

_NA = NZ + 1                  # augmented state size: [q, q', 1, alpha]
_TRANSLATIONS = ('pinion_x', 'pinion_y', 'gear_x', 'gear_y')
_STATE_COLUMN = {'pinion_angle': 4, 'gear_angle': 5, 'pinion_speed': NQ + 4,
                 'gear_speed': NQ + 5}
_BLOCK_STEPS = 4096           # steps integrated per internal block
DIVERGED_M = 1.0             # a stepped motion has diverged beyond this bearing displacement
DIVERGED_STATIC = 100.0      # ... plus this many times the static one


def quasi_static_drive_torque(dyn: GearDynamics, points_per_mesh: int = 64) -> float:
    """
    Return the mean pinion torque that balances the load quasi-statically (N m).

    At each angle the gear's moment balance gives the mesh force
    ``N = Tg / (rb2 - mu Lg)`` and the pinion's the torque ``N (rb1 - mu Lp)`` (Eq. 21b
    with the friction moments of :meth:`GearDynamics.mesh_terms`); the mean over a
    revolution is the feed-forward at which the mean angle deviation is zero at low speed.
    """
    z = dyn.pair.pinion.teeth
    phi = TWO_PI * (np.arange(z * points_per_mesh) + 0.5) / (z * points_per_mesh)
    t = dyn.mesh_terms(phi)
    n = dyn.load / (dyn.rb2 - dyn.mu * t[:, 3])
    return float(np.mean(n * (dyn.rb1 - dyn.mu * t[:, 2])))


class SteppingModel:
    """
    Step the gear model in time along a speed profile (see the module docstring).

    ``dyn``: the model of one set of parameters (its ``omega`` is not used: the speed comes
    from the profile); ``channels``: channel names (:data:`.equations.CHANNELS`);
    ``sample_rate``: Hz; ``anti_alias_cutoff_hz``: 0 = point samples.
    """

    def __init__(self, dyn: GearDynamics, channels: Sequence[str], sample_rate: float,
                 anti_alias_cutoff_hz: float = 0.0, steps_per_period: float = 12.0,
                 nodes_per_mesh: int = 512, omega_max: float | None = None):
        self.dyn = dyn
        self.steps_per_period = float(steps_per_period)
        self.channels = state_channels(channels)
        self.sample_rate = float(sample_rate)
        w_max = dyn.natural_frequency_max()
        # the anti-alias FIR decimates: at least two steps per sample when it is on
        least = 2 if anti_alias_cutoff_hz > 0.0 else 1
        self.substeps = max(least, int(math.ceil(steps_per_period * w_max
                                                 / (TWO_PI * self.sample_rate))))
        self.h = 1.0 / (self.sample_rate * self.substeps)
        self.drive_torque = quasi_static_drive_torque(dyn)
        self.dyn.drive_torque_ff = self.drive_torque
        self._alpha_col = dyn.alpha_column()
        self._build_tables(int(nodes_per_mesh), dyn.omega if omega_max is None else omega_max)
        self._build_filter(float(anti_alias_cutoff_hz))
        # a bearing displacement no bounded motion reaches (Eqs. 21-22 at rest: the teeth
        # deflected under the load; a vibro-impact motion stays of its order)
        self.diverged_m = DIVERGED_M + DIVERGED_STATIC * float(
            np.max(np.abs(self.static_state(0.0)[:TP])))
        self.sensor_rows = [i for i, c in enumerate(self.channels)
                            if c.endswith(('_disp', '_vel', '_accel'))]

    def static_state(self, phi: float) -> np.ndarray:
        """
        Return the quasi-static state (13,) at nominal angle ``phi``.

        Every acceleration zero, every velocity zero (the teeth deflected under the load,
        the drive balancing): a stream that starts here at low speed starts without an
        impact transient.
        """
        a = self.system(np.array([float(phi)]))[0]
        z = np.zeros(NZ)
        z[NX] = 1.0
        z[:NQ] = -np.linalg.solve(a[NQ:NX, :NQ], a[NQ:NX, NX])
        return z

    # -- the model over one angle -----------------------------------------------------
    def system(self, phi, contact=True) -> np.ndarray:
        """Return the 14 x 14 matrices A14 at nominal pinion angles ``phi`` (any shape)."""
        terms = self.dyn.mesh_terms(phi)
        a = np.zeros(np.shape(phi) + (_NA, _NA))
        a[..., :NZ, :NZ] = self.dyn.system_matrix(terms, contact, self.drive_torque)
        a[..., :NZ, NZ] = self._alpha_col
        return a

    def _expm(self, a: np.ndarray, h) -> np.ndarray:
        """expm(h a) for a batch, balanced by the state scaling first."""
        d = np.concatenate([self.dyn.scale, [1.0, 1.0]])
        hh = np.asarray(h, dtype=float)[..., None, None]
        out = _expm_batch(hh * a * d[:, None] / d[None, :])
        return out / d[:, None] * d[None, :]

    # -- tables ------------------------------------------------------------------------
    def _build_tables(self, nodes_per_mesh: int, omega_max: float) -> None:
        """
        Tabulate the step propagators over the mesh angle (see the module docstring).

        At each table angle the fourth-order Magnus propagator of a full step (two Gauss
        points and their commutator, as :func:`.propagation.magnus`) depends on the
        nominal speed through the angle the step covers; it is computed at 0, omega_max / 2
        and omega_max and kept as the quadratic ``E0 + w E1 + w^2 E2`` in the speed w.
        """
        pr = self.dyn.pair
        z = pr.pinion.teeth
        mesh = pr.mesh_period_angle
        rb1 = self.dyn.rb1
        cuts = np.unique(np.mod([0.0, (pr.s_pitch - pr.s_start) / rb1,
                                 (pr.s_end - pr.s_start) / rb1], mesh))
        self._cuts = np.append(cuts[cuts < mesh * (1 - 1e-12)], mesh)    # 0 .. mesh
        crack = self.dyn.mesh.crack
        c = crack.tooth % z
        self._cracked = () if crack.is_healthy else (c, (c + 1) % z)
        healthy_base = ((c + 3) % z) * mesh if self._cracked else 0.0
        bases = [healthy_base] + [p * mesh for p in self._cracked]
        counts = [max(4, int(math.ceil((hi - lo) / mesh * nodes_per_mesh)) + 1)
                  for lo, hi in zip(self._cuts[:-1], self._cuts[1:])]
        self._piece_n = np.array(counts)
        self._piece_off = np.concatenate([[0], np.cumsum(counts)])[:-1]
        per_kind = int(np.sum(counts))
        self._kind_off = per_kind * np.arange(len(bases))
        local = np.concatenate([lo + SIDE + np.linspace(0.0, 1.0, n) * (hi - lo - 2 * SIDE)
                                for lo, hi, n in zip(self._cuts[:-1], self._cuts[1:],
                                                     counts)])
        lo = np.repeat(self._cuts[:-1] + SIDE, counts)
        hi = np.repeat(self._cuts[1:] - SIDE, counts)
        phi = np.concatenate([b + local for b in bases])
        lo = np.concatenate([b + lo for b in bases])
        hi = np.concatenate([b + hi for b in bases])
        self.omega_max = max(float(omega_max), 1e-3)
        d = np.concatenate([self.dyn.scale, [1.0, 1.0]])
        self._a_nodes = np.ascontiguousarray(self.system(phi) * d[:, None] / d[None, :])
        # the Magnus series converges for h ||A|| < pi (any state scaling): beyond it the
        # commutator term of the fourth-order Magnus propagator is no correction any more
        self.magnus_norm = self.h * float(np.max(np.linalg.norm(self._a_nodes, 2,
                                                                axis=(-2, -1))))
        self.commutator_free = self.magnus_norm >= math.pi
        speeds = (0.0, 0.5 * self.omega_max, self.omega_max)
        e = [self._magnus(phi, w, self.h, lo, hi)[:, :NX, :] for w in speeds]
        w1, w2 = speeds[1], speeds[2]
        # quadratic through (0, e0), (w1, e1), (w2, e2)
        d1, d2 = (e[1] - e[0]) / w1, (e[2] - e[0]) / w2
        e2 = (d2 - d1) / (w2 - w1)
        e1 = d1 - e2 * w1
        self._e = np.stack([e[0], e1, e2])                  # (3, n_nodes, 12, 14)
        self._terms = self.dyn.mesh_terms(phi)
        self._free_aug = np.ascontiguousarray(
            self._expm(self.system(np.zeros(1), False), self.h)[0][:NX, :])
        self._build_cut_sides(bases)
        d = self._balance
        self._a_free = np.ascontiguousarray(
            self.system(np.zeros(1), False)[0] * d[:, None] / d[None, :])

    def _build_cut_sides(self, bases) -> None:
        """
        Tabulate A, dA/dphi and their commutator at both ends of every piece.

        A step across a discontinuity is two parts, each at most one step's angle from
        it, where A is linear in the angle to second order: the Magnus exponent of a part
        is then a combination of these (balanced by the state scaling).  Index:
        ``(kind * pieces + piece) * 2 + end`` (end 0: the piece's start, 1: its end).
        """
        d = np.concatenate([self.dyn.scale, [1.0, 1.0]])
        side, slope, comm = [], [], []
        eps = 1e-6 * self.dyn.pair.mesh_period_angle
        for base in bases:
            for lo, hi in zip(self._cuts[:-1], self._cuts[1:]):
                for x, sign in ((base + lo + SIDE, 1.0), (base + hi - SIDE, -1.0)):
                    pts = x + sign * eps * np.array([0.0, 1.0, 2.0])
                    a = self.system(pts) * d[:, None] / d[None, :]
                    da = sign * (-3 * a[0] + 4 * a[1] - a[2]) / (2 * eps)
                    side.append(a[0])
                    slope.append(da)
                    comm.append(da @ a[0] - a[0] @ da)
        self._cut_a = np.array(side)          # (kinds x pieces x 2, 14, 14), balanced
        self._cut_da = np.array(slope)
        self._cut_k = np.array(comm)
        self._balance = d

    def _magnus(self, phi_mid, omega, h, lo=None, hi=None) -> np.ndarray:
        """
        Return Magnus-4 propagators (n, 14, 14) of steps of ``h`` centred at ``phi_mid``.

        The Gauss points are at +/- sqrt(3)/6 of the step's angle ``omega h``.  With
        [lo, hi] (the piece of the step) given, a Gauss point outside it (a table node
        next to a discontinuity) takes the piece's A continued linearly past its end
        (A and its one-sided slope at the end): the node's propagator is then the smooth
        function of the angle that the steps inside the piece interpolate.  Clipping the
        point instead would bias the nodes next to a discontinuity by O(h^2 A'), an error
        of the first order in h that dominates the tiny quasi-static accelerations of a
        few rpm.
        """
        phi_mid = np.asarray(phi_mid, dtype=float)
        d = math.sqrt(3.0) / 6.0 * np.asarray(omega) * np.asarray(h)
        p1, p2 = phi_mid - d, phi_mid + d
        if lo is None:
            a1, a2 = self.system(p1), self.system(p2)
        else:
            a1, a2 = self._continued(p1, lo, hi), self._continued(p2, lo, hi)
        hh = np.asarray(h, dtype=float)[..., None, None] * np.ones(a1.shape[:1])[:, None, None]
        if self.commutator_free:
            # fourth order without the commutator (Blanes & Moan): two exponentials of
            # the system at weighted Gauss points, each the propagator of a frozen system
            b1, b2 = 0.25 + math.sqrt(3) / 6, 0.25 - math.sqrt(3) / 6
            return (self._expm(hh * (b2 * a1 + b1 * a2), 1.0)
                    @ self._expm(hh * (b1 * a1 + b2 * a2), 1.0))
        om = 0.5 * hh * (a1 + a2) + (math.sqrt(3) / 12) * hh ** 2 * (a2 @ a1 - a1 @ a2)
        return self._expm(om, 1.0)

    def _continued(self, p, lo, hi) -> np.ndarray:
        """A14 at angles ``p``, continued linearly past [lo, hi] (see :meth:`_magnus`)."""
        p = np.asarray(p, dtype=float)
        pc = np.clip(p, lo, hi)
        a = self.system(pc)
        out = np.flatnonzero(p != pc)
        if len(out):
            inward = np.where(p[out] < pc[out], 1.0, -1.0)
            eps = 1e-6 * self.dyn.pair.mesh_period_angle
            a1 = self.system(pc[out] + inward * eps)
            a2 = self.system(pc[out] + 2 * inward * eps)
            slope = (-3 * a[out] + 4 * a1 - a2) / (2 * eps) * inward[:, None, None]
            a[out] += (p[out] - pc[out])[:, None, None] * slope
        return a

    def _period(self, phi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """
        Return the mesh period index k and the angle in it, 0 <= local < mesh.

        An angle within SEARCH below a discontinuity counts as on it, and a node on a
        discontinuity takes the piece after it (as the periodic model's samples do).
        """
        mesh = self.dyn.pair.mesh_period_angle
        k, local = np.divmod(np.asarray(phi, dtype=float) + SEARCH, mesh)
        local = local - SEARCH
        cuts = self._cuts[1:-1]
        if len(cuts):                      # onto an inner discontinuity from just below it
            near = np.searchsorted(cuts, local + SEARCH, side='right') - 1
            on = (near >= 0) & (local < cuts[np.maximum(near, 0)])
            local = np.where(on, cuts[np.maximum(near, 0)], local)
        over = local >= mesh                  # rounding at a period's end
        k = np.where(over, k + 1, k)
        local = np.where(over, local - mesh, np.maximum(local, 0.0))
        return k, local

    def _index(self, phi: np.ndarray):
        """
        Return the flat table index j (n,) and weights (n, 4) of angles ``phi``.

        Cubic (4-point Lagrange) interpolation in the angle over the nodes j .. j + 3 of
        the angle's piece: the error of the interpolated propagator falls as the fourth
        power of the node spacing (the linear one's as the square would leave an error
        of a few 1e-6 of the mesh stiffness, which dominates the tiny quasi-static
        accelerations at a few rpm).
        """
        k, local = self._period(phi)
        period = np.mod(k, self.dyn.pair.pinion.teeth).astype(np.intp)
        piece = np.clip(np.searchsorted(self._cuts, local, side='right') - 1, 0,
                        len(self._cuts) - 2)
        kind = np.zeros(phi.shape, dtype=np.intp)
        for i, p in enumerate(self._cracked, start=1):
            kind[period == p] = i
        lo = self._cuts[piece] + SIDE
        hi = self._cuts[piece + 1] - SIDE
        n = self._piece_n[piece]
        x = np.clip((local - lo) / (hi - lo), 0.0, 1.0) * (n - 1)
        j = np.clip(np.floor(x).astype(np.intp) - 1, 0, n - 4)
        t = x - j
        t1, t2, t3 = t - 1.0, t - 2.0, t - 3.0
        weights = np.stack([-t1 * t2 * t3 / 6.0, t * t2 * t3 / 2.0,
                            -t * t1 * t3 / 2.0, t * t1 * t2 / 6.0], axis=-1)
        base = self._kind_off[kind] + self._piece_off[piece]
        return base + j, weights

    def _lookup(self, phi: np.ndarray, omega: np.ndarray) -> np.ndarray:
        """Return step propagators (n, 12, 14) at mid-angles ``phi`` and speeds ``omega``."""
        j, wt = self._index(phi)
        w = np.asarray(omega, dtype=float)[:, None, None]
        e = self._e
        out = np.zeros((len(j),) + e.shape[2:])
        for i in range(4):
            out += wt[:, i, None, None] * (e[0, j + i] + w * (e[1, j + i] + w * e[2, j + i]))
        return out

    def _table_for(self, omega: np.ndarray) -> np.ndarray:
        """Return the speed polynomial of the table, or (at one speed) its value, cached."""
        w = float(omega[0]) if len(omega) else 0.0
        if len(omega) and float(np.max(omega) - np.min(omega)) <= 1e-12 * max(abs(w), 1.0):
            cached = self.__dict__.get('_at_speed')
            if cached is None or cached[0] != w:
                e = self._e
                cached = (w, (e[0] + w * (e[1] + w * e[2]))[None])
                self._at_speed = cached
            return cached[1]
        return self._e

    def terms_at(self, phi: np.ndarray) -> np.ndarray:
        """Return the mesh terms (n, 4) at angles ``phi`` (interpolated in the table)."""
        j, wt = self._index(phi)
        return sum(wt[:, i, None] * self._terms[j + i] for i in range(4))

    # -- the anti-alias filter -------------------------------------------------------
    def _build_filter(self, cutoff_hz: float) -> None:
        """
        Design the decimation FIR of the anti-alias filter (see the module docstring).

        The FIR acts on the means of the sensor channels over the steps (exact for
        accelerations and velocities: differences of the velocity and displacement
        states over h; displacements by the Euler-Maclaurin rule): the mean is a box
        filter whose response ``sinc(f h)`` vanishes at every multiple of the step rate, so
        what folds onto the band from the neighbourhood of those multiples is attenuated
        by ``f h / m`` before the FIR.  The FIR: a Kaiser low-pass of even length (its
        centre on a step node, between two steps), flat to the cut-off, 80 dB down from
        ``sample_rate - cutoff``, convolved with a 7-tap equaliser of the box's droop
        (:func:`_box_equaliser`).
        """
        self.anti_alias_cutoff_hz = cutoff_hz
        self._fir = None
        self.delay = 0
        if cutoff_hz <= 0.0:
            return
        rate = self.sample_rate * self.substeps
        width = max(self.sample_rate - 2 * cutoff_hz, 0.02 * self.sample_rate) / (0.5 * rate)
        import scipy.signal      # here: its import takes about a second, the table path skips it
        numtaps, beta = scipy.signal.kaiserord(80.0, width)
        half = int(math.ceil((numtaps / 2 + 3) / self.substeps)) * self.substeps
        lowpass = scipy.signal.firwin(2 * (half - 3), 0.5 * self.sample_rate,
                                      window=('kaiser', beta), fs=rate)
        self._fir = np.convolve(lowpass, _BOX_EQUALISER)
        self.delay = half // self.substeps      # output samples of filter delay

    def step_means(self, z: np.ndarray, phi: np.ndarray, terms: np.ndarray) -> np.ndarray:
        """
        Return the sensor channels' means over the steps between nodes ``z`` (n + 1, 13).

        Accelerations ``(v1 - v0) / h`` and velocities ``(q1 - q0) / h`` are exact whatever
        happens inside the step (a discontinuity, a contact event); displacements
        ``(q0 + q1) / 2 + h (v0 - v1) / 12`` (Euler-Maclaurin, exact for cubics).
        """
        h = self.h
        q, qd = z[:, :NQ], z[:, NQ:NX]
        out = np.empty((len(self.sensor_rows), len(z) - 1))
        for i, row in enumerate(self.sensor_rows):
            body, kind = self.channels[row].rsplit('_', 1)
            j = _TRANSLATIONS.index(body)
            if kind == 'accel':
                out[i] = (qd[1:, j] - qd[:-1, j]) / h
            elif kind == 'vel':
                out[i] = (q[1:, j] - q[:-1, j]) / h
            else:
                out[i] = 0.5 * (q[1:, j] + q[:-1, j]) + h / 12.0 * (qd[:-1, j] - qd[1:, j])
        return out

    # -- stepping ----------------------------------------------------------------------
    def integrate(self, z0: np.ndarray, t0: float, n_steps: int,
                  profile: SpeedProfile) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """
        Return states (n_steps + 1, 13), nominal angles and mesh terms at the step nodes.

        ``z0`` (13,) at simulated time ``t0`` (a step node); the nominal angle and speed
        come from ``profile``.  A step starts in contact when the mesh force at its first
        node is not negative, else with the teeth apart (free flight).
        """
        h = self.h
        t = t0 + h * np.arange(n_steps + 1)
        phi = profile.angle(t)
        t_mid = t[:-1] + 0.5 * h
        alpha = profile.alpha(t_mid)
        omega = profile.omega(t_mid)
        # a step across a discontinuity is split there (both parts exact)
        k, local = self._period(phi)
        pos = np.searchsorted(self._cuts, local, side='right')
        key = k * len(self._cuts) + pos
        split = np.flatnonzero(key[1:] != key[:-1])
        which = np.full(n_steps, -1, dtype=np.intp)
        which[split] = np.arange(len(split))
        if len(split):
            om1, om2 = self._split_steps(phi, omega, split)
        else:
            om1 = om2 = np.zeros((0, _NA, _NA))
        j, u = self._index(0.5 * (phi[:-1] + phi[1:]))
        terms = self.terms_at(phi)
        rows = np.ascontiguousarray(self._force_rows(terms))
        z = np.empty((n_steps + 1, NZ))
        _chain(np.asarray(z0, dtype=float), self._table_for(omega), j, u, omega, alpha,
               which, om1, om2, self._balance, self._free_aug, rows, self._a_nodes,
               self._a_free, self.h, z)
        return z, phi, terms

    def _split_steps(self, phi, omega, split) -> tuple[np.ndarray, np.ndarray]:
        """
        Return the balanced Magnus exponents (n, 14, 14) of both parts of the steps ``split``.

        A step from phi_a to phi_b across the discontinuity c is propagated from phi_a to c
        and from c to phi_b; over a part of angle l and duration tau next to c the exponent
        is ``tau (A_c + (m - c) A'_c) + tau^2 l / 12 [A'_c, A_c]`` (fourth-order Magnus of an
        A linear in the angle; m is the part's mid-angle), with A_c, A'_c one-sided at c
        (the end of phi_a's piece, the start of phi_b's).
        """
        mesh = self.dyn.pair.mesh_period_angle
        a, b = phi[split], phi[split + 1]
        ka, local = self._period(a)
        ci = np.minimum(np.searchsorted(self._cuts, local, side='right'), len(self._cuts) - 1)
        cut = ka * mesh + self._cuts[ci]
        w = np.maximum(omega[split], 1e-12)
        before = self._piece_end(a, 1)
        after = self._piece_end(b, 0)
        la, lb = cut - a, b - cut
        om1 = self._part(before, la / w, la, -0.5 * la)
        om2 = self._part(after, lb / w, lb, 0.5 * lb)
        return om1, om2

    def _piece_end(self, phi, end) -> np.ndarray:
        """Index of the one-sided tables at an end of the piece holding ``phi``."""
        z = self.dyn.pair.pinion.teeth
        k, local = self._period(phi)
        period = np.mod(k, z).astype(np.intp)
        piece = np.clip(np.searchsorted(self._cuts, local, side='right') - 1, 0,
                        len(self._cuts) - 2)
        kind = np.zeros(period.shape, dtype=np.intp)
        for i, p in enumerate(self._cracked, start=1):
            kind[period == p] = i
        return (kind * (len(self._cuts) - 1) + piece) * 2 + end

    def _part(self, idx, tau, length, offset) -> np.ndarray:
        """
        Return the balanced Magnus exponent of one part (see :meth:`_split_steps`).

        Without the commutator term where the Magnus series does not converge
        (``commutator_free``): the exponential of the part's mid-angle system, second order
        at these few steps, where the commutator term would dominate the exponent.
        """
        tau = tau[:, None, None]
        frozen = tau * (self._cut_a[idx] + offset[:, None, None] * self._cut_da[idx])
        if self.commutator_free:
            return frozen
        return frozen + (tau ** 2 * length[:, None, None] / 12.0) * self._cut_k[idx]

    def _force_rows(self, terms: np.ndarray) -> np.ndarray:
        return self.dyn.mesh_force_row(terms)

    def outputs(self, z: np.ndarray, phi: np.ndarray, terms: np.ndarray,
                rows: Sequence[int] | None = None) -> np.ndarray:
        """
        Return the channels (n_ch, n) at states ``z`` (n, 13) (deviations only).

        The same rows as :func:`.equations.channel_rows` (accelerations from Eqs. 21-22,
        the mesh force and stiffness zero while the teeth are apart), computed from the
        state and its derivative without forming the system matrices.
        """
        dyn = self.dyn
        names = self.channels if rows is None else [self.channels[i] for i in rows]
        q, qd = z[:, :NQ], z[:, NQ:NX]
        force = terms[:, 0] * (q @ dyn.g) + dyn.cm * (qd @ dyn.g)
        on = force >= 0.0
        need_accel = any(n.endswith('_accel') for n in names)
        accel = (state_derivative(dyn, terms, z, on, self.drive_torque)[:, NQ:NX]
                 if need_accel else None)
        out = np.empty((len(names), len(z)))
        for i, name in enumerate(names):
            if name.endswith(('_disp', '_vel', '_accel')):
                body, kind = name.rsplit('_', 1)
                j = _TRANSLATIONS.index(body)
                out[i] = q[:, j] if kind == 'disp' else qd[:, j] if kind == 'vel' else accel[:, j]
            elif name in _STATE_COLUMN:
                out[i] = z[:, _STATE_COLUMN[name]]
            elif name == 'transmission_error':
                out[i] = q @ dyn.g
            elif name == 'mesh_force':
                out[i] = np.where(on, force, 0.0)
            elif name == 'mesh_stiffness':
                out[i] = np.where(on, terms[:, 0], 0.0)
            else:
                raise ValueError(f'unknown channel {name!r}')
        return out


def _expm_batch(a: np.ndarray) -> np.ndarray:
    """
    Return expm of a batch (n, m, m) by scaling and squaring with an 18-term Taylor series.

    The batch shares one scaling (from its largest 1-norm, brought below 1/2), so the
    series' remainder is below 1e-20 of the result; batched products, no Python loop over
    the matrices (scipy.linalg.expm loops over a batch).
    """
    a = np.asarray(a, dtype=float)
    if a.shape[0] == 0:
        return a.copy()
    norm = float(np.max(np.sum(np.abs(a), axis=-2)))
    s = max(0, int(math.ceil(math.log2(max(norm, 1e-300) / 0.5))))
    x = a / 2.0 ** s
    eye = np.broadcast_to(np.eye(a.shape[-1]), a.shape)
    out = eye + x / 18.0
    for k in range(17, 0, -1):            # Horner: I + x (I + x/2 (I + x/3 ...))
        out = eye + (x @ out) / k
    for _ in range(s):
        out = out @ out
    return out


def _chain_py(z0, e, j, u, omega, alpha, which, om1, om2, d, free, rows, a_nodes, a_free,
              h, z):
    """
    Chain the steps: z[k + 1] = P_k [z[k], alpha_k] (the kernel of :meth:`integrate`).

    P_k (12 x 14) is the table propagator interpolated over the nodes j[k] .. j[k] + 3 with
    the weights u[k] (4,) for the speed omega[k] (the polynomial ``e[0] + w e[1] + w^2 e[2]``;
    a single table ``e[0]`` for one speed); for a split step (which[k] >= 0) the
    exponentials of the two parts' balanced exponents om1, om2 act on the state
    (:func:`_taylor_py`, the balance ``d``); the free-flight ``free`` is used when the mesh
    force ``rows[k] . z[k]`` is negative.  z[k, 12] = 1.

    Contact events: when the force at the step's end node has the other sign, the step is
    redone in two parts at the instant the force crosses zero (located by three rounds
    of regula falsi on the force, the states of the parts from the balanced system
    matrices ``a_nodes`` (interpolated as P_k) and ``a_free``): the event is located within
    the step instead of at a node, so the state after a contact loss or an impact is of the
    second order in h instead of the first.
    """
    n = len(j)
    nx = e.shape[2]
    na = nx + 2
    z[0] = z0
    za = np.empty(na)
    v = np.empty(na)
    r = np.empty(na)
    t = np.empty(na)
    p = np.empty((nx, na))
    ac = np.empty((na, na))
    for k in range(n):
        za[:nx + 1] = z[k]
        za[nx + 1] = alpha[k]
        force = 0.0
        for c in range(nx + 1):
            force += rows[k, c] * z[k, c]
        if force >= 0.0 and which[k] >= 0:
            for c in range(na):
                v[c] = za[c] * d[c]
            for part in range(2):
                _taylor(om1[which[k]] if part == 0 else om2[which[k]], 1.0, v, r, t)
                for c in range(na):
                    v[c] = r[c]
            for c in range(nx):
                z[k + 1, c] = v[c] / d[c]
            z[k + 1, nx] = 1.0
            continue
        contact = force >= 0.0
        if not contact:
            p[:, :] = free
        else:
            w = omega[k]
            jk = j[k]
            top = e.shape[0] - 1
            for ri in range(nx):
                for c in range(na):
                    acc = 0.0
                    for i in range(4):
                        a0 = e[top, jk + i, ri, c]
                        for m in range(top - 1, -1, -1):    # Horner in the speed
                            a0 = e[m, jk + i, ri, c] + w * a0
                        acc += u[k, i] * a0
                    p[ri, c] = acc
        for ri in range(nx):
            acc = 0.0
            for c in range(na):
                acc += p[ri, c] * za[c]
            z[k + 1, ri] = acc
        z[k + 1, nx] = 1.0
        end_force = 0.0
        for c in range(nx + 1):
            end_force += rows[k + 1, c] * z[k + 1, c]
        if which[k] >= 0 or (end_force >= 0.0) == contact:
            continue
        # a contact event inside the step: the contact system matrix at the step
        jk = j[k]
        for a in range(na):
            for b in range(na):
                acc = 0.0
                for i in range(4):
                    acc += u[k, i] * a_nodes[jk + i, a, b]
                ac[a, b] = acc
        lo, hi = 0.0, 1.0
        g_lo, g_hi = force, end_force
        theta = 0.5
        for it in range(4):
            theta = lo + (hi - lo) * g_lo / (g_lo - g_hi) if g_lo != g_hi else 0.5 * (lo + hi)
            if it == 3:
                break
            # the state at theta in the step's first mode, and its force
            for c in range(na):
                v[c] = za[c] * d[c]
            _taylor(ac if contact else a_free, theta * h, v, r, t)
            g = 0.0
            for c in range(nx + 1):
                g += ((1.0 - theta) * rows[k, c] + theta * rows[k + 1, c]) * r[c] / d[c]
            if (g >= 0.0) == (g_lo >= 0.0):
                lo, g_lo = theta, g
            else:
                hi, g_hi = theta, g
        for c in range(na):
            v[c] = za[c] * d[c]
        _taylor(ac if contact else a_free, theta * h, v, r, t)
        for c in range(na):
            v[c] = r[c]
        _taylor(a_free if contact else ac, (1.0 - theta) * h, v, r, t)
        for c in range(nx):
            z[k + 1, c] = r[c] / d[c]
        z[k + 1, nx] = 1.0


def _taylor_py(a, tau, v, r, t):
    """
    Set r = expm(tau a) v by Taylor series of degree 18 (Horner); v is overwritten.

    Scaled so that the series' argument has ||.||_inf <= 1 (Higham's scaling and
    squaring): the series alone fails where damping makes h |lambda| >> 1 (a stiff
    bearing damper on a light gear).  Up to 8 pieces, the series is applied to the
    vector piece by piece (one piece: the plain series); beyond, the matrix of the
    scaled series is squared (log2 of the norm squarings instead of as many pieces).
    t: scratch.
    """
    na = len(v)
    norm = 0.0
    for i in range(na):
        row = 0.0
        for b in range(na):
            row += abs(a[i, b])
        norm = max(norm, row)
    pieces = max(1, int(math.ceil(abs(tau) * norm)))
    if pieces > 8:
        squarings = int(math.ceil(math.log2(pieces)))
        x = a * (tau / 2.0 ** squarings)
        m_out = np.eye(na)
        tmp = np.empty((na, na))
        for m in range(18, 0, -1):           # Horner: I + x (I + x/2 (I + x/3 ...))
            for i in range(na):
                for b in range(na):
                    acc = 0.0
                    for c in range(na):
                        acc += x[i, c] * m_out[c, b]
                    tmp[i, b] = acc / m
            for i in range(na):
                for b in range(na):
                    m_out[i, b] = tmp[i, b] + (1.0 if i == b else 0.0)
        for _ in range(squarings):
            for i in range(na):
                for b in range(na):
                    acc = 0.0
                    for c in range(na):
                        acc += m_out[i, c] * m_out[c, b]
                    tmp[i, b] = acc
            for i in range(na):
                for b in range(na):
                    m_out[i, b] = tmp[i, b]
        for i in range(na):
            acc = 0.0
            for b in range(na):
                acc += m_out[i, b] * v[b]
            r[i] = acc
        return
    step = tau / pieces
    for piece in range(pieces):
        if piece:
            for c in range(na):
                v[c] = r[c]
        for c in range(na):
            r[c] = v[c]
        for m in range(18, 0, -1):
            for i in range(na):
                acc = 0.0
                for b in range(na):
                    acc += a[i, b] * r[b]
                t[i] = acc
            for i in range(na):
                r[i] = v[i] + step * t[i] / m


def _decimate_py(raw, fir, start, sub, out):
    """out[c, s] = sum_m fir[m] raw[c, start + s sub + m], in a fixed order."""
    n_ch, n = out.shape
    for c in range(n_ch):
        for s in range(n):
            base = start + s * sub
            acc = 0.0
            for m in range(len(fir)):
                acc += fir[m] * raw[c, base + m]
            out[c, s] = acc


COMPILED = importlib.util.find_spec('numba') is not None
"""True when numba is installed: the kernels run compiled (loaded at their first call)."""


def _load_kernels() -> None:
    """
    Bind the kernels: numba's compiled ones (from its cache), else the plain functions.

    Called at the first call of a kernel, so that a process on the tabulated path never
    imports numba (a few tenths of a second).
    """
    global _taylor, _chain, _decimate, COMPILED
    try:                     # the kernels compiled (a step costs a few hundred flops)
        import numba
    except ImportError:      # plain Python: correct, far slower than real time
        _taylor, _chain, _decimate, COMPILED = _taylor_py, _chain_py, _decimate_py, False
        return
    jit = numba.njit(cache=True, nogil=True)
    _taylor, _chain, _decimate = jit(_taylor_py), jit(_chain_py), jit(_decimate_py)


def _taylor(*args):
    """:func:`_taylor_py`, compiled once the kernels are loaded (:func:`_load_kernels`)."""
    _load_kernels()
    return _taylor(*args)


def _chain(*args):
    """:func:`_chain_py`, compiled once the kernels are loaded (:func:`_load_kernels`)."""
    _load_kernels()
    return _chain(*args)


def _decimate(*args):
    """:func:`_decimate_py`, compiled once the kernels are loaded (:func:`_load_kernels`)."""
    _load_kernels()
    return _decimate(*args)


def warm_up() -> None:
    """
    Load the compiled kernels now (from numba's cache), not at the first stepped block.

    The first call of a compiled kernel in a process loads its machine code (0.1-0.2 s,
    holding the interpreter lock): a node calls this before its clock starts, so that a
    later switch to the stepping path does not delay the stream.
    """
    na = NZ + 1
    z = np.zeros((2, NZ))
    _chain(np.zeros(NZ), np.zeros((1, 4, NX, na)), np.zeros(1, dtype=np.intp),
           np.zeros((1, 4)), np.zeros(1), np.zeros(1), np.full(1, -1, dtype=np.intp),
           np.zeros((0, na, na)), np.zeros((0, na, na)), np.ones(na), np.zeros((NX, na)),
           np.zeros((2, NZ)), np.zeros((4, na, na)), np.zeros((na, na)), 1e-6, z)
    _decimate(np.zeros((1, 8)), np.zeros(4), 0, 2, np.zeros((1, 2)))


class SteppingStream:
    """
    A running stepped stream: its model, state, speed profile and the samples ahead.

    Samples are integrated in internal blocks of a fixed number of steps counted from
    ``n0`` (the sample at which the stream starts), so the output does not depend on how
    :meth:`take` is called.  With the anti-alias filter on, the sensor channels at every
    step node are kept for the FIR (zero phase: it needs ``model.delay`` samples beyond
    the ones delivered); before the stream's first sample the FIR sees ``history`` (the
    node values of the stream this one continues) or, without it, the first node's value
    held constant.
    """

    def __init__(self, model: SteppingModel, z: np.ndarray, n0: int,
                 profile: SpeedProfile, history: np.ndarray | None = None):
        self.model = model
        self.profile = profile
        self.n0 = int(n0)
        self._next = int(n0)                  # next sample to deliver
        self._k = int(n0)                     # sample node the integration has reached
        self._z = np.asarray(z, dtype=float).copy()
        sub = model.substeps
        self._half = model.delay * sub        # FIR half length in step nodes
        self._filtering = model._fir is not None and bool(model.sensor_rows)
        self._history = history
        self._s0 = self._k                    # first buffered sample
        self._blocks: list[tuple] = []        # (data, phi, omega, z) per integrated block
        self._buf = None                      # the blocks joined: (data, phi, omega, z)
        self._r0 = self._k * sub              # first buffered step node
        self._raw_blocks: list[np.ndarray] = []
        self._raw = np.zeros((len(model.sensor_rows), 0))

    @property
    def next_sample(self) -> int:
        return self._next

    def state(self) -> np.ndarray:
        """Return the state at the next sample to deliver: [q, q', 1] (13,)."""
        self._integrate_to(self._next + 1)
        return self._joined()[3][self._next - self._s0].copy()

    def nominal(self) -> tuple[float, float]:
        """Return the nominal pinion angle and speed at the next sample."""
        t = self._next / self.model.sample_rate
        return float(self.profile.angle(t)), float(self.profile.omega(t))

    def sensor_history(self) -> np.ndarray | None:
        """Return the sensor values at the step nodes before the next sample (FIR memory)."""
        if not self._filtering:
            return None
        raw = self._raw_joined()
        end = self._next * self.model.substeps - self._r0
        return raw[:, :max(end, 0)].copy()

    def take(self, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return the next ``n`` samples: channels (n_ch, n), nominal angles and speeds."""
        n = int(n)
        end = self._next + n
        self._integrate_to(end + (self.model.delay + 1 if self._filtering else 0))
        data, phi, omega, _ = self._joined()
        i = self._next - self._s0
        out = data[:, i:i + n].copy()
        if self._filtering and n:
            sub = self.model.substeps
            raw = self._raw_joined()
            acc = np.empty((raw.shape[0], n))
            _decimate(raw, self.model._fir, self._next * sub - self._r0 - self._half, sub,
                      acc)
            out[self.model.sensor_rows] = acc
        result = out, phi[i:i + n].copy(), omega[i:i + n].copy()
        self._next = end
        self._trim()
        return result

    # -- internals -------------------------------------------------------------------
    def _joined(self):
        if self._blocks:
            parts = ([self._buf] if self._buf is not None else []) + self._blocks
            self._buf = (np.concatenate([p[0] for p in parts], axis=1),
                         *(np.concatenate([p[k] for p in parts]) for k in (1, 2, 3)))
            self._blocks = []
        return self._buf

    def _raw_joined(self) -> np.ndarray:
        if self._raw_blocks:
            self._raw = np.concatenate([self._raw, *self._raw_blocks], axis=1)
            self._raw_blocks = []
        return self._raw

    def _integrate_to(self, end: int) -> None:
        """Integrate whole blocks until the samples [.., end) exist."""
        while self._k < end:
            self._block()

    def _block(self) -> None:
        model = self.model
        sub = model.substeps
        n_steps = _BLOCK_STEPS - _BLOCK_STEPS % sub
        samples = n_steps // sub
        first = self._k
        z, phi, terms = model.integrate(self._z, first / model.sample_rate, n_steps,
                                        self.profile)
        if not (np.all(np.isfinite(z[-1])) and np.max(np.abs(z[:, :TP])) < model.diverged_m):
            raise UnstableModel(f'the stepped motion diverges near t = '
                                f'{first / model.sample_rate:.3f} s (a bearing displacement '
                                f'beyond {model.diverged_m:.3g} m or not finite)')
        sel = slice(0, n_steps, sub)
        t = np.arange(first, first + samples) / model.sample_rate
        self._blocks.append((model.outputs(z[sel], phi[sel], terms[sel]), phi[sel],
                             self.profile.omega(t), z[sel]))
        if self._filtering:
            raw = model.step_means(z, phi, terms)
            if self._raw.shape[1] == 0 and not self._raw_blocks:
                h = self._history             # what the FIR sees before the first node
                pre = (h[:, -self._half:] if h is not None and h.shape[1] >= self._half
                       else np.repeat(raw[:, :1], self._half, axis=1))
                self._raw_blocks.append(pre)
                self._r0 = first * sub - self._half
            self._raw_blocks.append(raw)
        self._k = first + samples
        self._z = z[-1]

    def _trim(self) -> None:
        """Forget what no later sample needs."""
        drop = self._next - self._s0
        if drop > 0 and self._buf is not None:
            d, p, w, zz = self._buf
            self._buf = (d[:, drop:], p[drop:], w[drop:], zz[drop:])
            self._s0 = self._next
        if self._filtering:
            keep_from = self._next * self.model.substeps - 2 * self._half
            cut = keep_from - self._r0
            if cut > 0:
                self._raw = self._raw_joined()[:, cut:]
                self._r0 = keep_from
