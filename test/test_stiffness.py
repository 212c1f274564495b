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
Mesh stiffness: geometry, the paper's Table 3 and findings (Figs. 6-9), invariants.

Reference numbers come from the paper (Chen & Shao 2011) or from independent
evaluations written here (scipy.integrate.quad of the paper's equations, brute-force
slicing), never from the code's own output.
"""
import math

from gear_vib_sim.physics.geometry import GearPair
from gear_vib_sim.physics.paper import TABLE3, table3
from gear_vib_sim.physics.params import ParameterError, resolve
from gear_vib_sim.physics.stiffness import fillet_compliance, hertz_stiffness, MeshStiffness
import numpy as np
import pytest
from scipy.integrate import quad


def model(**changes):
    return MeshStiffness.from_params(resolve(changes))


PAIR = GearPair.from_params()


# -- geometry (docs/model.md) -------------------------------------------------------------
def test_geometry_of_the_paper_pair():
    p, g = PAIR.pinion, PAIR.gear
    assert p.base_radius == pytest.approx(28.1908e-3, abs=1e-7)
    assert g.base_radius == pytest.approx(23.4923e-3, abs=1e-7)
    assert p.alpha2 == pytest.approx(0.067264, abs=1e-6)
    assert g.alpha2 == pytest.approx(0.077736, abs=1e-6)
    assert PAIR.base_pitch == pytest.approx(5.9043e-3, abs=1e-7)
    assert PAIR.path_length == pytest.approx(9.639e-3, abs=1e-6)
    assert PAIR.contact_ratio == pytest.approx(1.6326, abs=1e-4)
    assert p.root_radius < p.base_radius and g.root_radius < g.base_radius
    assert PAIR.mesh_frequency_hz(2000.0) == pytest.approx(1000.0)


def test_hertz_stiffness_value():
    assert hertz_stiffness(PAIR) == pytest.approx(3.452e9, rel=1e-3)


# -- the tooth integrals against an independent evaluation of the paper's equations ------
def _tian_plus_flank(gear, t_c, e, nu, w):
    """
    Return the compliance of Eqs. 4-6 by quad, plus the straight radial flank.

    Eqs. 4-6 in the paper's angle form by quad, plus the straight radial flank from
    the root circle to the base circle in Cartesian form.
    """
    a2, a1 = gear.alpha2, t_c - gear.alpha2
    g_mod = e / (2 * (1 + nu))

    def den(a):
        return math.sin(a) + (a2 - a) * math.cos(a)

    def bend(a):
        return (3 * (1 + math.cos(a1) * ((a2 - a) * math.sin(a) - math.cos(a))) ** 2
                * (a2 - a) * math.cos(a) / (2 * e * w * den(a) ** 3))

    def shear(a):
        return 1.2 * (1 + nu) * (a2 - a) * math.cos(a) * math.cos(a1) ** 2 / (e * w * den(a))

    def axial(a):
        return (a2 - a) * math.cos(a) * math.sin(a1) ** 2 / (2 * e * w * den(a))

    involute = sum(quad(f, -a1, a2, limit=200, epsabs=0, epsrel=1e-12)[0]
                   for f in (bend, shear, axial))
    rb = gear.base_radius
    y_c = rb * (math.cos(a1) + (a1 + a2) * math.sin(a1))
    h_c = rb * ((a1 + a2) * math.cos(a1) - math.sin(a1))

    def flank(y):
        h = y * math.tan(a2)
        arm = (y_c - y) * math.cos(a1) - h_c * math.sin(a1)
        return (12 * arm ** 2 / (e * w * (2 * h) ** 3) + 1.2 * math.cos(a1) ** 2
                / (g_mod * 2 * h * w) + math.sin(a1) ** 2 / (e * 2 * h * w))

    lower = quad(flank, gear.root_radius * math.cos(a2), rb * math.cos(a2), epsrel=1e-12)[0]
    return involute + lower


@pytest.mark.parametrize('which', ['pinion', 'gear'])
@pytest.mark.parametrize('frac', [0.0, 0.3, 0.7, 1.0])
def test_healthy_tooth_compliance_equals_the_angle_form(which, frac):
    m = model()
    s = PAIR.s_start + frac * PAIR.path_length
    t1, t2 = PAIR.roll_angles(s)
    gear, t_c = (PAIR.pinion, t1) if which == 'pinion' else (PAIR.gear, t2)
    ours = m.tooth_compliance_per_width(gear, t_c) / PAIR.face_width
    ref = _tian_plus_flank(gear, float(t_c), PAIR.youngs_modulus, PAIR.poisson_ratio,
                           PAIR.face_width)
    assert ours == pytest.approx(ref, rel=1e-9, abs=0)


def test_cracked_tooth_compliance_equals_direct_integration():
    """
    The cracked tooth compliance equals direct integration (Eqs. 7-8).

    Eqs. 7-8 through the width at constant depth, against quad over y with the sections
    written out from the paper (h_x + h_q where h_x > h_q).
    """
    q, ac = 0.9e-3, math.radians(50)
    m = model(crack_depth_m=q, crack_depth_end_m=q, crack_length_m=0.02, crack_angle_deg=50.0)
    g, e, nu = PAIR.pinion, PAIR.youngs_modulus, PAIR.poisson_ratio
    g_mod = e / (2 * (1 + nu))
    y_root = g.root_radius * math.cos(g.alpha2)
    h_mouth = y_root * math.tan(g.alpha2)
    h_q = h_mouth - q * math.sin(ac)
    for frac in (0.1, 0.5, 0.9):
        t_c = float(PAIR.roll_angles(PAIR.s_start + frac * PAIR.path_length)[0])
        y_c, h_c = (float(v) for v in g.involute_point(t_c))
        a1 = t_c - g.alpha2

        def profile(y):
            if y <= g.y_base:
                return y * math.tan(g.alpha2)
            # invert the involute y(t) numerically
            from scipy.optimize import brentq
            t = brentq(lambda t: float(g.involute_point(t)[0]) - y, 0.0, g.roll_tip)
            return float(g.involute_point(t)[1])

        def integrand(y):
            h = profile(y)
            # Eq. 7-8 (h_x + h_q where h_x > h_q) where the flank is not thicker than at
            # the mouth; where it is, the crack takes off the mouth's depth (README).
            he = h + min(h, h_q + max(0.0, h - h_mouth))
            arm = (y_c - y) * math.cos(a1) - h_c * math.sin(a1)
            return 12 * arm ** 2 / (e * he ** 3) + (1.2 * math.cos(a1) ** 2 / g_mod
                                                    + math.sin(a1) ** 2 / e) / he

        from scipy.optimize import brentq
        kinks = [g.y_base]  # the integrand has kinks where h crosses h_mouth and h_q
        for level in (h_mouth, h_q):
            t = brentq(lambda t: float(g.involute_point(t)[1]) - level, g.alpha2, g.roll_tip)
            kinks.append(float(g.involute_point(t)[0]))
        ref = quad(integrand, y_root, y_c, limit=400, epsrel=1e-11,
                   points=[k for k in kinks if k < y_c])[0]
        ours = float(m.tooth_compliance_per_width(g, t_c, np.array([q]))[0])
        assert ours == pytest.approx(ref, rel=1e-6, abs=0)


def test_crack_along_width_equals_brute_force_slicing():
    """
    A crack along the width equals brute-force slicing (Eqs. 15-16, Eq. 19).

    Eqs. 15-16 with the Eq. 19 profile: our substituted Gauss rule against 4000 equal
    slices, each with its own depth (midpoint rule).
    """
    m = model(crack_depth_m=1.1e-3, crack_length_m=13e-3, crack_angle_deg=55.0)
    w = PAIR.face_width
    n = 4000
    x = (np.arange(n) + 0.5) * w / n
    q = m.crack.depth_profile(x, w)
    s = PAIR.s_start + np.array([0.05, 0.5, 0.95]) * PAIR.path_length
    t1 = PAIR.roll_angles(s)[0]
    c = m.tooth_compliance_per_width(PAIR.pinion, t1, q)      # (n, 3)
    kt_slices = (w / n / c).sum(axis=0)
    kt_ours = m._tooth_stiffness(PAIR.pinion, t1, cracked=True)
    np.testing.assert_allclose(kt_ours, kt_slices, rtol=2e-5)


def test_depth_profiles_eq19_eq20():
    w = 0.02
    m = model(crack_depth_m=1e-3, crack_length_m=0.012)
    q = m.crack.depth_profile(np.array([0.0, 0.008, 0.011, 0.02]), w)
    assert q[0] == 0 and q[1] == 0 and q[3] == pytest.approx(1e-3, rel=1e-12, abs=0)
    assert q[2] == pytest.approx(1e-3 * math.sqrt(3 / 12), rel=1e-12, abs=0)
    m = model(crack_depth_m=1e-3, crack_depth_end_m=0.5e-3, crack_length_m=w)
    q = m.crack.depth_profile(np.array([0.0, w / 2, w]), w)
    np.testing.assert_allclose(q, [0.5e-3, math.sqrt((1e-6 - 0.25e-6) / 2 + 0.25e-6), 1e-3])


def test_fillet_foundation_against_sainsot_table():
    """Eq. 11 with Eq. 12 and the paper's coefficient table (Table 1) typed in again."""
    g = PAIR.pinion
    tf, hfi = g.alpha2, g.root_radius / g.bore_radius
    rows = {'L': (-5.574e-5, -1.9986e-3, -2.3015e-4, 4.7702e-3, 0.0271, 6.8045),
            'M': (60.111e-5, 28.100e-3, -83.431e-4, -9.9256e-3, 0.1624, 0.9086),
            'P': (-50.952e-5, 185.50e-3, 0.0538e-4, 53.300e-3, 0.2895, 0.9236),
            'Q': (-6.2042e-5, 9.0889e-3, -4.0964e-4, 7.8297e-3, -0.1472, 0.6904)}
    x = {k: a / tf ** 2 + b * hfi ** 2 + c * hfi / tf + d / tf + e * hfi + f
         for k, (a, b, c, d, e, f) in rows.items()}
    am = 0.2
    uf = g.base_radius / math.cos(am) - g.root_radius
    sf = 2 * g.root_radius * tf
    ref = math.cos(am) ** 2 / (PAIR.face_width * PAIR.youngs_modulus) * (
        x['L'] * (uf / sf) ** 2 + x['M'] * uf / sf + x['P'] * (1 + x['Q'] * math.tan(am) ** 2))
    ours = fillet_compliance(g, PAIR.face_width, PAIR.youngs_modulus, am)
    assert ours == pytest.approx(ref, rel=1e-12, abs=0)
    assert 1.4 <= hfi <= 7 and 0.01 <= tf <= 0.12  # inside Sainsot's fitted range


