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
Propagation of the gear model over a revolution: grid, propagators, periodic orbit.

Without contact loss the model (:mod:`.equations`) is linear and periodic in the pinion
revolution (LTV).  A revolution is cut into intervals on an angle grid that contains every
tooth entry, tooth exit and pitch-point crossing (the discontinuities of ``k`` and of the
friction sign), so that the coefficients are smooth inside each interval.  Each interval
gets an exact-form exponential propagator: fourth-order Magnus (two Gauss points, one
commutator) on the affine system, evaluated with ``scipy.linalg.expm`` batched over the
intervals.  Their product is the monodromy matrix ``M``; the periodic steady state is
``z0 = (I - M)^-1 eta`` (a run starts in it: no start-up transient).  A homogeneous
transient (after a parameter change) is propagated with block-local products of the
interval propagators (:meth:`PeriodicModel.transient_nodes`).

Outputs of the periodic orbit (:class:`PeriodicModel`): when the samples per revolution are
an integer (2000 rpm at 51.2 kHz: 1536) the grid is aligned with the samples and each
channel is a table replayed by index; otherwise each channel is a cubic Hermite polynomial
per interval (value and time derivative at both ends, one-sided at the discontinuities)
evaluated at the sample angles.  A sample that falls exactly on a discontinuity takes the
value just after it.

Anti-alias filter (``anti_alias_cutoff_hz``, 0 = off): the sensor channels (``*_disp``,
``*_vel``, ``*_accel``) of the periodic orbit are filtered in continuous time by an ideal
zero-phase brick-wall at the cutoff: the line spectrum of the orbit up to the cutoff order
is integrated from the Hermite polynomials (:meth:`PeriodicModel._build_filter`) and
evaluated at the sample phases (an inverse FFT table at integer samples per revolution, a
band-limited quintic table otherwise).

