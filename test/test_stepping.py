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
The time-stepping path: accuracy against solve_ivp, speed profiles, bounded cost.

References are solve_ivp DOP853 (rtol 1e-10) on the same equations
(:func:`gear_vib_sim.physics.reference.solve_reference`), the periodic model where both
paths apply, and closed forms of the speed profile.
"""
import math
import tracemalloc

from gear_vib_sim.physics import GearDynamics, ParameterError, Simulator
from gear_vib_sim.physics.cost import plan
from gear_vib_sim.physics.equations import NX, NZ
from gear_vib_sim.physics.params import resolve
from gear_vib_sim.physics.reference import solve_reference
from gear_vib_sim.physics.speed_profile import parse_profile, SpeedProfile
from gear_vib_sim.physics.stepping import _chain_py, COMPILED, SteppingModel
from gear_vib_sim.physics.validation import check_buildable
import numpy as np
import pytest

FS = 51200.0
CRACK = {'crack_depth_m': 1e-3, 'crack_length_m': 0.012}
pytestmark = pytest.mark.timeout(300)


def _against_dop853(rpm, seconds, points=(), values=None, method='DOP853', rtol=1e-12):
    """
    RMS errors of pinion y acceleration and displacement: stepping vs DOP853 (rtol 1e-12).

    Returns ``[(rms error, rms of the reference about its mean), ...]`` for both channels
    and the floor of the acceleration: 1e-10 of the static mesh force over the pinion's
    mass.  An acceleration is a difference of forces of the order of the static mesh
    force computed from states held to float64; at a few rpm the acceleration itself is
    only ~1e-9 of that force per mass, so its error cannot fall below such a floor.
    """
    vals = {'pinion_speed_rpm': rpm, **CRACK, **(values or {})}
    dyn = GearDynamics(vals)
    top = max([rpm] + [p[1] for p in points])
    model = SteppingModel(dyn, ['pinion_y_accel', 'pinion_y_disp'], FS, 0.0,
                          omega_max=top * math.pi / 30)
    profile = SpeedProfile(0.0, rpm, tuple(points), 0.0)
    z0 = model.static_state(0.0)
    n = int(seconds * FS) * model.substeps
    z, phi, terms = model.integrate(z0, 0.0, n, profile)
    sel = np.arange(0, n + 1, model.substeps)
    y = model.outputs(z[sel], phi[sel], terms[sel])
    ref, _ = solve_reference(dyn, z0[:NX], 0.0, sel * model.h, method=method, rtol=rtol,
                             profile=profile if points else None)
    yr = model.outputs(np.concatenate([ref, np.ones((len(ref), 1))], axis=1), phi[sel],
                       terms[sel])
    floor = 1e-10 * dyn.load / dyn.rb2 / dyn.mass[1]
    return [(float(np.sqrt(np.mean((a - b) ** 2))), float(np.std(b)))
            for a, b in zip(y, yr)], floor


@pytest.mark.parametrize('rpm, seconds, points', [
    (2000.0, 0.03, ()),                               # where the table path also works
    (30.0, 0.05, ()),
    (1.0, 0.05, ()),
    (300.0, 0.06, ((0.06, 1110.0),)),                 # run-ups of 13500 rpm/s
    (10.0, 0.06, ((0.06, 820.0),)),
], ids=['2000rpm', '30rpm', '1rpm', 'ramp-300-1110', 'ramp-10-820'])
def test_stepping_agrees_with_dop853(rpm, seconds, points):
    """
    Agree with DOP853 within 5e-5 of the signal's RMS (a crack on).

    Plus the float64 floor for the acceleration (see :func:`_against_dop853`).
    """
    ((e_acc, s_acc), (e_disp, s_disp)), floor = _against_dop853(rpm, seconds, points)
    assert e_acc < 5e-5 * s_acc + floor, (e_acc / s_acc, floor / s_acc)
    assert e_disp < 5e-5 * s_disp, e_disp / s_disp


def test_stepping_agrees_with_radau_under_stiff_bearing_damping():
    """
    A damper far stiffer than the step (h |lambda| of 150): still within 5e-5 of Radau.

    The step's split parts and contact events use a Taylor series, scaled into pieces of
    norm 1; unscaled, the series of exp(-150) is of the order of 150^18 / 18!, and the
    stream diverges at the first tooth entry.
    """
    values = {'gear_bearing_damping_ns_per_m': 7.6e6}
    dyn = GearDynamics({**CRACK, **values})
    model = SteppingModel(dyn, ['pinion_y_accel'], FS, 0.0)
    assert model.h * 7.6e6 / dyn.values['gear_mass_kg'] > 100, 'not stiff: tests nothing'
    ((e_acc, s_acc), (e_disp, s_disp)), floor = _against_dop853(
        2000.0, 0.004, (), values, method='Radau', rtol=1e-10)
    assert e_acc < 5e-5 * s_acc + floor, (e_acc / s_acc, floor / s_acc)
    assert e_disp < 5e-5 * s_disp, e_disp / s_disp


def _stepped_and_reference(model, dyn, z0, rpm, seconds):
    """
    Return the model's outputs stepped from z0 and those of DOP853 (rtol 1e-11).

    Both at the sample instants of ``seconds`` at constant ``rpm``: (y, y_ref), rows in
    the model's channel order.
    """
    n = int(seconds * FS) * model.substeps
    z, phi, terms = model.integrate(z0, 0.0, n, SpeedProfile.constant(rpm))
    sel = np.arange(0, n + 1, model.substeps)
    y = model.outputs(z[sel], phi[sel], terms[sel])
    ref, _ = solve_reference(dyn, z0[:NX], 0.0, sel * model.h, rtol=1e-11)
    yr = model.outputs(np.concatenate([ref, np.ones((len(ref), 1))], axis=1), phi[sel],
                       terms[sel])
    return y, yr


def _contact_loss_errors(steps_per_period):
    """
    Return the errors of a run with contact loss and the samples with the teeth apart.

    The load dropped from 60 to 2 N m at 2000 rpm: the teeth, deflected for 60 N m, fly
    apart and impact again.  The errors: relative RMS against DOP853 of the pinion y
    acceleration, displacement and mesh force.
    """
    dyn = GearDynamics({**CRACK, 'load_torque_nm': 2.0})
    model = SteppingModel(dyn, ['pinion_y_accel', 'pinion_y_disp', 'mesh_force'], FS, 0.0,
                          steps_per_period=steps_per_period)
    z0 = SteppingModel(GearDynamics({**CRACK}), ['pinion_y_disp'], FS, 0.0).static_state(0.0)
    y, yr = _stepped_and_reference(model, dyn, z0, 2000.0, 0.01)
    errors = [np.sqrt(np.mean((a - b) ** 2)) / np.std(b) for a, b in zip(y, yr)]
    return np.array(errors), int(np.sum(yr[2] == 0.0))


def test_resonance_contact_loss_agrees_with_dop853():
    """
    Steady contact loss on the 4.9 kHz mode (9800 rpm), stepped: within 1 % of DOP853.

    From the quasi-static state the teeth start to separate within a few mesh periods;
    12 ms hold about 40 of them.  The simulator steps such a model with 8 steps per
    sample (the most real time allows); the error grows with the number of impacts.
    """
    sim = Simulator({'pinion_speed_rpm': 9800.0}, ['pinion_y_accel'])
    assert sim.stepping and sim.model.plan.contact_loss and sim.model.substeps == 8
    dyn = GearDynamics({'pinion_speed_rpm': 9800.0})
    model = SteppingModel(dyn, ['pinion_y_accel', 'mesh_force'], FS, 0.0,
                          steps_per_period=sim.model.steps_per_period,
                          omega_max=9800.0 * math.pi / 30)
    y, yr = _stepped_and_reference(model, dyn, model.static_state(0.0), 9800.0, 0.012)
    assert np.mean(yr[1] == 0.0) > 0.05, 'no contact loss: the test does not test it'
    err = np.sqrt(np.mean((y[0] - yr[0]) ** 2)) / np.std(yr[0])
    assert err < 1e-2, err


def test_contact_loss_is_located_inside_a_step():
    """
    Follow DOP853 through impacts within 5e-3 at the default step, the error as h^2.

    A contact event located at a node instead would be of the first order: an error of
    0.5 at the default step.
    """
    coarse, apart = _contact_loss_errors(12.0)
    fine, _ = _contact_loss_errors(24.0)
    assert apart > 50, 'no contact loss: the test does not test it'
    assert np.all(coarse < 5e-3), coarse
    assert np.all(fine < coarse / 3.0), (coarse, fine)


def test_both_paths_give_the_same_point_samples_at_2000_rpm():
    """With the anti-alias filter off the stepping path samples the same physics: 4e-6."""
    ch = ['pinion_y_accel', 'pinion_y_disp']
    table = Simulator({'anti_alias_cutoff_hz': 0.0}, channels=ch)
    stepped = Simulator({'anti_alias_cutoff_hz': 0.0}, channels=ch, build_memory_mb=16)
    assert not table.stepping and stepped.stepping
    a, b = table.step(1536 * 30), stepped.step(1536 * 30)
    for c in ch:                      # the last 10 revolutions: start-up transient gone
        x, y = a[c][-15360:], b[c][-15360:]
        assert np.std(x - y) / np.std(x) < 2e-5, c


def test_stepped_filter_keeps_the_band_below_the_cutoff():
    """
    Filter as the periodic model's ideal filter does below the cut-off.

    The anti-alias filter of the stepping path against the periodic model's exact
    continuous-time (ideal) filter: every mesh harmonic up to the cut-off (20.48 kHz)
    within 1e-4 of the largest line (point samples of the steps, instead of their means,
    would leave aliases of 4e-3 of it); above the cut-off the FIR's transition band passes
    what the ideal filter removes, below the unfiltered line.
    """
    ch = ['pinion_y_accel']

    def harmonics(values, **kw):
        a = Simulator(values, channels=ch, **kw).step(1536 * 60)['pinion_y_accel']
        return np.abs(np.fft.rfft(a[-1536 * 20:].reshape(20, 1536).mean(0)))

    table, stepped = harmonics({}), harmonics({}, build_memory_mb=16)
    raw = harmonics({'anti_alias_cutoff_hz': 0.0}, build_memory_mb=16)
    big = table.max()
    shaft_hz = 2000.0 / 60.0
    for order in range(30, 768, 30):                   # 30 teeth: the mesh harmonics
        if order * shaft_hz <= 20480.0:
            assert abs(stepped[order] - table[order]) < 1e-4 * big, order
        else:
            assert table[order] < 1e-12 * big and stepped[order] < raw[order], order


def test_output_does_not_depend_on_chunking_on_the_stepping_path():
    ch = ['pinion_y_accel', 'pinion_y_disp', 'pinion_angle', 'pinion_speed', 'mesh_force']
    for prof in ([], [0.3, 600.0]):
        v = {'pinion_speed_rpm': 300.0, 'speed_profile': prof, 'noise_accel_mps2': 1.0}
        a = Simulator(v, channels=ch, build_memory_mb=16)
        b = Simulator(v, channels=ch, build_memory_mb=16)
        assert a.stepping
        xa = a.step(30000)
        parts = [b.step(n) for n in (1, 999, 3333, 7000, 8667, 10000)]
        for c in xa:
            assert np.array_equal(xa[c], np.concatenate([p[c] for p in parts])), (prof, c)


def test_the_compiled_kernel_is_the_python_one():
    """The numba kernel and its plain-Python source give the same states."""
    if not COMPILED:
        pytest.skip('numba is not installed: the plain kernel is the only one')
    s = Simulator({'pinion_speed_rpm': 100.0, **CRACK})
    m = s.model
    prof = SpeedProfile(0.0, 100.0, ((0.05, 900.0),), 0.0)
    z, _, _ = m.integrate(m.static_state(0.0), 0.0, 3000, prof)
    # the same steps through the Python function
    import gear_vib_sim.physics.stepping as st
    compiled = st._chain
    try:
        st._chain = _chain_py
        z2, _, _ = m.integrate(m.static_state(0.0), 0.0, 3000, prof)
    finally:
        st._chain = compiled
    assert np.allclose(z, z2, rtol=1e-12, atol=1e-300)


# -- speed profiles -------------------------------------------------------------------------
def test_a_run_up_from_10_to_3000_rpm_is_followed_by_the_shaft():
    """
    Follow a run-up from 10 to 3000 rpm over 10 s.

    The shaft speed (the angle channel's slope over 0.1 s) within 1 % above 500 rpm; the
    nominal angle is the exact integral; the model ends in the profile's last speed.
    """
    s = Simulator({'speed_profile': [0.0, 10.0, 10.0, 3000.0]},
                  channels=['pinion_angle', 'pinion_y_accel'])
    assert s.stepping
    angle = np.concatenate([s.step(5120)['pinion_angle'] for _ in range(105)])
    t = np.arange(len(angle)) / FS
    win = 5120
    for k in range(10, 100):
        sl = slice(k * win, (k + 1) * win)
        slope = np.polyfit(t[sl], angle[sl], 1)[0] * 30 / math.pi
        want = 10.0 + (3000.0 - 10.0) * (t[sl].mean() / 10.0)
        if want > 500.0:
            assert slope == pytest.approx(want, rel=0.01), (k, slope, want)
    assert s.profile_done and s.profile_end_rpm == 3000.0
    assert s.nominal_rpm == pytest.approx(3000.0, rel=1e-12)
    # nominal angle: 10 rpm for the start, the trapezoid of the ramp
    expected = (10.0 + 3000.0) / 2 * 10.0 / 60.0 * 2 * math.pi
    assert angle[int(10 * FS)] == pytest.approx(expected, rel=1e-3)


def test_profile_angle_is_the_integral_of_its_speed():
    p = SpeedProfile(2.0, 2000.0, tuple(parse_profile([0.0, 10.0, 10.0, 3000.0])), 1.0)
    t = np.linspace(2.0, 15.0, 13001)
    w = p.omega(t)
    integral = 1.0 + np.concatenate([[0.0], np.cumsum(0.5 * (w[1:] + w[:-1]) * np.diff(t))])
    assert np.allclose(p.angle(t), integral, rtol=1e-9, atol=1e-6)
    assert float(p.omega(2.0)) == pytest.approx(10 * math.pi / 30)
    assert float(p.alpha(5.0)) == pytest.approx((3000 - 10) * math.pi / 30 / 10)
    assert float(p.alpha(13.0)) == 0.0 and p.t_end == 12.0


@pytest.mark.parametrize('flat, word', [
    ([1.0], 'pairs'), ([1.0, 100.0, 0.5, 200.0], 'increasing'), ([-1.0, 100.0], '>= 0'),
    ([1.0, 0.5], 'outside'), ([1.0, 30000.0], 'outside'), ([float('nan'), 10.0], 'finite'),
])
def test_bad_profiles_are_refused_with_the_parameter_named(flat, word):
    with pytest.raises(ParameterError, match=word) as err:
        Simulator({}).prepare({'speed_profile': flat})
    assert err.value.name == 'speed_profile'


def test_a_speed_cannot_change_under_a_running_profile():
    s = Simulator({'speed_profile': [10.0, 1000.0]})
    with pytest.raises(ParameterError, match='speed_profile is running') as err:
        s.prepare({'pinion_speed_rpm': 500.0})
    assert err.value.name == 'pinion_speed_rpm'
    s.prepare({'pinion_speed_rpm': 500.0, 'speed_profile': []})   # together: fine


def test_a_profile_dropped_mid_ramp_gives_the_constant_speed_of_the_parameters():
    """An empty speed_profile means the constant pinion_speed_rpm, also in mid-ramp."""
    s = Simulator({'pinion_speed_rpm': 5.0, 'speed_profile': [0.0, 5.0, 2.0, 3000.0]},
                  channels=['pinion_angle', 'pinion_y_accel'])
    s.step(int(FS))                                     # 1 s: half way up the ramp

    def rpm_now(seconds: float) -> float:
        """Mean speed over the next ``seconds`` (whole mesh periods: no vibration in it)."""
        a = s.step(int(seconds * FS))['pinion_angle']
        return 60.0 * (a[-1] - a[0]) / (2.0 * math.pi * seconds)
    assert 1000.0 < rpm_now(0.1) < 3000.0               # the ramp runs
    s.apply(s.prepare({'speed_profile': []}))
    assert s.stepping and s.nominal_rpm == 5.0
    rpm_now(2.0)                                        # the controller pulls it down
    assert rpm_now(2.0) == pytest.approx(5.0, rel=0.01)   # 2 s: 5 mesh periods at 5 rpm


# -- bounded cost ---------------------------------------------------------------------------
def test_one_rpm_builds_in_bounded_memory():
    """
    Build and run 1 rpm for a second within 100 MB.

    A tabulated revolution at 1 rpm would need a (8 million x 14 x 14) array (12.9 GB):
    the model is stepped instead.
    """
    s = Simulator({}, channels=['pinion_y_accel', 'pinion_angle'])
    tracemalloc.start()
    try:
        s.apply(s.prepare({'pinion_speed_rpm': 1.0}))
        out = s.step(51200)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert s.stepping and peak < 100e6, peak
    assert np.all(np.isfinite(out['pinion_y_accel']))


@pytest.mark.parametrize('rpm, channels', [(2000.0, 9), (900.0, 9), (2137.0, 3)])
def test_the_table_estimate_is_not_below_a_real_build(rpm, channels):
    """Peak memory of a real build (tracemalloc) within the estimate that chose it."""
    from gear_vib_sim.physics import CHANNELS
    values = {'pinion_speed_rpm': rpm, **CRACK}
    chans = [c for c in CHANNELS if c != 'time_s'][:channels]
    how = plan(Simulator(values, channels=chans).params, len(chans), FS, 1e6, 1e6)
    assert how.path == 'table'
    tracemalloc.start()
    try:
        Simulator(values, channels=chans)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak / 1e6 <= how.memory_mb, (peak / 1e6, how.memory_mb)
    assert peak / 1e6 >= 0.5 * how.memory_mb        # and not absurdly pessimistic


@pytest.mark.parametrize('teeth, rpm', [(20, 2000.0), (60, 600.0), (100, 1500.0)])
def test_the_table_estimate_bounds_the_filter_line_spectrum(teeth, rpm):
    """
    Bound the anti-alias filter's direct line-spectrum sum, counted in a real build.

    It grows with the teeth and as 1 / speed squared (orders, Gauss points); unbounded it
    made a 4 s build budget a 9 s build (200 teeth at 108 rpm).
    """
    from gear_vib_sim.physics.cost import _line_spectrum_terms
    values = {'pinion_speed_rpm': rpm, 'pinion_teeth': teeth, 'gear_teeth': teeth + 3}
    s = Simulator(values, build_memory_mb=1e6, build_time_s=1e6)
    assert not s.stepping
    how = s.model.plan
    bound = _line_spectrum_terms(s.params, rpm, how.intervals, teeth)
    assert s.model.line_terms <= bound <= 6 * s.model.line_terms, (s.model.line_terms, bound)


def test_a_build_the_filter_would_make_slow_is_stepped():
    """200 teeth at 108 rpm with the filter: a table over budget, so the stepping path."""
    values = {'pinion_speed_rpm': 108.0, 'pinion_teeth': 200, 'gear_teeth': 203}
    how = plan(resolve(values), 3, FS, 512.0, 4.0)
    assert how.path == 'stepping' and how.build_s > 4.0, how.reason
    assert plan(resolve({**values, 'anti_alias_cutoff_hz': 0.0}), 3, FS, 512.0,
                4.0).build_s < how.build_s


@pytest.mark.parametrize('name, value', [
    ('pinion_inertia_kgm2', 1e-9), ('pinion_mass_kg', 1e-4), ('gear_mass_kg', 1e-4)])
def test_values_no_path_can_run_are_refused_with_the_nearest_that_can(name, value):
    s = Simulator({})
    with pytest.raises(ParameterError, match='nearest') as err:
        s.prepare({name: value})
    assert err.value.name == name
    nearest = float(err.value.reason.rsplit('about ', 1)[1])
    s.apply(s.prepare({name: nearest * 1.2}))         # just inside: builds
    assert np.all(np.isfinite(s.step(2048)['pinion_y_accel']))


def test_the_quasi_static_start_has_no_impact():
    """
    Start a stepped stream at rest in its quasi-static state, without an impact.

    The teeth in contact from the first sample, the mesh force near the load's.
    """
    m = Simulator({'pinion_speed_rpm': 1.0}).model
    z0 = m.static_state(0.0)
    assert z0.shape == (NZ,)
    dyn = m.dyn
    z, phi, terms = m.integrate(z0, 0.0, 3000, SpeedProfile.constant(1.0))
    n = terms[:, 0] * (z[:, :6] @ dyn.g) + dyn.cm * (z[:, 6:12] @ dyn.g)
    assert np.all(n > 0) and abs(n[0] / (dyn.load / dyn.rb2) - 1) < 0.05


def test_a_channel_change_on_the_stepping_path_keeps_streaming():
    """
    Keep streaming after a channel change on the stepping path.

    With other channels (or another step rate) the new stream's FIR does not take the old
    stream's step means (a different row count would break it).
    """
    s = Simulator({'pinion_speed_rpm': 300.0}, build_memory_mb=16)
    assert s.stepping
    s.step(3000)
    for channels in (['pinion_y_accel'], ['pinion_y_accel', 'gear_y_disp', 'gear_x_accel']):
        s.apply(s.prepare({}, channels=['pinion_angle', *channels]))
        out = s.step(3000)
        assert all(np.all(np.isfinite(out[c])) for c in channels)
    s.apply(s.prepare({'pinion_mass_kg': 0.1}))        # more steps per sample
    assert np.all(np.isfinite(s.step(3000)['gear_x_accel']))


def test_a_slow_system_with_the_filter_on_still_decimates():
    """
    Build a soft, heavy gear pair whose step would be one sample long.

    Its highest natural frequency needs fewer than two steps per sample; the anti-alias
    FIR decimates, so the model takes two (a FIR at the output Nyquist cannot be designed).
    """
    # a third of the default load: the 0.1 mm face deflects by 0.9 modules (the default
    # load would be 1.4, refused by check_deflection); the frequencies do not depend on it
    soft = {'face_width_m': 0.0001, 'pinion_bearing_stiffness_n_per_m': 1000.0,
            'gear_bearing_stiffness_n_per_m': 1000.0, 'pinion_inertia_kgm2': 149.0,
            'pinion_mass_kg': 100.0, 'gear_mass_kg': 100.0, 'load_torque_nm': 20.0}
    s = Simulator(soft, build_memory_mb=16)
    assert s.stepping and s.model.substeps >= 2
    assert np.all(np.isfinite(s.step(3000)['pinion_y_accel']))


# no damping at all and the largest friction: the tabulated revolution has no stable orbit
UNDAMPED_FRICTION = {'friction_coeff': 0.5, 'mesh_damping_ns_per_m': 0.0,
                     'pinion_bearing_damping_ns_per_m': 0.0,
                     'gear_bearing_damping_ns_per_m': 0.0}


def test_a_model_without_a_stable_orbit_is_stepped_and_stays_bounded():
    from gear_vib_sim.physics.propagation import PeriodicModel, UnstableModel
    # the premise, checked on its own: the linear orbit grows (Floquet multiplier > 1)
    with pytest.raises(UnstableModel, match='Floquet multiplier'):
        PeriodicModel(GearDynamics(UNDAMPED_FRICTION), ['pinion_y_accel'], FS, 0.0, 12.0)
    sim = Simulator(UNDAMPED_FRICTION, ['pinion_y_disp', 'pinion_y_accel'])
    assert sim.stepping and sim.model.plan.unstable and 'separate' in sim.model.plan.reason
    seconds = [sim.step(int(FS) // 2)['pinion_y_disp'] for _ in range(6)]
    rms = [float(np.std(s)) for s in seconds]
    assert all(np.all(np.isfinite(s)) for s in seconds)
    # at 2000 rpm the linear orbit would grow by its multiplier (> 2) every revolution,
    # 1e5 per half second; the teeth separating bound it: the last half seconds stay
    # within a factor 2 of each other
    assert max(rms[3:]) < 2.0 * min(rms[3:]), rms


def test_a_diverging_stepped_stream_is_refused_and_restarts_quasi_static():
    from gear_vib_sim.physics.propagation import UnstableModel
    sim = Simulator({'pinion_speed_rpm': 5.0}, ['pinion_y_disp'])
    assert sim.stepping
    quiet = sim.step(512)['pinion_y_disp']
    x = sim.state
    x[1] = 5.0                          # 5 m: no gear pair moves that far
    sim.state = x
    n = sim.samples
    with pytest.raises(UnstableModel, match='diverges'):
        sim.step(512)
    assert sim.samples == n             # nothing of it was returned
    again = sim.step(512)['pinion_y_disp']
    assert np.all(np.abs(again - np.mean(quiet)) < 10 * np.ptp(quiet) + 1e-9)


@pytest.mark.parametrize('scale', [0.02, 0.2, 2.0, 50.0, 5e3])
def test_the_kernels_taylor_matches_the_exact_exponential_from_mild_to_stiff(scale):
    """
    expm(tau a) v of the kernel (both the compiled and the Python one), exact to 1e-11.

    a = Q diag(lambda) Q^T, Q orthogonal: its exponential is known in closed form.
    ``scale`` sets ||tau a||: below 1 the plain series, then a few pieces, then the
    squared matrix; decaying modes (negative lambda, as damping makes) and a growing
    one at the smallest scales.
    """
    from gear_vib_sim.physics.stepping import _taylor, _taylor_py
    rng = np.random.default_rng(4)
    na = NZ + 1
    q, _ = np.linalg.qr(rng.normal(size=(na, na)))
    lam = -scale * np.linspace(0.05, 1.0, na)
    if scale < 1.0:
        lam[0] = scale
    a = q @ np.diag(lam) @ q.T
    v0 = rng.normal(size=na)
    want = q @ (np.exp(lam) * (q.T @ v0))
    for fn in (_taylor, _taylor_py):
        r, t = np.empty(na), np.empty(na)
        fn(a, 1.0, v0.copy(), r, t)
        err = np.max(np.abs(r - want))
        assert err <= 1e-11 * np.max(np.abs(want)) + 1e-14 * np.max(np.abs(v0)), (fn, err)


# a set the parameter fuzz accepted (bench/fuzz_stepping.py, seed 20261215, update 178)
# whose stepped motion diverged: a very soft mesh (about 840 N/m, a static transmission
# error of 110 m) under a hugely overdamped mesh mode (cm h / m_eq about 4e4)
SOFT_OVERDAMPED_MESH = {
    'pinion_teeth': 28, 'gear_teeth': 24, 'module_m': 0.04577862700894005,
    'face_width_m': 0.00260364367300322, 'pressure_angle_deg': 19.269735197160752,
    'addendum_coeff': 1.2301585556042371, 'youngs_modulus_pa': 1e9,
    'poisson_ratio': 0.45763956401797706, 'pinion_bore_radius_m': 0.5,
    'root_fillet_radius_coeff': 0.07050705518732911, 'crack_angle_deg': 42.05637012780834,
    'crack_start_height_m': 0.014479961397768698, 'pinion_speed_rpm': 1011.0259756007094,
    'load_torque_nm': 48917.277249042345, 'pinion_inertia_kgm2': 9.807588979304946e-06,
    'gear_inertia_kgm2': 2.439806887429944e-05, 'pinion_mass_kg': 458.32837191344646,
    'gear_mass_kg': 0.40327095371783966,
    'pinion_bearing_stiffness_n_per_m': 748522084.3355238,
    'gear_bearing_stiffness_n_per_m': 14433406340.552685,
    'pinion_bearing_damping_ns_per_m': 1e7, 'mesh_damping_ns_per_m': 460003.1193476174,
    'friction_coeff': 0.18547473080692772, 'drive_bandwidth_hz': 0.1}


def test_a_mesh_that_deflects_more_than_a_module_is_refused_with_the_parameter_named():
    """
    The set the core fuzz found diverging is refused before any build.

    Its teeth would deflect by about 150 m under the load (a module is 46 mm): the
    stiffness model does not hold there, and the check names the parameter changed.
    """
    from gear_vib_sim.physics.cost import static_deflection_m
    values = resolve(SOFT_OVERDAMPED_MESH)
    dyn = GearDynamics(values)
    delta, k_min = static_deflection_m(dyn)
    # the lowest stiffness from the pair curves evaluated directly (not the splines the
    # dynamics use), the deflection by hand from it
    k_curve = float(dyn.mesh.curve(64).total.min())
    assert k_min == pytest.approx(k_curve, rel=1e-5)
    assert delta == pytest.approx(values['load_torque_nm'] / dyn.rb2 / k_curve, rel=1e-5)
    assert delta > 100 * values['module_m']
    with pytest.raises(ParameterError, match='deflect') as err:
        check_buildable(values, {'youngs_modulus_pa', 'pinion_speed_rpm'})
    assert err.value.name == 'youngs_modulus_pa'
    with pytest.raises(ParameterError, match='deflect') as err:
        Simulator(SOFT_OVERDAMPED_MESH)
    # the defaults deflect by well under a hundredth of a module, and stay accepted
    d0, _ = static_deflection_m(GearDynamics({}))
    assert d0 < 0.01 * resolve({})['module_m']
    check_buildable(resolve({}))
    # the same gear pair at a load that deflects it by twice its module: refused
    heavy = 2.0 * resolve({})['load_torque_nm'] * resolve({})['module_m'] / d0
    with pytest.raises(ParameterError, match='deflect') as err:
        check_buildable(resolve({'load_torque_nm': heavy}), {'load_torque_nm'})
    assert err.value.name == 'load_torque_nm'


def test_a_soft_overdamped_mesh_transmits_the_load():
    """
    The mean mesh force over 2 ms is the quasi-static one (the load through the mesh).

    The gear's moment balance gives ``N = Tg / (rb2 - mu Lg)`` at every angle; over 2 ms
    (about one mesh period) a motion that stays near its quasi-static start transmits
    that on average (scipy Radau, rtol 1e-9, on these values: 9.26e4 N, standard
    deviation 490 N).
    """
    dyn = GearDynamics(SOFT_OVERDAMPED_MESH)
    model = SteppingModel(dyn, ['mesh_force'], FS, 0.0,
                          omega_max=SOFT_OVERDAMPED_MESH['pinion_speed_rpm'] * math.pi / 30)
    z0 = model.static_state(0.0)
    n = int(0.002 * FS) * model.substeps
    z, phi, terms = model.integrate(z0, 0.0, n, SpeedProfile.constant(
        SOFT_OVERDAMPED_MESH['pinion_speed_rpm']))
    force = model.outputs(z, phi, terms)[0]
    quasi_static = dyn.load / (dyn.rb2 - dyn.mu * terms[:, 3])
    assert np.mean(force) == pytest.approx(np.mean(quasi_static), rel=0.05)


def test_a_soft_overdamped_mesh_step_propagator_matches_a_fine_product():
    """
    The tabulated step propagator where the Magnus series does not converge.

    Light shafts under mesh damping make ``h ||A||`` about 1e5: the fourth-order Magnus
    exponent's commutator term would dominate it.  The table node must match the product
    of 400 exact exponentials of the system frozen at sub-step mid-angles (scipy expm).
    """
    import scipy.linalg
    dyn = GearDynamics(SOFT_OVERDAMPED_MESH)
    w = SOFT_OVERDAMPED_MESH['pinion_speed_rpm'] * math.pi / 30
    model = SteppingModel(dyn, ['mesh_force'], FS, 0.0, omega_max=w)
    assert model.h * np.max(np.abs(np.linalg.eigvals(model.system(np.zeros(1))[0]))) > 1e4
    h, d = model.h, model._balance
    pm = 0.37 * dyn.pair.mesh_period_angle
    ref = np.eye(NX + 2)
    for i in range(400):
        p = pm - 0.5 * w * h + (i + 0.5) * w * h / 400
        ref = scipy.linalg.expm(h / 400 * model.system(np.array([p]))[0]) @ ref
    got = model._lookup(np.array([pm]), np.array([w]))[0]
    err = np.abs((got - ref[:NX]) * d[:NX, None] / d[None, :])
    assert err.max() < 1e-4 * np.abs(ref[:NX] * d[:NX, None] / d[None, :]).max()


def test_an_accepted_soft_overdamped_mesh_carries_the_load():
    """
    A set the build checks accept, stepped: its mesh carries the load.

    The same light shafts at a load that deflects the teeth far less than a module: the
    mean mesh force over 20 ms is the quasi-static one within 5 %.  (How fast it is
    stepped is measured by ``python bench/fuzz_stepping.py``, not here.)
    """
    values = resolve(dict(SOFT_OVERDAMPED_MESH, load_torque_nm=10.0))
    check_buildable(values, {'load_torque_nm'})
    dyn = GearDynamics(values)
    rpm = values['pinion_speed_rpm']
    model = SteppingModel(dyn, ['mesh_force'], FS, 0.0, omega_max=rpm * math.pi / 30)
    profile = SpeedProfile.constant(rpm)
    z0 = model.static_state(0.0)
    z, phi, terms = model.integrate(z0, 0.0, int(0.02 * FS) * model.substeps, profile)
    force = model.outputs(z, phi, terms)[0]
    quasi_static = dyn.load / (dyn.rb2 - dyn.mu * terms[:, 3])
    assert np.mean(force) == pytest.approx(np.mean(quasi_static), rel=0.05)


def test_a_stepped_motion_restarted_from_the_quasi_static_state_goes_on_with_its_profile():
    """restart_stepping: the state is the quasi-static one, samples and profile go on."""
    s = Simulator({'speed_profile': [0.0, 500.0, 2.0, 1500.0]}, channels=['pinion_y_disp'])
    assert s.stepping
    s.step(25600)
    rpm, n = s.nominal_rpm, s.samples
    s.state = s.state + 1e-5                     # knocked off its motion
    assert s.restart_stepping()
    assert s.samples == n and s.nominal_rpm == pytest.approx(rpm, rel=1e-12)
    static = s.model.static_state(s._stream.nominal()[0])[:NX]
    np.testing.assert_allclose(s.state, static, rtol=0, atol=1e-12)
    assert np.all(s.state[NX // 2:] == 0.0)      # at rest relative to the nominal rotation
    after = s.step(25600)['pinion_y_disp']       # the ramp goes on, bounded
    assert np.all(np.isfinite(after)) and s.nominal_rpm > rpm
    assert not Simulator({}).restart_stepping()   # tabulated: nothing to restart