# -- Table 3 ------------------------------------------------------------------------------
ROWS = table3()


@pytest.mark.xfail(strict=True, reason=(
    'GAP: the model as published, with r_int 7.6/6.5 mm and a radial flank below the base '
    'circle, gives 1.85e8 N/m for the healthy single-contact minimum, 21 % above the '
    "paper's 1.52e8 (docs/validation.md, 'Table 3'). Not tuned."))
def test_table3_healthy_within_5_percent():
    assert ROWS[0].ours == pytest.approx(TABLE3[0].paper, rel=0.05)


def test_table3_crack1_ratio_within_3_points():
    assert abs(ROWS[1].ours_ratio - ROWS[1].paper_ratio) <= 0.03


@pytest.mark.xfail(strict=True, reason=(
    "GAP: crack 2 gives a ratio of 0.952 against the paper's 0.908 (4.4 points; "
    'docs/validation.md).'))
def test_table3_crack2_ratio_within_3_points():
    assert abs(ROWS[2].ours_ratio - ROWS[2].paper_ratio) <= 0.03


def test_table3_order_and_direction():
    """
    Table 3: the order and direction of the reductions.

    What does hold: both cracks lower the stiffness, crack 2 more than crack 1, and the
    model is stiffer than FEM as the paper's own model is (paper/FEM 0.96-0.97).
    """
    assert 1.0 > ROWS[1].ours_ratio > ROWS[2].ours_ratio
    for row in ROWS:
        assert row.ours > row.case.fem