Pure module: no ROS import.
"""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np
import scipy.linalg

from .equations import (channel_rows, GearDynamics, NQ, NX, NZ, SEARCH, SIDE, SNAP,
                        state_channels, TP, TWO_PI)
from .params import ParameterError

__all__ = ['PeriodicModel', 'magnus', 'expm_scaled', 'UnstableModel']


class UnstableModel(ArithmeticError):
    """
    The model has no bounded motion.

    Raised by a tabulated revolution without a stable periodic steady state (Floquet,
    Eq. 21) and by a stepped stream whose state leaves any physical bound.
    """


def expm_scaled(dyn: GearDynamics, omegas: np.ndarray) -> np.ndarray:
    """Return expm of a batch of (n, m, m) exponents, balanced by the state scaling first."""
    m = omegas.shape[-1]
    d = np.concatenate([dyn.scale, np.ones(m - NX)])
    scaled = omegas * d[:, None] / d[None, :]
    out = scipy.linalg.expm(scaled)
    return out / d[:, None] * d[None, :]


_G1, _G2 = 0.5 - math.sqrt(3) / 6, 0.5 + math.sqrt(3) / 6


def magnus(dyn: GearDynamics, phi0, phi1, contact=True, drive_torque=None) -> np.ndarray:
    """
    Return the propagators over [phi0, phi1] (fourth-order Magnus, Eqs. 21-22).

    Propagators over [phi0, phi1] (arrays): fourth-order Magnus, two Gauss points
    (Eqs. 21-22 as z' = A(t) z with the coefficients smooth inside each interval).
    """
    phi0, phi1 = np.asarray(phi0, dtype=float), np.asarray(phi1, dtype=float)
    dphi = phi1 - phi0
    h = dphi / dyn.omega
    t1 = dyn.mesh_terms(phi0 + _G1 * dphi)
    t2 = dyn.mesh_terms(phi0 + _G2 * dphi)
    a1 = dyn.system_matrix(t1, contact, drive_torque)
    a2 = dyn.system_matrix(t2, contact, drive_torque)
    hh = h[..., None, None]
    om = 0.5 * hh * (a1 + a2) + (math.sqrt(3) / 12) * hh ** 2 * (a2 @ a1 - a1 @ a2)
    return expm_scaled(dyn, om)


def _side_terms(dyn: GearDynamics, phi0, phi1):
    """
    Return the one-sided mesh terms and their time derivatives at both interval ends.

    Mesh terms and their time derivatives at the right of phi0 and the left of phi1
    (one-sided, three-point differences inside the interval).
    """
    dphi = phi1 - phi0
    d = np.minimum(dphi / 4.0, 1e-5)
    pts = np.stack([phi0 + SIDE, phi0 + SIDE + d, phi0 + SIDE + 2 * d,
                    phi1 - SIDE, phi1 - SIDE - d, phi1 - SIDE - 2 * d], axis=-1)
    t = dyn.mesh_terms(pts)
    dd = (d * 2.0 / dyn.omega)[:, None]
    tl, tr = t[:, 0], t[:, 3]
    rl = (-3 * t[:, 0] + 4 * t[:, 1] - t[:, 2]) / dd
    rr = (3 * t[:, 3] - 4 * t[:, 4] + t[:, 5]) / dd
    return tl, rl, tr, rr


# -- the periodic model of one operating point --------------------------------------------
_BLOCK = 32     # intervals per block of the block-local propagator products


class PeriodicModel:
    """
    Propagators, periodic steady state and output tables of one operating point.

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
        self.channels = state_channels(channels)
        self.sample_rate = float(sample_rate)
        self.dphi_sample = dyn.omega / self.sample_rate
        spr = TWO_PI / self.dphi_sample
        self.samples_per_rev = int(round(spr)) if abs(spr - round(spr)) < 1e-9 * spr else None
        w_max = dyn.natural_frequency_max()
        h_max = TWO_PI / (steps_per_period * w_max) * dyn.omega     # rad of pinion angle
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
            n = max(8, int(math.ceil(TWO_PI / h_max)))
            base = TWO_PI * np.arange(n) / n
            self.phase_offset, self.substeps = None, None
            self._base = (0.0, TWO_PI / n, n)
        disc = dyn.discontinuities()
        j = np.searchsorted(disc, base)
        for cand in (np.clip(j - 1, 0, len(disc) - 1), np.clip(j, 0, len(disc) - 1)):
            base = np.where(np.abs(base - disc[cand]) < SNAP, disc[cand], base)
        nodes = np.unique(np.concatenate([base, disc, [0.0, TWO_PI]]))
        nodes = nodes[(nodes >= 0.0) & (nodes <= TWO_PI)]
        nodes = nodes[np.concatenate([[True], np.diff(nodes) > SNAP])]
        nodes[-1] = TWO_PI
        self.nodes = nodes
        self.n_int = len(nodes) - 1
        self.dt = np.diff(nodes) / dyn.omega
        self.inv_dphi = 1.0 / np.diff(nodes)

    # -- propagators and the periodic orbit --------------------------------------------
    def _build_propagators(self) -> None:
        """
        Build the propagators, the monodromy matrix, the periodic orbit and T0.

        Magnus propagators per interval, the monodromy matrix, the periodic orbit
        z0 = (I - M)^-1 eta, and T0 such that the pinion's mean angle deviation is zero.
        """
        k = self.n_int
        phi14 = magnus(self.dyn, self.nodes[:-1], self.nodes[1:], True, None)
        psi = np.empty((k + 1, NZ + 1, NZ + 1))
        psi[0] = np.eye(NZ + 1)
        for i in range(k):
            psi[i + 1] = phi14[i] @ psi[i]
        mono = psi[-1, :NX, :NX]
        if not np.all(np.isfinite(psi[-1])):
            raise UnstableModel('the propagators of a revolution overflow: the model has no '
                                'steady state (unstable)')
        multiplier = float(np.max(np.abs(np.linalg.eigvals(mono))))
        if multiplier > 1.0 + 1e-6:      # 1 within rounding: undamped, conservative
            raise UnstableModel(f'the largest Floquet multiplier of a revolution is '
                                f'{multiplier:.6g} > 1: the model has no stable steady state')
        lhs = np.eye(NX) - mono
        if np.linalg.cond(lhs) > 1e14:
            raise UnstableModel('a Floquet multiplier of a revolution is 1: the model has no '
                                'unique periodic steady state')
        za = psi[:, :NX, :NX] @ np.linalg.solve(lhs, psi[-1, :NX, NX]) + psi[:, :NX, NX]
        zb = psi[:, :NX, :NX] @ np.linalg.solve(lhs, psi[-1, :NX, NZ]) + psi[:, :NX, NZ]

        def mean_angle(z):     # Hermite quadrature of theta_p over the revolution
            y, yd = z[:, TP], z[:, NQ + TP]
            return float(np.sum(self.dt / 2 * (y[:-1] + y[1:])
                                + self.dt ** 2 / 12 * (yd[:-1] - yd[1:]))) / self.dt.sum()

        t0 = -mean_angle(za) / mean_angle(zb)
        self.drive_torque = t0
        self.dyn.drive_torque_ff = t0
        self.phi = phi14[:, :NZ, :NZ].copy()
        self.phi[:, :NZ, NX] += t0 * phi14[:, :NZ, NZ]
        self.phi_h = np.ascontiguousarray(self.phi[:, :NX, :NX])
        self.monodromy = mono.copy()
        self.floquet_max = multiplier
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
        """
        Return True if a transient from the periodic orbit keeps the teeth in contact.

        True if the trajectory with deviation e (12,) from the periodic orbit at the
        start of a revolution keeps a non-negative mesh force at every grid node of it
        (the linear time-varying model, Eq. 21 with N = k delta + c delta', holds).
        """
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
        """
        Build the cubic Hermite coefficients of the periodic orbit per interval and channel.

        Cubic Hermite coefficients of the periodic orbit per interval and channel,
        (K, n_ch, 4), from the values and time derivatives at both (one-sided) ends.
        """
        dyn = self.dyn
        al = dyn.system_matrix(self.terms_l, True, self.drive_torque)
        ar = dyn.system_matrix(self.terms_r, True, self.drive_torque)
        dal = dyn.system_matrix_rate(self.terms_l, self.rates_l)
        dar = dyn.system_matrix_rate(self.terms_r, self.rates_r)
        cl, dcl = channel_rows(dyn, self.channels, al, self.terms_l, True, dal, self.rates_l)
        cr, dcr = channel_rows(dyn, self.channels, ar, self.terms_r, True, dar, self.rates_r)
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
        cells = TWO_PI * np.arange(ncell) / ncell
        first = np.searchsorted(self.nodes, cells + SEARCH, side='right') - 1
        self._cell_first = np.clip(first, 0, self.n_int - 1).astype(np.intp)
        last = np.searchsorted(self.nodes, np.append(cells[1:], TWO_PI), side='left')
        self._cell_passes = int(max(1, np.max(last - self._cell_first)))

    def _build_sample_tables_exact(self) -> None:
        """Sample-aligned tables: every sample is a grid node, its value is exact."""
        p = self.samples_per_rev
        phase = self.phase_offset + self.dphi_sample * np.arange(p)
        idx = np.searchsorted(self.nodes, phase + SEARCH, side='right') - 1
        self.sample_node = idx
        dyn = self.dyn
        terms = self.terms_l[idx]
        a = dyn.system_matrix(terms, True, self.drive_torque)
        c = channel_rows(dyn, self.channels, a, terms)         # (P, n_ch, NZ)
        self.table = np.ascontiguousarray(np.einsum('pcj,pj->cp', c, self.z[idx]))
        self.rows_h = np.ascontiguousarray(c[..., :NX].transpose(1, 2, 0))     # (n_ch, 12, P)
        # the samples of a revolution per unit deviation at its start (n_ch, P, 12): a
        # transient revolution is the table plus transient_basis @ e (homogeneous part of
        # Eq. 21: deviation at sample j = Psi(node of j <- node 0) e)
        self.transient_basis = np.ascontiguousarray(
            np.einsum('cjp,pjk->cpk', self.rows_h, self._psi_h[idx]))

    def sample_tables(self, phase_offset: float) -> np.ndarray | None:
        """
        Return the periodic channel table at the sample phases, or None.

        Periodic channel table (n_ch, P) for samples at phase_offset + j dphi, or None
        if the grid is not aligned with them (then use :meth:`hermite`).
        """
        if self.table is not None and abs(phase_offset - self.phase_offset) < SNAP:
            return self.table
        return None

    def hermite(self, phase: np.ndarray, out: np.ndarray | None = None,
                coef: np.ndarray | None = None) -> np.ndarray:
        """
        Evaluate the periodic orbit's channels at revolution phases.

        Periodic orbit's channels at revolution phases (n,) -> (n_ch, n), into ``out``
        (unfiltered point values; ``coef``: a row subset of :attr:`coef`).

        The interval of each phase comes from a uniform cell table plus a few compares (the
        grid is uniform apart from the inserted discontinuities), cheaper than a search.
        """
        if self.coef is None:
            self._build_hermite_tables()
        ncell = len(self._cell_first)
        b = np.minimum((phase * (ncell / TWO_PI)).astype(np.intp), ncell - 1)
        np.maximum(b, 0, out=b)
        i = self._cell_first[b]
        ps = phase + SEARCH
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
        """
        Line spectrum of the sensor channels of the periodic orbit up to the cutoff.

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
        f_shaft = self.dyn.omega / TWO_PI
        m_max = int(math.floor(cutoff_hz / f_shaft * (1.0 + 1e-12)))
        self.orders_max = m_max
        if self.coef is None:
            self._build_hermite_tables()
        self._coef_sensor = np.ascontiguousarray(self.coef[:, self.sensor_rows])
        self._coef_other = np.ascontiguousarray(self.coef[:, self.other_rows])
        self.spectrum = self._line_spectrum(self._coef_sensor, m_max)

    def _line_spectrum(self, coef: np.ndarray, m_max: int) -> np.ndarray:
        """
        Return the line spectrum c_m of a piecewise cubic on the grid.

        c_m = 1/(2 pi) int_0^{2 pi} y(phi) exp(-i m phi) dphi, m = 0..m_max, of the
        piecewise cubic (4, n_ch, K) on the grid: (n_ch, m_max + 1) complex.
        """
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
        self.line_terms = len(irr) * ng * (m_max + 1)     # of the direct sum (cost.py)
        if len(irr):                # intervals split by a discontinuity: direct sum
            pts = (nodes[irr, None] + u * dphi[irr, None]).ravel()
            yw = (y[:, irr] * (wg * dphi[irr, None])).reshape(n_ch, -1)
            step = max(1, int(4e6 // (m_max + 1)))
            for a in range(0, len(pts), step):
                e = np.exp(-1j * np.outer(pts[a:a + step], orders))
                c += yw[:, a:a + step] @ e
        c /= TWO_PI
        if regular.any():           # the low-pass of cubic Hermite interpolation
            c /= _hermite_gain(orders * delta, u, wg)
        c[:, 0] = c[:, 0].real
        return c

    def filtered_samples(self, phase_offset: float) -> np.ndarray:
        """
        Return the filtered sensor channels at the samples of one revolution.

        Filtered sensor channels (n_sensor, P) at the samples phase_offset + j dphi of
        one revolution (P samples per revolution, an integer).
        """
        p = self.samples_per_rev
        m = self.orders_max
        if 2 * m >= p:
            raise ParameterError('anti_alias_cutoff_hz', 'must be below the Nyquist '
                                                         'frequency of sample_rate_hz')
        x = np.zeros((len(self.sensor_rows), p // 2 + 1), dtype=complex)
        x[:, :m + 1] = self.spectrum * np.exp(1j * np.arange(m + 1) * phase_offset) * p
        return np.fft.irfft(x, n=p, axis=-1)

    def _build_fine(self) -> None:
        """
        Build the band-limited table of the filtered sensor channels for any phase.

        Quintic Hermite coefficients, one row (6, n_sensor) per cell, from the exact values
        and first and second derivatives of the truncated series at L uniform phases (L >= 14
        (M + 1), a power of two, at most 2^20; small enough to stay in cache).  Its error on
        a line of order m is at most (2 pi m / L)^6 / 46080 of it: 1.6e-7 at the cutoff
        order, 1e-8 at order 360 (the largest line) for 2137 rpm (L = 8192).
        """
        m = self.orders_max
        n = 1 << max(10, int(math.ceil(math.log2(14 * (m + 1)))))
        n = min(n, 1 << 20)
        h = TWO_PI / n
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
        """Return the filtered sensor channels (n_sensor, n) at revolution phases in [0, 2 pi)."""
        if self._fine is None:
            self._build_fine()
        n, tab = self._fine
        x = phase * (n / TWO_PI)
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
        """
        Return the channels as delivered of the periodic orbit at revolution phases.

        The channels as delivered (sensor channels filtered when the filter is on) of
        the periodic orbit at revolution phases, into out (n_ch, n).
        """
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
        return int(np.clip(np.searchsorted(self.nodes, phase + SEARCH, side='right') - 1,
                           0, self.n_int - 1))

    def propagate(self, z: np.ndarray, phi0: float, phi1: float, contact=True) -> np.ndarray:
        """Exact state at phi1 from z at phi0 inside one interval (one-off propagator)."""
        if phi1 - phi0 <= SNAP:
            return z.copy()
        if contact:
            pr = magnus(self.dyn, np.array([phi0]), np.array([phi1]), True,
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
            cache[key] = expm_scaled(self.dyn, (a * dt)[None])[0]
        return cache[key]


def _gauss_points(w_max: float) -> int:
    """
    Return the number of Gauss-Legendre points per interval for |w| <= w_max.

    Gauss-Legendre points per interval that integrate cubic x exp(-i w u) on [0, 1] to
    1e-15 for |w| <= w_max (remainder (n!)^4 / ((2n+1) ((2n)!)^3) max|f^(2n)|).
    """
    w = max(float(w_max), 1e-3)
    for n in range(3, 200):
        rem = math.exp(4 * math.lgamma(n + 1) - math.log(2 * n + 1) - 3 * math.lgamma(2 * n + 1))
        deriv = sum(math.comb(2 * n, k) * math.factorial(k) * w ** (2 * n - k) for k in range(4))
        if rem * deriv < 1e-15:
            return n
    return 200


def _hermite_gain(w: np.ndarray, u: np.ndarray, wg: np.ndarray) -> np.ndarray:
    """
    Return the Fourier gain of cubic Hermite interpolation of exp(i w u).

    Fourier gain of cubic Hermite interpolation (exact values and derivatives at the
    nodes) of exp(i w u) on a uniform grid: int_0^1 p(u) exp(-i w u) du.
    """
    w = np.asarray(w, dtype=float)[:, None]
    h00, h10 = 2 * u ** 3 - 3 * u ** 2 + 1, u ** 3 - 2 * u ** 2 + u
    h01, h11 = 3 * u ** 2 - 2 * u ** 3, u ** 3 - u ** 2
    e = np.exp(1j * w)
    p = h00 + 1j * w * h10 + e * (h01 + 1j * w * h11)
    return (p * np.exp(-1j * w * u) * wg).sum(axis=1)
