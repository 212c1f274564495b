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
The finite-element check of the tooth compliances (physics/fem.py, docs/fem.md).

The FE itself is checked against the closed-form elasticity solution of a cantilever
(Timoshenko & Goodier), against mesh refinement and against invariants (linearity in E
and 1/W, a zero crack, any crack only softer, notch width, a sector softer than the
whole gear); reference values are formulas written here, never the code's own output.
"""
import math

from gear_vib_sim.physics.geometry import GearPair
from gear_vib_sim.physics.params import ParameterError
from gear_vib_sim.physics.stiffness import Crack
import numpy as np
import pytest

fem = pytest.importorskip('gear_vib_sim.physics.fem')
pytest.importorskip('skfem')
pytest.importorskip('triangle')

PAIR = GearPair.from_params()
POS = np.array(list(fem.contact_positions(PAIR).values()))
T1, T2 = PAIR.roll_angles(POS)
E, NU, W = PAIR.youngs_modulus, PAIR.poisson_ratio, PAIR.face_width


# -- the FE against closed-form elasticity -------------------------------------------------
def cantilever(plane, nx=31, ny=21):
    """
    Tip deflection of a cantilever of the tooth's size, FE and exact.

    Length 2.25 m (the tooth height), depth pi m / 2 (the thickness at the pitch circle),
    end shear P with the parabolic distribution, the other end held at the exact
    displacements of Timoshenko & Goodier's solution (Theory of Elasticity, sec. 21, the
    vertical element at the centroid fixed).  Its centre deflection is Timoshenko's beam
    formula P L^3 / (3 E I) + P L / (kappa G A) with kappa = 2/3.
    """
    from skfem import FacetBasis, LinearForm, MeshTri
    length, c, p = 2.25 * 2e-3, math.pi * 2e-3 / 4, 1.0e3
    e, nu = (E, NU) if plane == 'stress' else (E / (1 - NU ** 2), NU / (1 - NU))
    g = E / (2 * (1 + NU))
    inertia = 2 * c ** 3 / 3

    def exact(x):
        x0, y = x[0], x[1]
        u = (-p * x0 ** 2 * y / (2 * e * inertia) - nu * p * y ** 3 / (6 * e * inertia)
             + p * y ** 3 / (6 * inertia * g) + p * length ** 2 / (2 * e * inertia) * y)
        v = (nu * p * x0 * y ** 2 / (2 * e * inertia) + p * x0 ** 3 / (6 * e * inertia)
             - (p * c ** 2 / (2 * inertia * g) + p * length ** 2 / (2 * e * inertia)) * x0
             + p * length ** 3 / (3 * e * inertia) + p * c ** 2 * length / (2 * inertia * g))
        return np.stack([u, v])

    mesh = MeshTri.init_tensor(np.linspace(0, length, nx), np.linspace(-c, c, ny))
    centre = int(np.argmin(np.hypot(mesh.p[0], mesh.p[1])))

    def shear(basis):
        fb = FacetBasis(basis.mesh, basis.elem,
                        facets=basis.mesh.facets_satisfying(lambda x: x[0] < 1e-12))

        @LinearForm
        def traction(v, w):
            return p * (c ** 2 - w.x[1] ** 2) / (2 * inertia) * v[1]
        return traction.assemble(fb)

    out, _ = fem.solve_plane_elasticity(
        mesh.p, mesh.t, E, NU, plane, lambda x: x[0] > length * (1 - 1e-9), [shear],
        [(centre, (0.0, 1.0))], prescribed=exact)
    beam = p * length ** 3 / (3 * e * inertia) + p * length / (2 / 3 * g * 2 * c)
    return out[0, 0], float(exact(np.zeros((2, 1)))[1, 0]), beam


@pytest.mark.parametrize('plane', ['stress', 'strain'])
def test_cantilever_matches_timoshenko_beam_within_1_percent(plane):
    fe, exact, beam = cantilever(plane)
    assert beam == pytest.approx(exact, rel=1e-12)  # the two closed forms agree
    assert fe == pytest.approx(beam, rel=0.01)


def test_plane_strain_is_stiffer_than_plane_stress():
    lam_e, mu_e = fem.elastic_constants(E, NU, 'strain')
    lam_s, mu_s = fem.elastic_constants(E, NU, 'stress')
    assert mu_e == mu_s and lam_e > lam_s
    assert cantilever('strain', 11, 7)[0] < cantilever('stress', 11, 7)[0]


def test_bad_plane_names_the_parameter():
    with pytest.raises(ParameterError, match='fem_plane'):
        fem.elastic_constants(E, NU, 'plate')


# -- the gear body ------------------------------------------------------------------------
@pytest.fixture(scope='module')
def healthy():
    return fem.tooth_compliance(PAIR.pinion, E, NU, T1).compliance


def test_mesh_refinement_changes_pair_stiffness_below_half_a_percent():
    k, _, _ = fem.pair_stiffness_fe(PAIR, POS)
    k_fine, _, _ = fem.pair_stiffness_fe(PAIR, POS, settings=fem.FeSettings(size=0.06))
    assert np.max(np.abs(k / k_fine - 1)) < 0.005


def test_compliance_scales_with_one_over_e_and_one_over_width(healthy):
    pair2 = GearPair(PAIR.pinion, PAIR.gear, 2 * W, 3 * E, NU)
    _, c_pin, c_gear = fem.pair_stiffness_fe(PAIR, POS)
    _, c_pin2, c_gear2 = fem.pair_stiffness_fe(pair2, POS)
    np.testing.assert_allclose(c_pin2, c_pin / 6, rtol=1e-9)
    np.testing.assert_allclose(c_gear2, c_gear / 6, rtol=1e-9)
    np.testing.assert_allclose(c_pin, healthy / W, rtol=1e-12)


def test_zero_depth_crack_is_the_healthy_tooth(healthy):
    crack = Crack(depth=0.5e-3, depth_end=0.5e-3, length=W, angle=math.radians(60))
    zero = fem.tooth_compliance(PAIR.pinion, E, NU, T1, crack, 0.0).compliance
    np.testing.assert_array_equal(zero, healthy)
    tiny = fem.tooth_compliance(PAIR.pinion, E, NU, T1, crack, 2e-6).compliance
    np.testing.assert_allclose(tiny, healthy, rtol=2e-3)


@pytest.mark.parametrize('angle_deg', [33, 70])
def test_any_crack_only_softens_and_deeper_softens_more(healthy, angle_deg):
    crack = Crack(depth=1e-3, depth_end=1e-3, length=W, angle=math.radians(angle_deg))
    prev = healthy
    for q in (0.2e-3, 0.5e-3, 0.9e-3):
        c = fem.tooth_compliance(PAIR.pinion, E, NU, T1, crack, q).compliance
        assert np.all(c > prev)
        prev = c


def test_notch_width_does_not_matter():
    crack = Crack(depth=0.66e-3, depth_end=0.66e-3, length=W, angle=math.radians(70))
    slit = fem.tooth_compliance(PAIR.pinion, E, NU, T1, crack, crack.depth).compliance
    notch = fem.tooth_compliance(PAIR.pinion, E, NU, T1, crack, crack.depth,
                                 fem.FeSettings(notch_width=10e-6)).compliance
    assert np.all(notch >= slit)  # a notch takes material away
    np.testing.assert_allclose(notch, slit, rtol=5e-3)


def test_a_sector_is_softer_than_the_whole_gear(healthy):
    sector = fem.tooth_compliance(PAIR.pinion, E, NU, T1,
                                  settings=fem.FeSettings(n_teeth=15)).compliance
    assert np.all(sector > healthy)


def test_load_line_direction_is_the_involute_normal():
    """The force direction (-cos a1, -sin a1) is normal to the flank at the contact point."""
    g = PAIR.pinion
    t, dt = 0.3, 1e-6
    y0, h0 = g.involute_point(t - dt)
    y1, h1 = g.involute_point(t + dt)
    tangent = np.array([h1 - h0, y1 - y0])
    d = fem.load_direction(g, t)[0]
    assert abs(np.dot(tangent, d)) < 1e-9 * np.hypot(*tangent)
    assert d[0] < 0  # into the tooth, towards its centre line
    assert np.hypot(*(np.array([h0, y0]) + 1e-3 * d)) < np.hypot(h0, y0)  # pushes inwards


# -- the paper's pair: FE beside the analytical model and Table 3 --------------------------
@pytest.fixture(scope='module')
def table3_rows():
    from gear_vib_sim.physics.fem_table import table3_fe
    return table3_fe()


def test_pair_stiffness_is_hertz_in_series_with_both_fe_bodies(table3_rows):
    from gear_vib_sim.physics.stiffness import hertz_stiffness
    d = table3_rows[0]['detail']
    c = np.array(d['fe_pinion']) + np.array(d['fe_gear']) + 1 / hertz_stiffness(PAIR)
    np.testing.assert_allclose(d['fe_pair'], 1 / c, rtol=1e-12)


def test_fe_crack_ratios_within_3_points_of_table3(table3_rows):
    """The acceptance margin of docs/validation.md (3 points of the paper's ratios)."""
    for r in table3_rows[1:]:
        assert abs(r['fe_ratio'] - r['paper_ratio']) < 0.03, r['case']
        assert r['fe'] < table3_rows[0]['fe']


def test_fe_and_analytical_agree_within_the_stated_band(table3_rows):
    """
    FE / analytical pair stiffness in [1, 1.25] at the five positions (docs/fem.md).

    The lower bound is the finding that the 2-D solid is stiffer than Eqs. 4-13 everywhere;
    the upper bound is the band docs/fem.md states for the model as a whole (the terms
    differ by construction: plane sections and a fitted foundation against 2-D elasticity).
    """
    for r in table3_rows:
        ratio = np.array(r['detail']['fe_pair']) / np.array(r['detail']['an_pair'])
        assert np.all((ratio > 1.0) & (ratio < 1.25)), (r['case'], ratio)


def test_fe_body_share_of_the_healthy_tooth_is_positive(table3_rows):
    """The FE tooth clamped on its root chord is stiffer than the tooth on its body."""
    d = table3_rows[0]['detail']
    assert np.all(np.array(d['fe_pinion_tooth']) < np.array(d['fe_pinion']))
    assert np.all(np.array(d['fe_gear_tooth']) < np.array(d['fe_gear']))


def gear_vib(*args):
    import os
    from pathlib import Path
    import subprocess
    import sys
    root = Path(__file__).resolve().parents[1]
    return subprocess.run([sys.executable, '-m', 'gear_vib_sim.apps.cli', *args], cwd=root,
                          capture_output=True, text=True, timeout=300,
                          env=dict(os.environ, PYTHONPATH=str(root)))


def test_cli_fem_reports_the_configured_crack(table3_rows):
    import json
    proc = gear_vib('stiffness', '--fem', '--json', '-p', 'crack_depth_m:=0.0005',
                    '-p', 'crack_length_m:=0.02', '-p', 'crack_depth_end_m:=0.0005')
    assert proc.returncode == 0, proc.stderr
    d = json.loads(proc.stdout)['fem']['five_positions']
    assert d['cracked'] and d['positions'][0] == 'start' and len(d['fe_pair']) == 5
    healthy = table3_rows[0]['detail']['fe_pair']
    assert np.all(np.array(d['fe_pair']) < np.array(healthy))


def test_cli_fem_plane_is_checked():
    proc = gear_vib('stiffness', '--fem', '--fem-plane', 'plate')
    assert proc.returncode == 2 and '--fem-plane' in proc.stderr


# -- the FE pair curve for the dynamics (stiffness_model: fem_calibrated) --------------------
def test_tabulated_fe_curve_interpolates_the_fe_between_its_nodes():
    from gear_vib_sim.physics.fem_calibrated import _nodes, FeTabulatedStiffness
    model = FeTabulatedStiffness(PAIR)
    s = _nodes(PAIR, model.n_table)
    mid = (s[:-1] + s[1:]) / 2
    k_fe, _, _ = fem.pair_stiffness_fe(PAIR, mid)
    np.testing.assert_allclose(model.pair_stiffness(mid), k_fe, rtol=2e-4)


def test_tabulated_fe_curve_is_built_once_and_drives_the_dynamics():
    from gear_vib_sim.physics.equations import GearDynamics
    from gear_vib_sim.physics.fem_calibrated import fe_pair_table, mesh_model
    crack = {'crack_depth_m': 0.66e-3, 'crack_depth_end_m': 0.66e-3, 'crack_length_m': W,
             'crack_angle_deg': 70.0}
    model = mesh_model(crack, 'fem_calibrated')
    before = fe_pair_table.cache_info().misses
    again = mesh_model(crack, 'fem_calibrated')
    k = again.pair_stiffness(POS, cracked=True)
    assert fe_pair_table.cache_info().misses - before <= 1  # the healthy table, if new
    np.testing.assert_array_equal(model.pair_stiffness(POS, cracked=True), k)
    healthy = model.pair_stiffness(POS, cracked=False)
    assert np.all(k < healthy)
    dyn = GearDynamics(crack, mesh=model)
    _, kk, active = dyn.mesh.contacts(np.linspace(0, 2 * math.pi, 721))
    assert np.all(kk[active] > 0)
    analytical = mesh_model(crack).pair_stiffness(POS)
    assert np.all(healthy > analytical)  # the finding of docs/fem.md


def test_unknown_stiffness_model_names_the_parameter():
    from gear_vib_sim.physics.fem_calibrated import mesh_model
    with pytest.raises(ParameterError, match='stiffness_model'):
        mesh_model({}, 'fitted')


def test_stiffness_model_parameter_selects_the_fe_curve():
    from gear_vib_sim.physics.equations import GearDynamics
    from gear_vib_sim.physics.fem_calibrated import FeTabulatedStiffness
    from gear_vib_sim.physics.params import resolve
    assert resolve()['stiffness_model'] == 'analytical'
    assert type(GearDynamics().mesh).__name__ == 'MeshStiffness'
    dyn = GearDynamics({'stiffness_model': 'fem_calibrated'})
    assert isinstance(dyn.mesh, FeTabulatedStiffness)
    with pytest.raises(ParameterError, match='stiffness_model'):
        resolve({'stiffness_model': 'fitted'})