# -- findings of Figs. 6-9 ---------------------------------------------------------------
S = np.linspace(PAIR.s_start, PAIR.s_end, 61)


def pair_k(**crack):
    return model(**crack).pair_stiffness(S, cracked=True)


def test_zero_crack_is_exactly_healthy():
    healthy = model().pair_stiffness(S)
    for crack in ({'crack_depth_m': 1e-3}, {'crack_length_m': 0.01},
                  {'crack_depth_m': 0.0, 'crack_depth_end_m': 0.0, 'crack_length_m': 0.02}):
        assert np.array_equal(pair_k(**crack), healthy)
    assert np.array_equal(model(crack_depth_m=1e-3).curve(32).total, model().curve(32).total)


def test_stiffness_never_rises_as_the_crack_grows():
    prev = model().pair_stiffness(S)
    for wc in np.linspace(1e-3, 20e-3, 8):  # along the width, Fig. 6
        k = pair_k(crack_depth_m=1e-3, crack_length_m=wc)
        assert np.all(k <= prev * (1 + 1e-12)) and np.all(k < prev)
        prev = k
    for q2 in np.linspace(0.1e-3, 1e-3, 6):  # through the width, growing at x = 0
        k = pair_k(crack_depth_m=1e-3, crack_depth_end_m=q2, crack_length_m=20e-3)
        assert np.all(k < prev)
        prev = k
    prev = model().pair_stiffness(S)
    for q0 in np.linspace(0.1e-3, 1.2e-3, 8):  # in depth at Wc = 15 mm, Fig. 8
        k = pair_k(crack_depth_m=q0, crack_length_m=15e-3)
        assert np.all(k < prev)
        prev = k


