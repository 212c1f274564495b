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
The continuous-time anti-alias filter of the sensor outputs (anti_alias_cutoff_hz).

The filter is an ideal zero-phase brick-wall at the cutoff acting on the periodic orbit
before sampling: shaft orders m with m f_shaft <= cutoff pass unchanged, the rest are
removed.  The independent reference is solve_ivp (DOP853, rtol 1e-10) on the same
equations: its states at Gauss-Legendre points between the discontinuities give the line
spectrum of the continuous signal by quadrature, which is then truncated at the cutoff and
evaluated at the sample phases.
"""
import math

from gear_vib_sim.physics.params import ParameterError, SPECS
from gear_vib_sim.physics.reference import solve_reference
from gear_vib_sim.physics.simulator import Simulator
from gear_vib_sim.physics.validation import check_consistency
import numpy as np
import pytest

FS = 51200.0
P = 1536                     # samples per pinion revolution at 2000 rpm and 51.2 kHz
M = 614                      # 614 x 33.33 Hz <= 20480 Hz < 615 x 33.33 Hz
LARGEST = {'crack_length_m': 0.02, 'crack_depth_m': 1.2e-3, 'crack_depth_end_m': 1.2e-3,
           'crack_angle_deg': 60.0}
OFF = {'anti_alias_cutoff_hz': 0.0}
CH = ['pinion_y_accel', 'pinion_y_disp']


def _lines(x, revs):
    """Complex line c_m (one-sided amplitude 2 |c_m|) per shaft order of the TSA."""
    tsa = np.asarray(x).reshape(revs, -1).mean(axis=0)
    return np.fft.rfft(tsa) / tsa.size


def _run(values, n, channels=CH):
    return Simulator(values, channels).step(n)


@pytest.fixture(scope='module')
def healthy():
    return _run({}, 4 * P), _run(OFF, 4 * P)


@pytest.fixture(scope='module')
def reference():
    """
    Return the lines c_0..c_M of the continuous signal over one revolution.

    Lines c_0..c_M of the continuous pinion y acceleration and displacement over one
    revolution of the periodic orbit, from DOP853 by Gauss-Legendre quadrature (96 points
    on each stretch between two discontinuities, where the solution is smooth).
    """
    sim = Simulator({}, CH)
    dyn = sim.model.dyn
    disc = np.unique(np.concatenate([dyn.discontinuities(), [0.0, 2 * math.pi]]))
    x, w = np.polynomial.legendre.leggauss(96)
    a, b = disc[:-1, None], disc[1:, None]
    phase = (a + (x + 1) / 2 * (b - a)).ravel()
    weight = (w / 2 * (b - a)).ravel()
    states, _ = solve_reference(dyn, sim.state, 0.0, phase / dyn.omega)
    acc = np.array([dyn.rhs(p, s)[7] for p, s in zip(phase, states)])
    y = np.stack([acc, states[:, 1]])
    c = (y * weight) @ np.exp(-1j * np.outer(phase, np.arange(M + 1))) / (2 * math.pi)
    return sim, c


def _series(c, theta):
    """Real signal sum_{|m| <= M} c_m exp(i m theta)."""
    m = np.arange(1, c.shape[-1])
    return (c[..., :1] + 2 * (c[..., 1:] @ np.exp(1j * np.outer(m, theta)))).real


# -- the parameter --------------------------------------------------------------------------
def test_parameter_contract():
    spec = SPECS['anti_alias_cutoff_hz']
    assert spec.default == 0.4 * FS and spec.unit == 'Hz'
    assert (spec.low, spec.high) == (0.0, 1e6)
    assert Simulator(channels=['pinion_y_accel']).model.orders_max == M


@pytest.mark.parametrize('cutoff', [25600.0, 30000.0])
def test_cutoff_at_or_above_nyquist_is_rejected(cutoff):
    with pytest.raises(ParameterError) as err:
        Simulator({'anti_alias_cutoff_hz': cutoff}, ['pinion_y_accel'])
    assert err.value.name == 'anti_alias_cutoff_hz' and 'Nyquist' in err.value.reason
    sim = Simulator(channels=['pinion_y_accel'])
    first = sim.step(100)
    with pytest.raises(ParameterError) as err:
        sim.prepare({'anti_alias_cutoff_hz': cutoff})
    assert err.value.name == 'anti_alias_cutoff_hz'
    values = dict(sim.params, anti_alias_cutoff_hz=cutoff)
    with pytest.raises(ParameterError) as err:
        check_consistency(values)                          # the node's validation path
    assert err.value.name == 'anti_alias_cutoff_hz'
    assert sim.params['anti_alias_cutoff_hz'] == 0.4 * FS  # nothing changed
    again = Simulator(channels=['pinion_y_accel'])
    assert np.array_equal(again.step(100)['pinion_y_accel'], first['pinion_y_accel'])
    check_consistency(dict(values, anti_alias_cutoff_hz=25599.0))
    check_consistency(dict(values, anti_alias_cutoff_hz=0.0))


# -- the periodic steady state at 1536 samples per revolution ------------------------------
def test_healthy_tsa_has_no_line_between_mesh_harmonics(healthy):
    """
    Healthy: no line between the mesh harmonics above the numerical floor.

    Healthy: the orbit is periodic in the mesh period, so every line off the mesh
    harmonics (orders 30 k) is numerical.  The floor is set by the piecewise-cubic
    representation of the orbit on a grid that is not symmetric from tooth to tooth (5e-7
    of the largest line at most, measured); unfiltered, the aliases of orders above Nyquist
    put 1 % of it on orders 24 and 36.
    """
    on, off = healthy
    for c in CH:
        amp = 2 * np.abs(_lines(on[c], 4))
        amp_off = 2 * np.abs(_lines(off[c], 4))
        orders = np.arange(len(amp))
        top = amp[1:].max()
        between = (orders % 30 != 0)
        assert amp[between].max() < 1e-6 * top, c
        assert max(amp[24], amp[36]) < 2e-7 * top, c
        assert amp[M + 1:].max() < 1e-12 * top, c          # nothing above the cutoff
        if c == 'pinion_y_accel':                           # the filter is what removes it
            assert min(amp_off[24], amp_off[36]) > 5e-3 * top


def test_lines_below_cutoff_are_the_continuous_signal_s(reference, healthy):
    """
    The filtered TSA's lines up to the cutoff equal the continuous signal's.

    The filtered TSA's lines up to the cutoff equal the continuous signal's (DOP853)
    and the filtered samples equal its truncated series.  Tolerances: the measured errors
    (acceleration, displacement: 4.2e-5 and 3.8e-6 of the largest line, both at the
    mesh harmonics near the cutoff (orders 600, 540); 4.3e-5 and 6.7e-6 of the RMS in the
    time domain) times 2.4 or less.  They are the limit of the orbit's piecewise-cubic
    representation (12 grid steps per period of the highest mode).  The
    unfiltered samples' mesh lines are far off (order 30 of the acceleration: 25.8 against
    1.85 m/s^2), because the aliases of mesh harmonics 255 and 257 (5 x 1536 = 30 x 256)
    land on it.
    """
    _, c = reference
    on, off = healthy
    theta = 2 * math.pi * np.arange(P) / P
    expect = _series(c, theta)
    for i, (ch, tol_line, tol_rms) in enumerate([('pinion_y_accel', 1e-4, 1e-4),
                                                 ('pinion_y_disp', 1e-5, 1.5e-5)]):
        lines = _lines(on[ch], 4)[:M + 1]
        top = np.abs(c[i, 1:]).max()
        assert np.abs(lines - c[i]).max() < tol_line * top, ch
        mesh = np.arange(30, M + 1, 30)
        assert np.allclose(np.abs(lines[mesh]), np.abs(c[i, mesh]), rtol=0,
                           atol=tol_line * top), ch
        x = on[ch][:P]
        err = np.sqrt(np.mean((x - expect[i]) ** 2)) / np.std(expect[i])
        assert err < tol_rms, (ch, err)
        if ch == 'pinion_y_accel':
            raw = _lines(off[ch], 4)
            assert abs(abs(raw[30]) / abs(c[i, 30]) - 1) > 1.0     # aliased, 14x too large


def test_crack_sidebands_remain(healthy):
    """
    The largest crack's sidebands around the 4th harmonic (orders 119, 121) pass the filter.

    In the displacement (hardly aliased) they match the unfiltered ones, in both channels
    they stand far above the healthy floor.
    """
    on_h, _ = healthy
    cracked = _run(LARGEST, 4 * P)
    cracked_off = _run(dict(LARGEST, **OFF), 4 * P)
    for ch in CH:
        a = 2 * np.abs(_lines(cracked[ch], 4))
        h = 2 * np.abs(_lines(on_h[ch], 4))
        assert min(a[119], a[121]) > 1e3 * max(h[119], h[121]), ch
        assert min(a[119], a[121]) > 1e-3 * a[120], ch
    a = 2 * np.abs(_lines(cracked['pinion_y_disp'], 4))
    b = 2 * np.abs(_lines(cracked_off['pinion_y_disp'], 4))
    assert np.allclose(a[[119, 121]], b[[119, 121]], rtol=1e-3)


# -- other paths ---------------------------------------------------------------------------
def test_non_integer_samples_per_revolution():
    """
    2137 rpm: the band-limited table equals the truncated series at the samples.

    2137 rpm: the filtered orbit is evaluated from a band-limited table (quintic
    Hermite, 8192 cells); it must equal the truncated series at the sample phases
    (measured: 1.6e-8 and 4.5e-9 of the peak for acceleration and displacement).
    """
    sim = Simulator({'pinion_speed_rpm': 2137.0}, CH + ['mesh_force'])
    model = sim.model
    assert model.samples_per_rev is None and model.filtering
    n = 3000
    out = sim.step(n)
    theta = np.mod(model.dyn.omega * np.arange(n) / FS, 2 * math.pi)
    expect = _series(model.spectrum, theta)
    for i, ch in enumerate(CH):
        peak = np.abs(expect[i] - expect[i].mean()).max()
        assert np.abs(out[ch] - expect[i]).max() < 4e-8 * peak, ch
    raw = Simulator({'pinion_speed_rpm': 2137.0, **OFF}, ['mesh_force']).step(n)
    assert np.array_equal(out['mesh_force'], raw['mesh_force'])      # not a sensor channel


def test_only_sensor_channels_are_filtered_and_noise_comes_after():
    names = ['pinion_y_accel', 'pinion_y_vel', 'gear_x_disp', 'mesh_force',
             'mesh_stiffness', 'transmission_error', 'pinion_angle', 'pinion_speed']
    on, off = _run({}, 2 * P, names), _run(OFF, 2 * P, names)
    for ch in names:
        same = np.array_equal(on[ch], off[ch])
        assert same == (not ch.endswith(('_accel', '_vel', '_disp'))), ch
    noise = {'noise_accel_mps2': 3.0, 'noise_disp_m': 1e-8, 'noise_seed': 4}
    noisy_on = _run(noise, 2 * P, names)
    noisy_off = _run(dict(noise, **OFF), 2 * P, names)
    for ch in ('pinion_y_accel', 'gear_x_disp'):
        # the same white noise, unfiltered, on top of the filtered signal
        assert np.allclose(noisy_on[ch] - on[ch], noisy_off[ch] - off[ch], rtol=0,
                           atol=1e-9 * np.abs(noisy_on[ch] - on[ch]).max())


def test_cutoff_can_be_changed_at_run_time():
    sim = Simulator(channels=CH)
    sim.step(1000)
    sim.update({'anti_alias_cutoff_hz': 10000.0})
    assert sim.model.orders_max == 300
    sim.step(2 * P)                                     # the rest of the revolution
    out = sim.step(4 * P)
    amp = 2 * np.abs(_lines(out['pinion_y_accel'], 4))
    assert amp[301:].max() < 1e-9 * amp.max()
    assert amp[300] > 1.0


def test_transient_then_filtered_steady_state():
    """
    After a load step the state (the physics) does not depend on the filter.

    The transient (the deviation from the new orbit, about 1.1 s) is unfiltered, then the
    output is the filtered periodic orbit of the new operating point again.
    """
    on, off = Simulator(channels=CH), Simulator(OFF, channels=CH)
    for sim in (on, off):
        sim.step(1000)
        sim.update({'load_torque_nm': 30.0})
        sim.step(P)
    assert np.array_equal(on.state, off.state)
    while on._e is not None or on._block is not None:
        on.step(1024)
    on.step(P - on.samples % P)                        # to a revolution boundary
    out = on.step(4 * P)
    for ch in CH:
        amp = 2 * np.abs(_lines(out[ch], 4))
        orders = np.arange(len(amp))
        assert amp[orders % 30 != 0].max() < 1e-6 * amp[1:].max(), ch
        assert amp[M + 1:].max() < 1e-12 * amp[1:].max(), ch
