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
Tests of the 6-DOF dynamics (Chen & Shao 2011, Eqs. 21-22) and the streaming simulator.

The reference for accuracy is ``scipy.integrate.solve_ivp`` (DOP853, rtol 1e-10) on the
same equations (:func:`gear_vib_sim.physics.solve_reference`).  It gives point values of
the continuous signals, so those comparisons run with the anti-alias filter off
(``anti_alias_cutoff_hz: 0.0``, :data:`RAW`); the filter is tested in test_anti_alias.py.
The crack-series checks use the "Method 2" residual: the cracked response minus the
healthy response at the same operating point, sample by sample.
"""
import math

from gear_vib_sim.physics.equations import CHANNEL_UNITS, CHANNELS, GearDynamics, NX
from gear_vib_sim.physics.params import ParameterError
from gear_vib_sim.physics.propagation import PeriodicModel
from gear_vib_sim.physics.reference import solve_reference
from gear_vib_sim.physics.simulator import Simulator
import numpy as np
import pytest

try:
    from gear_vib_sim.signal_processing import indicators as _ind
except ImportError:  # pragma: no cover - the colleague's module is optional here
    _ind = None

FS = 51200.0
P = 1536                     # samples per pinion revolution at 2000 rpm and 51.2 kHz
LARGEST = {'crack_length_m': 0.02, 'crack_depth_m': 1.2e-3, 'crack_depth_end_m': 1.2e-3,
           'crack_angle_deg': 60.0}
RAW = {'anti_alias_cutoff_hz': 0.0}      # filter off: outputs are point samples


def _rms(x):
    return _ind.rms(x) if _ind else float(np.std(x))


def _kurtosis(x):
    if _ind:
        return _ind.kurtosis(x)
    d = x - x.mean()
    return float(np.mean(d ** 4) / np.mean(d ** 2) ** 2)


def _orders(x, revs):
    """Amplitude per shaft order of the time-synchronous average of whole revolutions."""
    tsa = np.asarray(x).reshape(revs, -1).mean(axis=0)
    if _ind:
        return _ind.order_amplitudes(tsa)
    amp = np.abs(np.fft.rfft(tsa)) * 2 / tsa.size
    amp[0] /= 2
    return amp


def _ref_accel(sim, x0, phase0, times):
    """Pinion y acceleration of the DOP853 reference from state x0 at phase0."""
    dyn = sim.model.dyn
    t = times - times[0]
    states, _ = solve_reference(dyn, x0, phase0, t)
    acc = np.array([dyn.rhs(phase0 + dyn.omega * ti, x)[7] for ti, x in zip(t, states)])
    return acc, states


def _rel_rms_error(a, ref):
    return float(np.sqrt(np.mean((a - ref) ** 2)) / np.sqrt(np.mean((ref - ref.mean()) ** 2)))


def _run(values, chunks, channels=None, updates=None):
    sim = Simulator(values, channels)
    parts = []
    for i, n in enumerate(chunks):
        if updates and i in updates:
            sim.update(updates[i])
        parts.append(sim.step(n))
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


# -- API -----------------------------------------------------------------------------------
def test_channels_and_units():
    assert CHANNELS[0] == 'time_s'
    assert set(CHANNELS) == set(CHANNEL_UNITS)
    sim = Simulator(channels=['pinion_y_accel'])
    out = sim.step(10)
    assert list(out) == ['time_s', 'pinion_y_accel']
    assert np.allclose(out['time_s'], np.arange(10) / FS)
    assert sim.time_s == pytest.approx(10 / FS)
    with pytest.raises(ParameterError):
        Simulator(channels=['pinion_z_accel'])


def test_starts_in_periodic_steady_state():
    out = _run({}, [12 * P], ['pinion_y_accel', 'pinion_y_disp'])
    for c in ('pinion_y_accel', 'pinion_y_disp'):
        x = out[c].reshape(12, P)
        assert np.max(np.abs(x[0] - x[-1])) < 1e-9 * np.max(np.abs(x))


# -- streaming -----------------------------------------------------------------------------
@pytest.mark.parametrize('values', [
    {}, {'pinion_speed_rpm': 2137.0}, {'noise_accel_mps2': 5.0, 'noise_disp_m': 1e-8},
    dict(LARGEST, pinion_speed_rpm=9800.0)], ids=['2000rpm', '2137rpm', 'noise', 'contact-loss'])
def test_output_does_not_depend_on_chunking(values):
    a = _run(values, [4000])
    b = _run(values, [1, 6, P, 999, 4000 - 1 - 6 - P - 999])
    c = _run(values, [250] * 16)
    for k in a:
        assert np.array_equal(a[k], b[k]), k
        assert np.array_equal(a[k], c[k]), k


@pytest.mark.parametrize('change', [{'load_torque_nm': 2.0}, {'pinion_speed_rpm': 2137.0},
                                    LARGEST], ids=['load-drop', 'speed', 'crack'])
def test_chunking_independent_through_a_transient(change):
    a = _run({}, [1000, 6000], updates={1: change})
    b = _run({}, [1000, 1, 2047, P, 6000 - 1 - 2047 - P], updates={1: change})
    for k in a:
        assert np.array_equal(a[k], b[k]), k


def test_update_carries_the_state_over():
    sim = Simulator(channels=['pinion_y_disp', 'pinion_speed', 'pinion_angle'])
    before = sim.step(1000)
    x = sim.state
    sim.update({'pinion_speed_rpm': 2137.0})
    after = sim.step(2000)
    # the state is continuous: same deviation state apart from the nominal speed shift
    x2 = sim.state
    assert np.isfinite(x2).all()
    w_old, w_new = 2000 * math.pi / 30, 2137 * math.pi / 30
    sp = np.concatenate([before['pinion_speed'], after['pinion_speed']])
    jump = abs(sp[1000] - sp[999])
    typical = np.max(np.abs(np.diff(before['pinion_speed'])))
    assert jump <= 1.5 * typical               # no jump beyond what the physics does
    assert abs(after['pinion_speed'][0] - (w_old + x[10])) < 2 * typical
    ang = np.concatenate([before['pinion_angle'], after['pinion_angle']])
    assert np.all(np.diff(ang) > 0)
    # the controller brings the speed to the new nominal value
    late = sim.step(int(FS))['pinion_speed']
    assert abs(late[-2000:].mean() - w_new) < 1e-3 * w_new
    disp = np.concatenate([before['pinion_y_disp'], after['pinion_y_disp']])
    assert abs(disp[1000] - disp[999]) <= 1.5 * np.max(np.abs(np.diff(before['pinion_y_disp'])))


def test_bad_update_changes_nothing():
    ref = _run({}, [500, 500])
    sim = Simulator()
    first = sim.step(500)
    for bad in ({'load_torque_nm': -1.0}, {'crack_length_m': 0.03, 'crack_depth_m': 1e-3},
                {'sample_rate_hz': 48000.0}, {'no_such_parameter': 1.0},
                {'pinion_speed_rpm': 'fast'}):
        with pytest.raises(ParameterError):
            sim.update(bad)
    assert sim.params['load_torque_nm'] == 60.0
    second = sim.step(500)
    for k in ref:
        assert np.array_equal(np.concatenate([first[k], second[k]]), ref[k]), k


def test_prepare_is_side_effect_free_and_stale_prepared_is_refused():
    ref = _run({}, [300, 300])
    sim = Simulator()
    a = sim.step(300)
    prep = sim.prepare({'load_torque_nm': 30.0})
    other = sim.prepare({'load_torque_nm': 40.0})
    b = sim.step(300)
    for k in ref:
        assert np.array_equal(np.concatenate([a[k], b[k]]), ref[k]), k
    sim.apply(prep)
    assert sim.params['load_torque_nm'] == 30.0
    with pytest.raises(ParameterError):
        sim.apply(other)


def test_noise_is_seeded_and_only_on_outputs():
    clean = _run({}, [2000], ['pinion_y_accel', 'pinion_y_disp'])
    noisy = _run({'noise_accel_mps2': 10.0, 'noise_disp_m': 1e-8}, [2000],
                 ['pinion_y_accel', 'pinion_y_disp'])
    again = _run({'noise_accel_mps2': 10.0, 'noise_disp_m': 1e-8}, [2000],
                 ['pinion_y_accel', 'pinion_y_disp'])
    for c, s in (('pinion_y_accel', 10.0), ('pinion_y_disp', 1e-8)):
        assert np.array_equal(noisy[c], again[c])
        assert np.std(noisy[c] - clean[c]) == pytest.approx(s, rel=0.1)
    sim = Simulator({'noise_disp_m': 1e-6})
    sim.step(100)
    quiet = Simulator()
    quiet.step(100)
    assert np.allclose(sim.state, quiet.state, rtol=0, atol=1e-18)


# -- the right-hand side that the reference integrates --------------------------------------
@pytest.mark.parametrize('values', [{}, LARGEST, {'pinion_teeth': 23, 'gear_teeth': 31,
                                                  'crack_length_m': 0.008, 'crack_depth_m': 8e-4,
                                                  'cracked_tooth': 7}],
                         ids=['healthy', 'largest-crack', '23-31-teeth'])
def test_rhs_is_the_matrix_form_of_the_same_equations(values):
    """
    The right-hand side (plain floats, one angle) is A z of the system matrix (arrays).

    Two paths to the mesh terms: :meth:`GearDynamics.mesh_terms_at` in rhs, which the
    reference solver calls, and the array path :meth:`GearDynamics.mesh_terms` behind the
    system matrix, which the propagation and stepping use.  They must agree at every kind
    of angle: inside single and double contact, on the tooth entries and pitch-point
    crossings and a hair either side, over several revolutions (the cracked tooth's slots)
    and at negative angles; in contact and with the teeth apart.
    """
    dyn = GearDynamics(values)
    dyn.drive_torque_ff = 1.7 * dyn.load                # any T0: rhs and A must carry it
    rng = np.random.default_rng(5)
    disc = dyn.discontinuities()
    revs = np.arange(-2, 4)[:, None] * 2 * math.pi
    edges = (disc[None, :] + revs).ravel()
    phi = np.concatenate([rng.uniform(-4 * math.pi, 8 * math.pi, 400),
                          edges, np.nextafter(edges, -np.inf), np.nextafter(edges, np.inf)])
    terms = dyn.mesh_terms(phi)
    assert np.ptp(terms[:, 0]) > 0.1 * terms[:, 0].mean(), 'no double/single contact span'
    a = dyn.system_matrix(terms, drive_torque=dyn.drive_torque_ff)
    apart = dyn.system_matrix(terms, contact=False, drive_torque=dyn.drive_torque_ff)
    lifted = 0
    for i, p in enumerate(phi):
        got = np.array(dyn.mesh_terms_at(p))
        assert np.allclose(got, terms[i], rtol=1e-12,
                           atol=1e-12 * abs(terms[i, 0])), (p, got, terms[i])
        # a state of deflection of either sign: in contact or with the teeth apart
        x = rng.normal(size=NX) / dyn.scale * 3.0
        z = np.append(x, 1.0)
        n = terms[i, 0] * (dyn.g @ x[:6]) + dyn.cm * (dyn.g @ x[6:])
        want = (a[i] if n > 0 else apart[i]) @ z
        lifted += n <= 0
        assert np.allclose(dyn.rhs(p, x), want[:NX], rtol=1e-11,
                           atol=1e-11 * np.abs(want[:NX]).max()), p
    assert 0.2 * len(phi) < lifted < 0.8 * len(phi), 'one contact state only'


# -- accuracy against solve_ivp (DOP853, rtol 1e-10) ----------------------------------------
@pytest.mark.parametrize('values', [{}, LARGEST], ids=['healthy', 'largest-crack'])
def test_accuracy_against_dop853(values):
    sim = Simulator(dict(values, **RAW), ['pinion_y_accel'])
    x0 = sim.state
    out = sim.step(3 * P)                                  # three pinion revolutions
    ref, _ = _ref_accel(sim, x0, 0.0, out['time_s'])
    err = _rel_rms_error(out['pinion_y_accel'], ref)
    assert err < 1e-4, err                                 # requirement: 1 %


STEP = dict(LARGEST, load_torque_nm=90.0)    # a crack and a load step: a large transient


def test_transient_after_a_change_against_dop853():
    """
    A crack and load change mid-revolution, then three revolutions of transient.

    The rest of the first revolution is propagated from the state, the following ones
    come from the per-revolution transient basis (table + basis @ e); both must match
    solve_ivp.  The accelerations show the first part (their transient is over within a
    revolution); the pinion speed carries the slow speed-controller transient through
    the basis revolutions, so it is checked there.
    """
    sim = Simulator(RAW, ['pinion_y_accel', 'pinion_speed'])
    sim.step(1000)
    sim.update(STEP)
    x0 = sim.state
    phase0 = float(sim._phase(sim.samples))
    out = sim.step(3 * P)
    assert sim._block is not None and sim._block.track is None    # the basis path ran
    ref, states = _ref_accel(sim, x0, phase0, out['time_s'])
    # the transient must be visible, or this test would not test it: the steady state of
    # the new operating point is far from the reference, in both parts
    quasi = Simulator(dict(RAW, **STEP), ['pinion_y_accel', 'pinion_speed'])
    quasi.step(1000)
    steady = quasi.step(3 * P)
    basis = slice(P - 1000, None)             # the revolutions after the first
    speed_ref = states[:, 10] + sim.model.dyn.omega
    assert _rel_rms_error(steady['pinion_y_accel'], ref) > 1e-3
    assert _rel_rms_error(steady['pinion_speed'][basis], speed_ref[basis]) > 1e-3
    err = _rel_rms_error(out['pinion_y_accel'], ref)
    assert err < 1e-4, err
    err = _rel_rms_error(out['pinion_speed'][basis], speed_ref[basis])
    assert err < 1e-5, err


def test_state_inside_a_transient_revolution_against_dop853():
    """
    A second change while a transient revolution is playing.

    The state there is rebuilt from the revolution's start on demand and must be the
    exact one.
    """
    sim = Simulator(RAW, ['pinion_y_accel'])
    sim.step(1000)
    sim.update(STEP)
    sim.step(P + 300)                       # inside the next (basis) revolution
    assert sim._block.track is None
    orbit = sim.model.state_at(float(sim._phase(sim.samples)))[:12]   # without transient
    x_mid = sim.state
    sim2 = Simulator(RAW, ['pinion_y_accel'])
    sim2.step(1000)
    sim2.update(STEP)
    x0 = sim2.state
    phase0 = float(sim2._phase(sim2.samples))
    times = np.arange(P + 301) / FS
    states, _ = solve_reference(sim2.model.dyn, x0, phase0, times)
    scale = np.abs(states).max(axis=0) + 1e-30
    # the transient is still there: the state is not the periodic orbit's, so a state
    # rebuilt from the wrong start (or the orbit itself) would fail below
    assert np.max(np.abs(states[P + 300] - orbit) / scale) > 1e-3
    err = np.abs(x_mid - states[P + 300]) / scale
    # 1e-5 of the largest value (the rotations' slow drift under the speed controller:
    # the same as on the propagated path); the outputs need 1e-2
    assert np.max(err) < 1e-4, np.max(err)


def test_realign_after_a_speed_change():
    """
    Realigning after a speed change leaves the signal unchanged.

    Back at a speed with whole samples per revolution after a speed change, the grid
    is not on the samples; realigning rebuilds it there without changing the signal
    beyond the numerical error, and transients take the basis path again.
    """
    sim = Simulator(RAW, ['pinion_y_accel'])
    sim.step(1000)
    assert not sim.needs_realign
    sim.update({'pinion_speed_rpm': 2137.0})
    sim.step(P)
    assert not sim.needs_realign               # 2137 rpm: no whole number per revolution
    sim.update({'pinion_speed_rpm': 2000.0})
    sim.step(3 * int(FS))                      # the speed settles
    assert sim.needs_realign
    x0 = sim.state
    phase0 = float(sim._phase(sim.samples))
    sim.apply(sim.prepare_realign())
    assert not sim.needs_realign
    out = sim.step(2 * P)
    ref, _ = _ref_accel(sim, x0, phase0, out['time_s'])
    err = _rel_rms_error(out['pinion_y_accel'], ref)
    assert err < 1e-4, err
    sim.update(STEP)
    sim.step(2 * P)
    assert sim._block is not None and sim._block.track is None    # basis path


def test_accuracy_against_dop853_non_integer_samples_per_revolution():
    sim = Simulator({'pinion_speed_rpm': 2137.0, **RAW}, ['pinion_y_accel'])
    assert sim.model.samples_per_rev is None
    x0 = sim.state
    out = sim.step(1438)
    ref, _ = _ref_accel(sim, x0, 0.0, out['time_s'])
    err = _rel_rms_error(out['pinion_y_accel'], ref)
    assert err < 1e-3, err


def test_contact_loss_fallback_against_dop853():
    """
    A load drop from 60 to 2 N m: the transient lifts the teeth apart.

    The revolution is integrated piecewise (contact / free flight) and must match
    solve_ivp.
    """
    sim = Simulator(RAW, channels=['pinion_y_accel', 'mesh_force', 'mesh_stiffness'])
    sim.step(1000)
    sim.update({'load_torque_nm': 2.0})
    x0 = sim.state
    phase0 = float(sim._phase(sim.samples))
    out = sim.step(P // 2)
    assert np.mean(out['mesh_force'] == 0.0) > 0.01        # contact loss happened
    assert np.all(out['mesh_force'] >= 0.0)                # teeth cannot pull
    assert np.all(out['mesh_stiffness'][out['mesh_force'] == 0.0] == 0.0)
    ref, _ = _ref_accel(sim, x0, phase0, out['time_s'])
    err = _rel_rms_error(out['pinion_y_accel'], ref)
    assert err < 1e-3, err                                 # requirement: 1 %


def test_contact_loss_in_a_whole_revolution_against_dop853():
    """
    The load drop just before a revolution ends.

    The contact loss falls in the next, whole revolution, where the basis path must see
    it (its contact check) and hand the revolution to the piecewise integration.
    """
    sim = Simulator(RAW, channels=['pinion_y_accel', 'mesh_force'])
    sim.step(P - 5)
    sim.update({'load_torque_nm': 2.0})
    x0 = sim.state
    phase0 = float(sim._phase(sim.samples))
    out = sim.step(5 + P)
    whole = slice(5, None)
    assert np.mean(out['mesh_force'][whole] == 0.0) > 0.01   # loss in the whole revolution
    assert np.all(out['mesh_force'] >= 0.0)                  # teeth cannot pull
    ref, _ = _ref_accel(sim, x0, phase0, out['time_s'])
    err = _rel_rms_error(out['pinion_y_accel'][whole], ref[whole])
    assert err < 1e-3, err                                   # requirement: 1 %


def test_resonance_contact_loss_is_stepped():
    """
    Mesh frequency on the 4.9 kHz mode (9800 rpm): contact loss in the steady state.

    The tabulated orbit loses contact, so the model is stepped in time (integrating each
    revolution piecewise would not keep real time); its accuracy against DOP853 is
    checked in test_stepping.py.
    """
    sim = Simulator({'pinion_speed_rpm': 9800.0, **RAW}, ['pinion_y_accel', 'mesh_force'])
    assert sim.stepping and sim.model.plan.contact_loss, sim.model.plan.reason
    sim.step(2000)
    out = sim.step(626)                                    # two revolutions
    assert np.mean(out['mesh_force'] == 0.0) > 0.05
    assert np.all(out['mesh_force'] >= 0.0)                # teeth cannot pull


# -- physics checks at steady state ------------------------------------------------------
def test_healthy_spectrum_peaks_at_mesh_harmonics():
    revs = 4
    out = _run(RAW, [revs * P], ['pinion_y_accel', 'pinion_y_disp'])
    for c in ('pinion_y_accel', 'pinion_y_disp'):
        amp = _orders(out[c], revs)
        orders = np.arange(len(amp))
        # healthy: mesh harmonics only (orders 30 k), and their aliases: with the filter
        # off the samples are point values of a signal with content above Nyquist
        # (stiffness jumps), and 1536 - 30 k is a multiple of gcd(30, 1536) = 6
        others = amp[orders % 6 != 0]
        assert others.max() < 1e-6 * amp.max()
        top = np.argsort(amp[1:])[::-1][:5] + 1
        assert np.all(top % 30 == 0)                       # 1000 Hz and its harmonics
        assert amp[30] > 1e3 * others.max()                # 1000 Hz stands out


def test_mean_mesh_force_balances_the_load():
    """
    The mean mesh force balances the load in the periodic state.

    Gear: mean(N rb2 - M_gf) = Tg exactly in the periodic state (its angular
    acceleration averages to zero); friction's share M_gf is a fraction of a percent.
    """
    sim = Simulator(channels=['mesh_force'])
    out = sim.step(4 * P)
    dyn = sim.model.dyn
    terms = dyn.mesh_terms(dyn.omega * out['time_s'] + 1e-11)
    n = out['mesh_force']
    friction = float(np.mean(dyn.mu * n * terms[:, 3]))
    balance = float(np.mean(n * dyn.rb2)) - friction
    assert balance == pytest.approx(60.0, rel=2e-3)
    share = float(np.mean(n)) * dyn.rb2 / 60.0 - 1.0
    assert 0.0 < share < 0.02
    assert share == pytest.approx(friction / 60.0, rel=0.2)


def test_mean_transmission_error_matches_quasi_static_deflection():
    sim = Simulator(channels=['transmission_error', 'mesh_stiffness'])
    out = sim.step(4 * P)
    dyn = sim.model.dyn
    quasi = float(np.mean(60.0 / dyn.rb2 / out['mesh_stiffness']))
    assert float(np.mean(out['transmission_error'])) == pytest.approx(quasi, rel=0.03)


class _ConstantMesh:
    """A mesh of constant stiffness (one pair slot), for the energy test."""

    def __init__(self, pair, k):
        self.pair, self.k = pair, k

    def contacts(self, theta):
        theta = np.asarray(theta, dtype=float)
        step = self.pair.mesh_period_angle
        s0 = self.pair.s_start + self.pair.pinion.base_radius * np.mod(theta, step)
        s = np.stack([s0, s0 + self.pair.base_pitch], axis=-1)
        k = np.zeros(s.shape)
        k[..., 0] = self.k
        return s, k, k > 0


def test_free_vibration_conserves_energy():
    """
    A free vibration conserves its energy.

    No damping, friction or load, constant mesh stiffness: the energy of a free
    vibration (bearings, drive spring, mesh with k delta_+^2 / 2) stays constant, through
    contact loss and re-contact too (the teeth separate at zero load).
    """
    from gear_vib_sim.physics.geometry import GearPair
    values = {'load_torque_nm': 0.0, 'friction_coeff': 0.0, 'mesh_damping_ns_per_m': 0.0,
              'pinion_bearing_damping_ns_per_m': 0.0, 'gear_bearing_damping_ns_per_m': 0.0,
              **RAW}                      # point values of the state, not filtered ones
    mesh = _ConstantMesh(GearPair.from_params(values), 3e8)
    names = [c for c in CHANNELS if c.endswith(('_disp', '_vel'))] + [
        'pinion_angle', 'gear_angle', 'pinion_speed', 'gear_speed', 'mesh_force']
    sim = Simulator(values, names, mesh=mesh, drive_damping_ratio=0.0)
    x0 = np.zeros(12)
    x0[3], x0[11] = 1e-6, -0.05          # teeth apart, closing: impact, contact, separation
    sim.state = x0
    out = sim.step(3 * P)
    dyn = sim.model.dyn
    t = out['time_s']
    q = np.stack([out['pinion_x_disp'], out['pinion_y_disp'], out['gear_x_disp'],
                  out['gear_y_disp'], out['pinion_angle'] - dyn.omega * t,
                  out['gear_angle'] - dyn.omega * dyn.ratio * t], axis=1)
    qd = np.stack([out['pinion_x_vel'], out['pinion_y_vel'], out['gear_x_vel'],
                   out['gear_y_vel'], out['pinion_speed'] - dyn.omega,
                   out['gear_speed'] - dyn.omega * dyn.ratio], axis=1)
    x = np.concatenate([q, qd], axis=1)
    energy = dyn.energy(x, np.full((len(t), 4), 3e8))
    contact = out['mesh_force'] > 0
    assert np.sum(np.diff(contact.astype(int)) != 0) >= 2    # came into contact, separated
    assert np.max(np.abs(energy / energy[0] - 1)) < 1e-8


# -- crack series (paper Figs. 11-18) -------------------------------------------------------
def _crack(wc, q0, q2=0.0):
    return {'crack_length_m': wc, 'crack_depth_m': q0, 'crack_depth_end_m': q2,
            'crack_angle_deg': 60.0}


LENGTH_SERIES = [_crack(0.012, 1.2e-3), _crack(0.016, 1.2e-3), _crack(0.020, 1.2e-3),
                 _crack(0.020, 1.2e-3, 1.2e-3)]                       # 12, 16, 20, 21.2 mm
DEPTH_SERIES = [_crack(0.015, q * 1e-3) for q in (0.3, 0.6, 0.9, 1.2)]


@pytest.fixture(scope='module')
def healthy_run():
    return _run({}, [4 * P], ['pinion_y_disp', 'pinion_y_accel'])


@pytest.mark.parametrize('series', [LENGTH_SERIES, DEPTH_SERIES], ids=['length', 'depth'])
def test_crack_series(series, healthy_run):
    revs = 4
    noise = {'noise_disp_m': 2e-9, 'noise_accel_mps2': 5.0}
    healthy_noisy = _run(dict(noise, noise_seed=1), [revs * P], ['pinion_y_disp'])
    base = _orders(healthy_run['pinion_y_disp'], revs)
    rms, kurt, kurt_noisy, side, mesh_change = [], [], [], [], []
    for values in series:
        out = _run(values, [revs * P], ['pinion_y_disp', 'pinion_y_accel'])
        res = out['pinion_y_disp'] - healthy_run['pinion_y_disp']     # Method 2
        rms.append(_rms(res))
        kurt.append(_kurtosis(res))
        noisy = _run(dict(values, **noise, noise_seed=2), [revs * P], ['pinion_y_disp'])
        kurt_noisy.append(_kurtosis(noisy['pinion_y_disp'] - healthy_noisy['pinion_y_disp']))
        # impulses recur once per pinion revolution (0.03 s)
        peaks = [np.argmax(np.abs(r)) + i * P for i, r in enumerate(res.reshape(revs, P))]
        assert np.allclose(np.diff(peaks) / FS, 0.03, atol=2 / FS)
        amp = _orders(out['pinion_y_disp'], revs)
        side.append(amp[119] + amp[121])                   # 4000 Hz -/+ 33.3 Hz
        mesh_change.append(np.max(np.abs(amp[30:121:30] / base[30:121:30] - 1)))
    assert np.all(np.diff(rms) > 0)
    assert np.all(np.diff(side) > 0) and side[0] > 1e-6 * base[120]
    assert np.all(np.diff(kurt_noisy) > 0) and kurt_noisy[0] > 3.5
    assert max(mesh_change) < 0.03                          # mesh harmonics: a few percent
    assert np.all(np.array(kurt) > 10)                      # impulsive residual


def test_paper_crack_through_width_jumps():
    """Fig. 12: the RMS of the residual jumps once the crack runs through the width."""
    healthy = _run({}, [2 * P], ['pinion_y_disp'])['pinion_y_disp']
    r = [_rms(_run(v, [2 * P], ['pinion_y_disp'])['pinion_y_disp'] - healthy)
         for v in LENGTH_SERIES]
    step_along = (r[2] - r[0]) / 8.0                        # per mm from 12 to 20 mm
    assert r[3] - r[2] > 10 * step_along * 1.2              # 20 -> 21.2 mm: a jump


# -- model details --------------------------------------------------------------------------
def test_drive_torque_balances_load_and_friction():
    dyn = GearDynamics()
    model = PeriodicModel(dyn, ['pinion_angle'], FS)
    nominal = 60.0 * dyn.ratio                               # 72 N m without friction
    assert nominal < model.drive_torque < 1.03 * nominal
    assert model.floquet_max < 1.0
    frictionless = PeriodicModel(GearDynamics({'friction_coeff': 0.0}), ['pinion_angle'], FS)
    assert frictionless.drive_torque == pytest.approx(nominal, rel=1e-6)