def test_largest_reduction_where_the_cracked_tooth_is_loaded_at_its_tip():
    """
    The paper's reason for its finding: the tooth is most flexible when loaded at the addendum.

    For the DRIVING pinion of this model that is the end of its engagement.
    """
    h = model().pair_stiffness(S)
    for crack in ({'crack_depth_m': 1e-3, 'crack_length_m': 12e-3},
                  {'crack_depth_m': 1.2e-3, 'crack_length_m': 15e-3},
                  {'crack_depth_m': 0.66e-3, 'crack_depth_end_m': 0.66e-3,
                   'crack_length_m': 20e-3, 'crack_angle_deg': 70.0}):
        k = pair_k(**crack)
        assert np.argmax(h - k) == len(S) - 1
        assert np.argmax(1 - k / h) == len(S) - 1


@pytest.mark.xfail(strict=True, reason=(
    'GAP: the paper places the largest reduction where the cracked tooth ENTERS the mesh; '
    'for a driving pinion (contact from its root to its tip) this model has the smallest '
    'reduction there and the largest at the tip (README, "Findings").'))
def test_paper_finding_largest_reduction_at_engagement():
    k = pair_k(crack_depth_m=1e-3, crack_length_m=12e-3)
    h = model().pair_stiffness(S)
    assert np.argmax(h - k) == 0


def test_reduction_grows_faster_once_the_crack_is_through_the_width():
    """
    The reduction grows faster once the crack is through the width (Figs. 6-7).

    Figs. 6-7: the slope of the reduction along the paper's 'crack length' axis (Wc,
    then W + q2) is steeper after the crack reaches the far face.
    """
    h = model().pair_stiffness(S)

    def reduction(**crack):
        return float(np.max(1 - pair_k(**crack) / h))

    along = (reduction(crack_depth_m=1e-3, crack_length_m=20e-3)
             - reduction(crack_depth_m=1e-3, crack_length_m=16e-3)) / 4.0
    through = (reduction(crack_depth_m=1e-3, crack_depth_end_m=1e-3, crack_length_m=20e-3)
               - reduction(crack_depth_m=1e-3, crack_length_m=20e-3)) / 1.0
    assert through > 2 * along > 0


def test_mesh_curve_double_and_single_contact():
    m = model()
    c = m.curve(200)
    double = np.mean(c.pairs[:, 1] > 0)
    assert double == pytest.approx(PAIR.contact_ratio - 1, abs=1 / 200)
    # healthy: periodic with the mesh period
    per = c.total.reshape(PAIR.pinion.teeth, 200)
    assert np.allclose(per, per[0], rtol=1e-12)
    single = c.total[c.pairs[:, 1] == 0]
    lo, hi = m.single_contact_zone()
    zone = m.pair_stiffness(np.linspace(lo, hi, 1001))
    assert single.min() >= zone.min() * (1 - 1e-9) and single.max() <= zone.max() * (1 + 1e-6)


