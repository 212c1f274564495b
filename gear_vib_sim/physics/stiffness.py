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
Time-varying mesh stiffness of a spur gear pair with a pinion tooth root crack.

Potential energy method of Chen & Shao (2011), section 1:

* per tooth, the bending, shear and axial compressive compliances of a non-uniform
  cantilever (Eqs. 4-6), with the cracked sections of Eqs. 7-8 (h_q = h_c - q sin alpha_c);
* a crack along the width by slicing the tooth (Eqs. 15-16) with the depth profiles of
  Eq. 19 (Wc < W) and Eq. 20 (through the width);
* fillet-foundation compliance of Sainsot et al. (Eqs. 11-13), Hertzian contact (Eq. 10);
* one pair in mesh (Eqs. 14 and 17), two pairs in parallel in double contact.

Numerics (not in the paper; they only change how exactly the integrals are evaluated):
the cantilever integrals are split at every kink of the integrand (fillet/flank, flank/
involute, the crack tip, the section where h(y) = h_q) and evaluated by Gauss-Legendre
quadrature; the bending integral is expanded as a quadratic in the moment arm so that the
part of the tooth below the involute is integrated once per crack depth.  The width
integral of Eq. 16 is taken in the variable u with x = W - Wc + Wc u^2 (Eq. 19) or
x = W v^2 (Eq. 20), which removes the square-root singularity of the depth profile at the
crack front, so a few Gauss points are exact to many digits.