def test_cracked_tooth_changes_the_curve_only_while_it_is_in_mesh():
    ppm = 64
    tooth = 7
    c = model(crack_depth_m=1e-3, crack_length_m=0.015, cracked_tooth=tooth).curve(ppm)
    h = model().curve(ppm)
    differs = np.flatnonzero(c.total != h.total)
    start = tooth * ppm
    assert differs.min() >= start
    assert differs.max() <= start + math.ceil(PAIR.contact_ratio * ppm)
    assert np.all(c.total <= h.total)


def test_contacts_interpolation_matches_direct_evaluation():
    m = model(crack_depth_m=1e-3, crack_length_m=0.015)
    theta = np.linspace(0, 2 * math.pi, 997, endpoint=False)
    s, k, active = m.contacts(theta)
    _, tooth, _ = m._slots(theta)
    direct = np.where(active, np.where(tooth == 0, m.pair_stiffness(s, True),
                                       m.pair_stiffness(np.minimum(s, PAIR.s_end), False)), 0)
    np.testing.assert_allclose(k, direct, rtol=1e-6)


def test_resolution_is_converged():
    for crack in ({}, {'crack_depth_m': 1e-3, 'crack_length_m': 0.012},
                  {'crack_depth_m': 1.2e-3, 'crack_depth_end_m': 0.4e-3, 'crack_length_m': 0.02}):
        v = resolve(crack)
        fast = MeshStiffness.from_params(v).curve(64).total
        fine = MeshStiffness.from_params(v, n_profile=120, n_width=96).curve(64).total
        np.testing.assert_allclose(fast, fine, rtol=1e-5)


# -- invariants over many random valid gears ---------------------------------------------
def random_gears(n=30, seed=20111):
    rng = np.random.default_rng(seed)
    found = []
    while len(found) < n:
        z1, z2 = (int(z) for z in rng.integers(18, 90, size=2))
        m_ = float(rng.uniform(1e-3, 6e-3))
        v = {'pinion_teeth': z1, 'gear_teeth': z2, 'module_m': m_,
             'face_width_m': float(rng.uniform(5e-3, 60e-3)),
             'pressure_angle_deg': float(rng.uniform(17.0, 25.0)),
             'youngs_modulus_pa': float(rng.uniform(0.7e11, 2.2e11)),
             'poisson_ratio': float(rng.uniform(0.25, 0.35)),
             'pinion_bore_radius_m': float(rng.uniform(0.2, 0.55)) * (z1 / 2 - 1.25) * m_,
             'gear_bore_radius_m': float(rng.uniform(0.2, 0.55)) * (z2 / 2 - 1.25) * m_}
        try:
            GearPair.from_params(resolve(v))
        except ParameterError:
            continue
        found.append(v)
    return found


GEARS = random_gears()


def _scaled(v, **factors):
    out = dict(v)
    for key, f in factors.items():
        out[key] = v[key] * f
    return out


@pytest.mark.parametrize('v', GEARS)
def test_invariants(v):
    base = MeshStiffness.from_params(resolve(v))
    pr = base.pair
    s = pr.s_start + np.linspace(0, 1, 9) * pr.path_length
    k = base.pair_stiffness(s)
    # bounded by its stiffest element, Hertz, and positive
    assert np.all(k > 0) and np.all(k < base.hertz)
    # linear in Young's modulus (G scales with it): exact
    k2 = MeshStiffness.from_params(resolve(_scaled(v, youngs_modulus_pa=1.7))).pair_stiffness(s)
    np.testing.assert_allclose(k2, 1.7 * k, rtol=1e-12)
    # linear in face width for a healthy pair
    kw = MeshStiffness.from_params(resolve(_scaled(v, face_width_m=0.6))).pair_stiffness(s)
    np.testing.assert_allclose(kw, 0.6 * k, rtol=1e-12)
    # geometric similarity: a 2.5x larger gear of the same width is exactly as stiff
    big = _scaled(v, module_m=2.5, pinion_bore_radius_m=2.5, gear_bore_radius_m=2.5)
    kb = MeshStiffness.from_params(resolve(big)).pair_stiffness(s * 2.5)
    np.testing.assert_allclose(kb, k, rtol=1e-10)
    # swapping pinion and gear mirrors the curve along the line of action
    sw = dict(v, pinion_teeth=v['gear_teeth'], gear_teeth=v['pinion_teeth'],
              pinion_bore_radius_m=v['gear_bore_radius_m'],
              gear_bore_radius_m=v['pinion_bore_radius_m'])
    msw = MeshStiffness.from_params(resolve(sw))
    np.testing.assert_allclose(msw.pair_stiffness(pr.line_length - s), k, rtol=1e-12)
    # mean mesh stiffness over a revolution = integral of one pair over its path / pb
    c = base.curve(256)
    xg, wg = np.polynomial.legendre.leggauss(40)
    integral = base.pair_stiffness(pr.s_start + (xg + 1) / 2 * pr.path_length) @ wg / 2
    assert c.total.mean() == pytest.approx(integral * pr.path_length / pr.base_pitch, rel=2e-3)
    # double contact over (contact ratio - 1) of each mesh period
    assert np.mean(c.pairs[:, 1] > 0) == pytest.approx(pr.contact_ratio - 1, abs=1 / 256)


@pytest.mark.parametrize('v', GEARS[:10])
def test_any_crack_only_lowers_and_similarity_holds_with_crack(v):
    rng = np.random.default_rng(v['pinion_teeth'])
    g = GearPair.from_params(resolve(v)).pinion
    h_c = g.root_half_thickness()
    angle = float(rng.uniform(20, 80))
    q0 = float(rng.uniform(0.05, 0.9)) * h_c / math.sin(math.radians(angle))
    w = v['face_width_m']
    crack = {'crack_depth_m': q0, 'crack_length_m': float(rng.uniform(0.1, 1.0)) * w,
             'crack_angle_deg': angle}
    cracked = MeshStiffness.from_params(resolve(dict(v, **crack)))
    healthy = MeshStiffness.from_params(resolve(v))
    s = healthy.pair.s_start + np.linspace(0, 1, 9) * healthy.pair.path_length
    kc, kh = cracked.pair_stiffness(s, True), healthy.pair_stiffness(s)
    assert np.all(kc < kh)
    big = _scaled(dict(v, **crack), module_m=2.0, pinion_bore_radius_m=2.0,
                  gear_bore_radius_m=2.0, crack_depth_m=2.0)
    kb = MeshStiffness.from_params(resolve(big)).pair_stiffness(2 * s, True)
    np.testing.assert_allclose(kb, kc, rtol=1e-9)


# -- invalid input -----------------------------------------------------------------------
@pytest.mark.parametrize('changes,name', [
    ({'pinion_teeth': 0}, 'pinion_teeth'),
    ({'module_m': 0.0}, 'module_m'),
    ({'module_m': -0.002}, 'module_m'),
    ({'module_m': math.nan}, 'module_m'),
    ({'crack_depth_m': math.nan}, 'crack_depth_m'),
    ({'crack_depth_m': 2.5e-3, 'crack_length_m': 0.01}, 'crack_depth_m'),
    ({'crack_length_m': 0.025, 'crack_depth_m': 1e-3}, 'crack_length_m'),
    ({'crack_length_m': 0.02, 'crack_depth_m': 0.5e-3, 'crack_depth_end_m': 0.8e-3},
     'crack_depth_end_m'),
    ({'pinion_bore_radius_m': 0.03}, 'pinion_bore_radius_m'),
    ({'gear_bore_radius_m': 0.0226}, 'gear_bore_radius_m'),
    ({'root_fillet_radius_coeff': 0.5}, 'root_fillet_radius_coeff'),
    ({'crack_start_height_m': 2e-3}, 'crack_start_height_m'),
    ({'pinion_teeth': 12, 'gear_teeth': 12}, 'gear_teeth'),
    ({'addendum_coeff': 1.5, 'pinion_teeth': 8, 'gear_teeth': 40, 'pinion_bore_radius_m': 0.002},
     'pinion_teeth'),
])
def test_invalid_input_names_the_parameter(changes, name):
    with pytest.raises(ParameterError) as err:
        MeshStiffness.from_params(changes)
    assert err.value.name == name
    assert len(err.value.reason) > 10