Pure module: no ROS import.
"""
from __future__ import annotations

import bisect
from dataclasses import dataclass, field
from functools import cached_property
import math
from typing import Any, Mapping

import numpy as np
from scipy.interpolate import CubicSpline

from .geometry import Gear, GearPair
from .params import ParameterError, resolve

__all__ = ['Crack', 'MeshStiffness', 'MeshCurve', 'hertz_stiffness', 'fillet_compliance',
           'SAINSOT_COEFFS']

# an angle within this fraction of a mesh period below its end belongs to the next period
# (MeshStiffness._slots and contacts_at)
_WRAP = 1e-12

# Sainsot, Velex & Duverger (2004) polynomial coefficients (Eq. 12, Table 1 of the paper,
# Chen & Shao 2011; see docs/model.md): rows L*, M*, P*, Q*; columns A, B, C, D, E, F.
SAINSOT_COEFFS = np.array([
    [-5.574e-5, -1.9986e-3, -2.3015e-4, 4.7702e-3, 0.0271, 6.8045],
    [60.111e-5, 28.100e-3, -83.431e-4, -9.9256e-3, 0.1624, 0.9086],
    [-50.952e-5, 185.50e-3, 0.0538e-4, 53.300e-3, 0.2895, 0.9236],
    [-6.2042e-5, 9.0889e-3, -4.0964e-4, 7.8297e-3, -0.1472, 0.6904],
])


@dataclass(frozen=True)
class Crack:
    """
    A straight root crack in one pinion tooth (Fig. 3-4).

    ``depth`` q0 at the face x = W, ``depth_end`` q2 at x = 0 (only for a crack through the
    width), ``length`` Wc along the width from x = W, ``angle`` alpha_c to the centre line
    (rad), ``start_height`` of the crack mouth along the centre line above the foot of the
    straight flank (the root circle without a root fillet, the fillet's top with one),
    ``tooth`` the index of the cracked pinion tooth.
    """

    depth: float = 0.0
    depth_end: float = 0.0
    length: float = 0.0
    angle: float = math.radians(60.0)
    start_height: float = 0.0
    tooth: int = 0

    @classmethod
    def from_params(cls, values: Mapping[str, Any] | None = None) -> 'Crack':
        v = resolve(values)
        return cls(depth=v['crack_depth_m'], depth_end=v['crack_depth_end_m'],
                   length=v['crack_length_m'], angle=math.radians(v['crack_angle_deg']),
                   start_height=v['crack_start_height_m'], tooth=v['cracked_tooth'])

    @property
    def is_healthy(self) -> bool:
        return self.depth == 0.0 or self.length == 0.0

    def through_width(self, face_width: float) -> bool:
        return self.length >= face_width * (1 - 1e-12)

    def depth_profile(self, x, face_width: float):
        """Crack depth q(x) along the width: Eq. 19 (Wc < W) or Eq. 20 (Wc = W)."""
        x = np.asarray(x, dtype=float)
        w = face_width
        if self.through_width(w):
            q0, q2 = self.depth, self.depth_end
            return np.sqrt((q0 ** 2 - q2 ** 2) * x / w + q2 ** 2)
        wc = self.length
        rel = np.clip((x + wc - w) / wc, 0.0, None) if wc > 0 else np.zeros_like(x)
        return self.depth * np.sqrt(rel)

    def validate(self, pair: GearPair) -> None:
        """Raise ParameterError if the crack does not fit the pinion tooth."""
        w = pair.face_width
        if self.length > w * (1 + 1e-9):
            raise ParameterError('crack_length_m', f'{self.length * 1e3:.4g} mm is longer than '
                                                   f'the face width {w * 1e3:.4g} mm')
        if self.depth_end > self.depth:
            raise ParameterError('crack_depth_end_m', 'q2 must not exceed q0, crack_depth_m (Eq. '
                                                      '20: the crack is deepest at the face '
                                                      'where it started)')
        g = pair.pinion
        room = g.y_base - g.y_flank_foot
        if self.start_height > room + 1e-15:
            raise ParameterError('crack_start_height_m',
                                 f'the crack must start below the involute, at most '
                                 f'{room * 1e3:.4g} mm above the foot of the flank')
        h_c = g.root_half_thickness(self.start_height)
        limit = h_c / math.sin(self.angle)
        if self.depth >= limit:
            raise ParameterError('crack_depth_m',
                                 f'{self.depth * 1e3:.4g} mm at {math.degrees(self.angle):.3g} '
                                 f'deg reaches the tooth centre line (limit '
                                 f'{limit * 1e3:.4g} mm); the model of Eqs. 7-8 holds only '
                                 'up to it')


def hertz_stiffness(pair: GearPair) -> float:
    """Hertzian contact stiffness Kh = pi E W / (4 (1 - nu^2)) (Eq. 10)."""
    return math.pi * pair.youngs_modulus * pair.face_width / (4 * (1 - pair.poisson_ratio ** 2))


def fillet_compliance(gear: Gear, face_width: float, youngs_modulus: float, alpha1):
    """
    1/Kf of one tooth for load angles ``alpha1`` (Sainsot et al., Eqs. 11-13).

    u_f = rb / cos(alpha1) - rf (where the load line crosses the centre line, measured from
    the root circle), S_f = 2 rf theta_f, h_fi = rf / r_int; theta_f is
    :attr:`Gear.foundation_angle` (parameter ``fillet_foundation_theta_f``).
    """
    theta_f = gear.foundation_angle
    hfi = gear.root_radius / gear.bore_radius
    a, b, c, d, e, f = SAINSOT_COEFFS.T
    lmpq = a / theta_f ** 2 + b * hfi ** 2 + c * hfi / theta_f + d / theta_f + e * hfi + f
    l_, m_, p_, q_ = lmpq
    alpha1 = np.asarray(alpha1, dtype=float)
    uf = gear.base_radius / np.cos(alpha1) - gear.root_radius
    ratio = uf / (2 * gear.root_radius * theta_f)
    return np.cos(alpha1) ** 2 / (face_width * youngs_modulus) * (
        l_ * ratio ** 2 + m_ * ratio + p_ * (1 + q_ * np.tan(alpha1) ** 2))


def _gauss(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre nodes and weights on [0, 1]."""
    x, w = np.polynomial.legendre.leggauss(n)
    return (x + 1) / 2, w / 2


@dataclass
class _Moments:
    """
    Integrals over a part of the tooth, per unit width, y measured from the root.

    J_k = int y^k / I dy (I = h_eff^3 / 12) and K = int 1 / A dy (A = h_eff).
    """

    j0: np.ndarray
    j1: np.ndarray
    j2: np.ndarray
    k0: np.ndarray

    def __add__(self, other: '_Moments') -> '_Moments':
        return _Moments(self.j0 + other.j0, self.j1 + other.j1, self.j2 + other.j2,
                        self.k0 + other.k0)


def _moments(y, dy_w, h_eff, axis=-1) -> _Moments:
    """Quadrature of the moments from nodes y, weights dy_w (dy per node) and h_eff."""
    inv_i = 12.0 / h_eff ** 3
    inv_a = 1.0 / h_eff
    return _Moments((inv_i * dy_w).sum(axis), (y * inv_i * dy_w).sum(axis),
                    (y * y * inv_i * dy_w).sum(axis), (inv_a * dy_w).sum(axis))


@dataclass(frozen=True)
class MeshCurve:
    """
    Mesh stiffness over one pinion revolution.

    ``angle``: pinion angles (rad) in [0, 2 pi); ``total``: mesh stiffness (N/m);
    ``pairs``: stiffness of the two pair slots (slot 0 = pair that entered last; 0 where
    not in contact), shape (n, 2); ``s``: their contact positions on the line of action.
    """

    angle: np.ndarray
    total: np.ndarray
    pairs: np.ndarray
    s: np.ndarray


@dataclass
class MeshStiffness:
    """
    Mesh stiffness model of one gear pair with (optionally) one cracked pinion tooth.

    ``n_profile`` Gauss points per part of the tooth profile, ``n_width`` across the width
    for a crack along the width.  The defaults are converged to better than 1e-5 relative
    (``bench/bench_stiffness.py`` prints the check).
    """

    pair: GearPair
    crack: Crack = field(default_factory=Crack)
    n_profile: int = 20
    n_width: int = 12

    def __post_init__(self) -> None:
        self.crack.validate(self.pair)
        self._nodes = _gauss(self.n_profile)

    @classmethod
    def from_params(cls, values: Mapping[str, Any] | None = None, **kw) -> 'MeshStiffness':
        v = resolve(values)
        return cls(GearPair.from_params(v), Crack.from_params(v), **kw)

    # -- one tooth -----------------------------------------------------------------
    @dataclass(frozen=True)
    class _CrackSections:
        """
        What Eqs. 7-8 need for crack depths q (arrays of the shape of q).

        The remaining half thickness h_q = h_c - q sin(alpha_c), the half thickness h_c at
        the crack mouth, and the centre-line coordinate y_tip of the crack tip (sections
        below it are intact).
        """

        h_q: np.ndarray
        h_c: float
        y_tip: np.ndarray

        def h_eff(self, y, h, qs=(...,)):
            """
            Return the section thickness h_x + h_side (Eq. 7-8).

            h_side = min(h_x, h_q) where the profile is not thicker than at the crack mouth, as
            in the paper; where it is (our flank bulges above the mouth), the crack takes off
            the same depth q sin(alpha_c) as at the mouth: h_side = min(h_x, h_q + (h_x - h_c)).
            Both are the same rule h_side = min(h_x, h_q + max(0, h_x - h_c)); it keeps a zero
            crack exactly healthy.
            """
            hq = self.h_q[qs]
            side = np.minimum(h, hq + np.maximum(0.0, h - self.h_c))
            return np.where(y >= self.y_tip[qs], h + side, 2 * h)

    def _crack_sections(self, q: np.ndarray) -> '_CrackSections':
        g = self.pair.pinion
        y_s = g.y_flank_foot + self.crack.start_height
        h_c = g.root_half_thickness(self.crack.start_height)
        return self._CrackSections(h_q=h_c - q * math.sin(self.crack.angle), h_c=h_c,
                                   y_tip=y_s - q * math.cos(self.crack.angle))

    def _lower_moments(self, gear: Gear, cs: '_CrackSections | None', qshape) -> _Moments:
        """
        Moments of the fillet and straight flank (root to involute start), per depth.

        Each part is split at the crack tip (a kink of the integrand) per crack depth.
        """
        u, wu = self._nodes
        y0 = gear.y_root
        parts = [(y0, gear.y_fillet_top), (gear.y_fillet_top, gear.y_base)]
        zero = np.zeros(qshape)
        total = _Moments(zero, zero, zero, zero)
        for lo, hi in parts:
            if hi <= lo:
                continue
            cuts = [lo, hi] if cs is None else [lo, np.clip(cs.y_tip, lo, hi), hi]
            for a, b in zip(cuts[:-1], cuts[1:]):
                a = np.asarray(a, dtype=float)[..., None]
                b = np.asarray(b, dtype=float)[..., None]
                y = a + (b - a) * u
                h = gear.flank_half_thickness(y)
                h_eff = 2 * h if cs is None else cs.h_eff(y, h, (..., None))
                total = total + _moments(y - y0, (b - a) * wu, h_eff)
        return total

    def _involute_moments(self, gear: Gear, t_lo, t_hi, cs=None, qs=(...,)) -> _Moments:
        """
        Return the moments of the involute between roll angles t_lo and t_hi (broadcast arrays).

        Sections of a cracked tooth (``cs``) per Eqs. 7-8.
        """
        u, wu = self._nodes
        t_lo = np.asarray(t_lo)[..., None]
        t_hi = np.asarray(t_hi)[..., None]
        t = t_lo + (t_hi - t_lo) * u
        y, h = gear.involute_point(t)
        dy = gear.base_radius * t * np.cos(gear.alpha2 - t) * (t_hi - t_lo) * wu
        h_eff = 2 * h if cs is None else cs.h_eff(y, h, qs + (None,))
        return _moments(y - gear.y_root, dy, h_eff)

    def _involute_kinks(self, level) -> np.ndarray:
        """
        Return the roll angles where the involute half thickness falls to ``level``.

        Roll angles where the falling branch of the involute half thickness (beyond its
        peak at t = alpha2) crosses ``level`` (array); the peak if it never reaches that
        high, +inf if the tooth tip is still thicker (vectorised bisection).
        """
        g = self.pair.pinion
        level = np.asarray(level, dtype=float)
        t_peak = max(g.alpha2, g.roll_start)
        lo = np.full(level.shape, t_peak)
        hi = np.full(level.shape, g.roll_tip)
        for _ in range(50):
            mid = (lo + hi) / 2
            above = g.involute_point(mid)[1] > level
            lo = np.where(above, mid, lo)
            hi = np.where(above, hi, mid)
        out = np.where(g.involute_point(g.roll_tip)[1] >= level, np.inf, (lo + hi) / 2)
        return np.where(g.involute_point(t_peak)[1] <= level, t_peak, out)

    def tooth_compliance_per_width(self, gear: Gear, t_c, q=None):
        """
        Return the bending + shear + axial compliance per unit width of a tooth.

        Bending + shear + axial compliance per unit width (Eqs. 4-6, 7-8) of a tooth
        loaded at roll angles ``t_c``, for crack depths ``q`` (None: healthy).

        Returns shape t_c.shape (healthy) or q.shape + t_c.shape.  Uses the angle form:
        load angle alpha1 = t_c - alpha2, moment arm (y_c - y) cos a1 - h_c sin a1 (Eq. 3c).
        """
        e = self.pair.youngs_modulus
        g_mod = e / (2 * (1 + self.pair.poisson_ratio))  # Eq. 9
        t_c = np.asarray(t_c, dtype=float)
        t0 = gear.roll_start
        if q is None:
            m = self._lower_moments(gear, None, ()) + self._involute_moments(gear, t0, t_c)
        else:
            q = np.asarray(q, dtype=float)
            cs = self._crack_sections(q)
            qs = (slice(None),) * q.ndim + (None,) * t_c.ndim
            lower = self._lower_moments(gear, cs, q.shape)
            m = _Moments(lower.j0[qs], lower.j1[qs], lower.j2[qs], lower.k0[qs])
            # kinks on the involute: h = h_c (mouth level) and h = h_q, falling branch
            k1 = np.minimum(t_c, self._involute_kinks(cs.h_c))
            k2 = np.minimum(t_c, np.maximum(k1, self._involute_kinks(cs.h_q)[qs]))
            for a, b in ((t0, k1), (k1, k2), (k2, t_c)):
                m = m + self._involute_moments(gear, np.broadcast_to(a, k2.shape),
                                               np.broadcast_to(b, k2.shape), cs, qs)
        a1 = t_c - gear.alpha2
        y_c, h_c = gear.involute_point(t_c)
        ca, sa = np.cos(a1), np.sin(a1)
        arm0 = (y_c - gear.y_root) * ca - h_c * sa  # arm = arm0 - y' cos(a1)
        bending = (arm0 ** 2 * m.j0 - 2 * arm0 * ca * m.j1 + ca ** 2 * m.j2) / e
        shear = 1.2 * ca ** 2 * m.k0 / g_mod
        axial = sa ** 2 * m.k0 / e
        return bending + shear + axial

    # -- one pair --------------------------------------------------------------------
    def _tooth_stiffness(self, gear: Gear, t_c, cracked: bool):
        """Kt of Eq. 16 (bending + shear + axial of the whole width)."""
        w = self.pair.face_width
        if not cracked or self.crack.is_healthy:
            return w / self.tooth_compliance_per_width(gear, t_c)
        u, wu = _gauss(self.n_width)
        cr = self.crack
        if cr.through_width(w):  # Eq. 20 with x = W v^2
            q = np.sqrt((cr.depth ** 2 - cr.depth_end ** 2) * u ** 2 + cr.depth_end ** 2)
            dx = 2 * w * u * wu
            healthy_width = 0.0
        else:  # Eq. 19 with x = W - Wc + Wc u^2
            q = cr.depth * u
            dx = 2 * cr.length * u * wu
            healthy_width = w - cr.length
        c = self.tooth_compliance_per_width(gear, t_c, q)
        k = np.tensordot(dx, 1.0 / c, axes=(0, 0))
        if healthy_width > 0:
            k = k + healthy_width / self.tooth_compliance_per_width(gear, t_c)
        return k

    @cached_property
    def hertz(self) -> float:
        return hertz_stiffness(self.pair)

    def pair_stiffness(self, s, cracked: bool = False):
        """
        Return the stiffness (N/m) of one tooth pair in contact (Eq. 14, Eq. 17).

        Stiffness (N/m) of one tooth pair in contact at line position(s) ``s``
        (Eq. 14; Eq. 17 when ``cracked`` and the pinion tooth has a crack).
        """
        p, g = self.pair.pinion, self.pair.gear
        e, w = self.pair.youngs_modulus, self.pair.face_width
        s = np.asarray(s, dtype=float)
        t1, t2 = self.pair.roll_angles(s)
        compliance = (1.0 / self._tooth_stiffness(p, t1, cracked)
                      + fillet_compliance(p, w, e, t1 - p.alpha2)
                      + 1.0 / self._tooth_stiffness(g, t2, False)
                      + fillet_compliance(g, w, e, t2 - g.alpha2)
                      + 1.0 / self.hertz)
        return 1.0 / compliance

    # -- the mesh ----------------------------------------------------------------------
    def _slots(self, theta):
        """Pair slots at pinion angles theta: contact positions, tooth indices, activity."""
        pr = self.pair
        z = pr.pinion.teeth
        step = pr.mesh_period_angle
        theta = np.asarray(theta, dtype=float)
        n = np.floor(theta / step)
        psi = theta - n * step
        wrap = psi >= step * (1 - _WRAP)  # theta a hair below a multiple of step
        n = np.where(wrap, n + 1, n)
        psi = np.where(wrap, 0.0, psi)
        s0 = pr.s_start + pr.pinion.base_radius * psi
        s = np.stack([s0, s0 + pr.base_pitch], axis=-1)
        tooth = np.stack([np.mod(n, z), np.mod(n - 1, z)], axis=-1).astype(int)
        active = s <= pr.s_end
        active[..., 0] = True
        return s, tooth, active

    @cached_property
    def _tables(self) -> tuple[CubicSpline, CubicSpline]:
        """Cubic splines of the healthy and cracked pair curves on 513 points of the path."""
        s = np.linspace(self.pair.s_start, self.pair.s_end, 513)
        healthy = CubicSpline(s, self.pair_stiffness(s, False))
        cracked = healthy if self.crack.is_healthy else CubicSpline(
            s, self.pair_stiffness(s, True))
        return healthy, cracked

    def contacts(self, theta):
        """
        (s, k, active) of the two pair slots at pinion angles ``theta`` (rad).

        Slot 0 is the pair that entered last (always in contact), slot 1 the one before
        (in double contact only).  At theta = 0 tooth 0 enters at s_start; tooth j enters
        at 2 pi j / Z1.  k comes from cubic splines of the pair curves (relative
        interpolation error below 1e-7), so this is cheap for dynamics tables.
        """
        s, tooth, active = self._slots(theta)
        healthy, cracked = self._tables
        sc = np.clip(s, self.pair.s_start, self.pair.s_end)
        k = np.where(tooth == self.crack.tooth, cracked(sc), healthy(sc))
        return s, np.where(active, k, 0.0), active

    def contacts_at(self, theta: float) -> tuple[float, float, float, float]:
        """
        (s0, s1, k0, k1) of the two pair slots at one pinion angle ``theta`` (rad).

        :meth:`contacts` for a single angle, in plain floats: the same slots, clipping and
        splines (their piecewise cubics evaluated here by Horner's rule), without numpy's
        per-call overhead, for right-hand sides called once per angle (the reference
        solver's, :meth:`.equations.GearDynamics.rhs`).  k1 is 0 outside double contact.
        """
        step, s_start, rb, pb, s_end, z = self._slot_constants
        theta = float(theta)
        n = math.floor(theta / step)
        psi = theta - n * step
        if psi >= step * (1 - _WRAP):     # as in _slots
            n, psi = n + 1, 0.0
        s0 = s_start + rb * psi
        s1 = s0 + pb
        tooth = self.crack.tooth
        k0 = self._pair_at(s0, n % z == tooth)
        k1 = self._pair_at(s1, (n - 1) % z == tooth) if s1 <= s_end else 0.0
        return s0, s1, k0, k1

    @cached_property
    def _slot_constants(self) -> tuple[float, float, float, float, float, int]:
        """Return what :meth:`contacts_at` needs of the pair, computed once."""
        pr = self.pair
        return (pr.mesh_period_angle, pr.s_start, pr.pinion.base_radius, pr.base_pitch,
                pr.s_end, pr.pinion.teeth)

    def _pair_at(self, s: float, cracked: bool) -> float:
        """Evaluate a pair curve's spline (:attr:`_tables`) at one position, clipped."""
        x, c = self._spline_pieces[1 if cracked else 0]
        s = min(max(s, x[0]), x[-1])
        i = min(max(bisect.bisect_right(x, s) - 1, 0), len(x) - 2)
        d = s - x[i]
        c3, c2, c1, c0 = c[i]
        return ((c3 * d + c2) * d + c1) * d + c0

    @cached_property
    def _spline_pieces(self) -> tuple[tuple[list[float], list[tuple[float, ...]]], ...]:
        """Return the breakpoints and piece coefficients (highest power first) of the splines."""
        return tuple((sp.x.tolist(), [tuple(col) for col in sp.c.T.tolist()])
                     for sp in self._tables)

    def curve(self, points_per_mesh: int = 64) -> MeshCurve:
        """
        Mesh stiffness over one revolution, ``points_per_mesh`` per mesh period.

        The pair curves are evaluated directly (no interpolation) at the contact positions
        that the angle grid produces; all teeth share them, so each curve is evaluated once.
        """
        pr = self.pair
        z = pr.pinion.teeth
        step = pr.mesh_period_angle / points_per_mesh
        n_pair = int(math.floor(pr.contact_angle / step + 1e-9)) + 1
        s_grid = pr.s_start + pr.pinion.base_radius * step * np.arange(n_pair)
        k_healthy = self.pair_stiffness(s_grid, False)
        k_cracked = k_healthy if self.crack.is_healthy else self.pair_stiffness(s_grid, True)
        i = np.arange(z * points_per_mesh)
        n = i // points_per_mesh
        idx = np.stack([i % points_per_mesh, i % points_per_mesh + points_per_mesh], axis=-1)
        tooth = np.stack([n % z, (n - 1) % z], axis=-1)
        active = idx < n_pair
        idx = np.minimum(idx, n_pair - 1)
        k = np.where(tooth == self.crack.tooth, k_cracked[idx], k_healthy[idx])
        k = np.where(active, k, 0.0)
        return MeshCurve(angle=step * i, total=k.sum(axis=-1), pairs=k,
                         s=np.where(active, s_grid[idx], np.nan))

    def single_contact_zone(self) -> tuple[float, float]:
        """Line positions (s_E - pb, s_A + pb) where a pair carries the load alone."""
        pr = self.pair
        return pr.s_end - pr.base_pitch, pr.s_start + pr.base_pitch


@dataclass(frozen=True)
class PairSummary:
    """
    Statistics (N/m) of one tooth pair's stiffness over its path of contact.

    ``min``/``max``/``mean`` over the whole path (mean weighted by path length);
    ``single_min``/``single_mean`` over the single-tooth-contact zone only.
    """

    min: float  # noqa: A003 (public field name, read as .min by the CLI report)
    max: float  # noqa: A003 (public field name, read as .max by the CLI report)
    mean: float
    single_min: float
    single_mean: float


def summarize_pair(model: MeshStiffness, cracked: bool, n: int = 401) -> PairSummary:
    """Summary of the pair curve (cracked pinion tooth if ``cracked``), Gauss-averaged."""
    pr = model.pair
    s = np.linspace(pr.s_start, pr.s_end, n)
    k = model.pair_stiffness(s, cracked)
    lo, hi = model.single_contact_zone()
    u, w = _gauss(24)
    zone = model.pair_stiffness(lo + (hi - lo) * u, cracked)
    s_zone = np.linspace(lo, hi, n)
    k_zone = model.pair_stiffness(s_zone, cracked)
    full = model.pair_stiffness(pr.s_start + pr.path_length * u, cracked)
    return PairSummary(min=float(k.min()), max=float(k.max()), mean=float(full @ w),
                       single_min=float(k_zone.min()), single_mean=float(zone @ w))