def test_root_fillet_is_tangent_to_the_flank_and_the_root_circle():
    g = GearPair.from_params(resolve({'root_fillet_radius_coeff': 0.3})).pinion
    y_top = g.y_fillet_top
    eps = 1e-9
    below, above = g.flank_half_thickness([y_top - eps, y_top + eps])
    assert abs(above - below) <= 2 * eps * 0.1                   # continuous (slope < 0.1)
    slope_arc = (g.flank_half_thickness(y_top - eps) - g.flank_half_thickness(y_top - 2 * eps))
    assert slope_arc / eps == pytest.approx(math.tan(g.alpha2), rel=1e-3)  # tangent
    h_root = float(g.flank_half_thickness(g.y_root))
    assert math.hypot(h_root, g.y_root) == pytest.approx(g.root_radius, rel=1e-12)
    assert h_root > g.y_root * math.tan(g.alpha2)                # thicker than without fillet
    limit = (g.base_radius ** 2 - g.root_radius ** 2) / (2 * g.root_radius) / g.module
    GearPair.from_params(resolve({'root_fillet_radius_coeff': 0.99 * limit}))
    with pytest.raises(ParameterError):
        GearPair.from_params(resolve({'root_fillet_radius_coeff': 1.01 * limit}))


# -- root fillet, crack mouth and theta_f (docs/model.md) ---------------------------------
def test_crack_mouth_is_at_the_top_of_the_root_fillet():
    """With a fillet the crack starts where the fillet meets the straight flank."""
    for coeff in (0.1, 0.3):
        g = GearPair.from_params(resolve({'root_fillet_radius_coeff': coeff})).pinion
        rho = coeff * g.module
        # the fillet circle of radius rho touches the root circle and the radial line at
        # polar angle alpha2; its tangent point on that line lies at this radius:
        r_top = math.sqrt((g.root_radius + rho) ** 2 - rho ** 2)
        q = 0.5e-3
        m = model(root_fillet_radius_coeff=coeff, crack_depth_m=q, crack_length_m=0.01)
        cs = m._crack_sections(np.array([q]))
        assert cs.h_c == pytest.approx(r_top * math.sin(g.alpha2), rel=1e-9)
        assert float(cs.y_tip[0]) == pytest.approx(
            r_top * math.cos(g.alpha2) - q * math.cos(m.crack.angle), rel=1e-12)


@pytest.mark.parametrize('coeff', [0.1, 0.2, 0.3])
def test_a_root_fillet_changes_the_crack_ratios_only_moderately(coeff):
    """
    A fillet up to 0.3 m changes the Table 3 stiffness reductions by less than a third.

    A crack whose mouth sat where the fillet meets the root circle lay in sections thicker
    than almost the whole flank and nearly vanished (crack 1 ratio 1.000).
    """
    sharp = table3()
    filleted = table3({'root_fillet_radius_coeff': coeff})
    for a, b in zip(sharp[1:], filleted[1:]):
        assert 1 - b.ours_ratio == pytest.approx(1 - a.ours_ratio, rel=1 / 3)
        assert 1 - b.tip_ratio == pytest.approx(1 - a.tip_ratio, rel=1 / 3)


def test_theta_f_choices():
    """
    theta_f of the fillet foundation: the modelled flank (default) or the generating rack.

    The rack value is the root-circle half angle of a tooth cut by the standard rack with
    a full-round tip, rho = 0.25 m / (1 - sin 20 deg), typed in again from the formula.
    """
    assert resolve()['fillet_foundation_theta_f'] == 'flank'
    flank = GearPair.from_params(resolve())
    rack = GearPair.from_params(resolve({'fillet_foundation_theta_f': 'rack'}))
    phi = math.radians(20.0)
    rho = 0.25 / (1 - math.sin(phi))
    for f, r, z in ((flank.pinion, rack.pinion, 30), (flank.gear, rack.gear, 25)):
        assert f.foundation_angle == f.alpha2
        want = (math.pi / 2 + 2 * math.tan(phi) * (1 - rho) + 2 * rho / math.cos(phi)) / z
        assert r.foundation_angle == pytest.approx(want, rel=1e-12)
        assert r.y_root == f.y_root  # the cantilever's profile does not change
    assert rack.pinion.foundation_angle == pytest.approx(0.0944, abs=1e-4)
    assert rack.gear.foundation_angle == pytest.approx(0.1132, abs=1e-4)
    # Eq. 11 with the rack's theta_f: S_f and the coefficients both take it
    g, am = rack.pinion, 0.2
    tf, hfi = g.foundation_angle, g.root_radius / g.bore_radius
    x = [a / tf ** 2 + b * hfi ** 2 + c * hfi / tf + d / tf + e * hfi + f
         for a, b, c, d, e, f in (
             (-5.574e-5, -1.9986e-3, -2.3015e-4, 4.7702e-3, 0.0271, 6.8045),
             (60.111e-5, 28.100e-3, -83.431e-4, -9.9256e-3, 0.1624, 0.9086),
             (-50.952e-5, 185.50e-3, 0.0538e-4, 53.300e-3, 0.2895, 0.9236),
             (-6.2042e-5, 9.0889e-3, -4.0964e-4, 7.8297e-3, -0.1472, 0.6904))]
    ratio = (g.base_radius / math.cos(am) - g.root_radius) / (2 * g.root_radius * tf)
    ref = math.cos(am) ** 2 / (PAIR.face_width * PAIR.youngs_modulus) * (
        x[0] * ratio ** 2 + x[1] * ratio + x[2] * (1 + x[3] * math.tan(am) ** 2))
    assert fillet_compliance(g, PAIR.face_width, PAIR.youngs_modulus, am) == pytest.approx(
        ref, rel=1e-12, abs=0)
    # a thicker root base is a stiffer foundation: the single-contact floor rises ~15 %
    k_flank = table3()[0].ours
    k_rack = table3({'fillet_foundation_theta_f': 'rack'})[0].ours
    assert 1.10 < k_rack / k_flank < 1.20


def test_bad_theta_f_choice_names_the_parameter():
    with pytest.raises(ParameterError) as err:
        resolve({'fillet_foundation_theta_f': 'sharp'})
    assert err.value.name == 'fillet_foundation_theta_f'
    assert 'flank' in err.value.reason and 'rack' in err.value.reason


def _literal_rule_tooth(gear, t_c, e, nu, w):
    """
    Return the tooth compliance of a vanishing crack under the literal Eq. 7-8 rule by quad.

    Sections above the mouth take h_x + min(h_x, h_q) with h_q -> h_c: the flank above
    the mouth is cut down to the mouth's half thickness.
    """
    a1 = t_c - gear.alpha2
    g_mod = e / (2 * (1 + nu))
    y_c, h_c = (float(v) for v in gear.involute_point(t_c))
    y0 = gear.root_radius * math.cos(gear.alpha2)
    h_mouth = y0 * math.tan(gear.alpha2)
    from scipy.optimize import brentq

    def profile(y):
        if y <= gear.y_base:
            return y * math.tan(gear.alpha2)
        t = brentq(lambda t: float(gear.involute_point(t)[0]) - y, 0.0, gear.roll_tip)
        return float(gear.involute_point(t)[1])

    def integrand(y, literal):
        h = profile(y)
        he = h + min(h, h_mouth) if literal else 2 * h
        arm = (y_c - y) * math.cos(a1) - h_c * math.sin(a1)
        return 12 * arm ** 2 / (e * he ** 3) + (1.2 * math.cos(a1) ** 2 / g_mod
                                                + math.sin(a1) ** 2 / e) / he

    t_mouth = brentq(lambda t: float(gear.involute_point(t)[1]) - h_mouth, gear.alpha2,
                     gear.roll_tip)
    kinks = [k for k in (gear.y_base, float(gear.involute_point(t_mouth)[0])) if k < y_c]
    return [quad(integrand, y0, y_c, args=(lit,), limit=400, epsrel=1e-11, points=kinks)[0]
            / w for lit in (True, False)]


def test_docs_state_what_the_literal_crack_rule_does_to_a_vanishing_crack():
    """
    docs/model.md: the literal Eq. 7-8 rule makes a vanishing crack SOFTER than healthy.

    The ratio k/k_healthy of the pair at the pitch point and with the pinion loaded at its
    tip, from an independent quad of the literal rule; the docs must state both.
    """
    from pathlib import Path
    text = ' '.join((Path(__file__).resolve().parents[1] / 'docs' / 'model.md').read_text()
                    .split())
    m = model()
    for s, where in ((PAIR.s_pitch, 'pitch point'), (PAIR.s_end, 'tip')):
        t1 = float(PAIR.roll_angles(s)[0])
        lit, healthy = _literal_rule_tooth(PAIR.pinion, t1, PAIR.youngs_modulus,
                                           PAIR.poisson_ratio, PAIR.face_width)
        k = float(m.pair_stiffness(s))
        ratio = 1 / (1 / k + lit - healthy) / k
        assert ratio < 1
        assert f'{ratio:.4f} at the {where}' in text
    assert 'stiffer than the healthy' not in text
