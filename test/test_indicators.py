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
Tests of gear_vib_sim.signal_processing.indicators against analytic truths.

No values copied from the code.  Reference values: moments of a sine and of Gaussian noise,
exact spectral lines built into the test signals, the 1/sqrt(M) law of averaging, and
independent batch formulas (numpy, scipy.stats) for the streaming moments.  Tolerances on
random data are stated in sigmas of the estimator, from its known asymptotic variance.
"""
import math
import warnings

from gear_vib_sim.signal_processing import indicators as ind
import numpy as np
import pytest
from scipy import stats

FS = 51200.0
SHAFT_HZ = 2000.0 / 60.0
Z = 30


def sine(n_per_period: int, periods: int, amp: float = 1.0, phase: float = 0.0,
         offset: float = 0.0) -> np.ndarray:
    j = np.arange(n_per_period * periods)
    return offset + amp * np.cos(2 * np.pi * j / n_per_period + phase)


# -- RMS, kurtosis, crest factor -------------------------------------------------------
def test_rms_of_sine_is_amplitude_over_sqrt2_about_the_mean():
    x = sine(40, 7, amp=2.5, phase=0.3, offset=3.0)
    assert ind.rms(x) == pytest.approx(2.5 / math.sqrt(2), rel=1e-12)


def test_kurtosis_of_sine_is_1_5():
    assert ind.kurtosis(sine(40, 9, amp=0.7, phase=1.1, offset=-2.0)) == pytest.approx(
        1.5, rel=1e-12)


@pytest.mark.parametrize('seed', [1, 2, 3])
def test_kurtosis_of_gaussian_noise_is_3(seed):
    n = 400_000
    x = np.random.default_rng(seed).normal(5.0, 2.0, n)
    # the sample kurtosis has standard deviation sqrt(24 / n) for Gaussian data: 5 sigma
    assert ind.kurtosis(x) == pytest.approx(3.0, abs=5 * math.sqrt(24 / n))


def test_crest_factor_of_sine_is_sqrt2():
    x = sine(64, 5, amp=3.0)   # 64 samples per period: the peak is sampled
    assert ind.crest_factor(x) == pytest.approx(math.sqrt(2), rel=1e-12)
    # with an offset the literal max|x| / RMS grows; the centred form does not
    y = x + 10.0
    assert ind.crest_factor(y) == pytest.approx(13.0 / (3.0 / math.sqrt(2)), rel=1e-12)
    assert ind.crest_factor(y, centre=True) == pytest.approx(math.sqrt(2), rel=1e-12)


def test_zero_variance_gives_nan_without_division_warnings():
    x = np.full(1000, 1e6 + 0.1)
    with warnings.catch_warnings():
        warnings.simplefilter('error')
        assert ind.rms(x) == 0.0
        for f in (ind.kurtosis, ind.crest_factor, ind.m6a, ind.m8a, ind.fm4):
            assert math.isnan(f(x))
        m = ind.Moments.of(x)
        assert math.isnan(m.kurtosis) and math.isnan(m.skewness)
        assert math.isnan(ind.NA4History().update(x - x))


def test_empty_or_2d_input_rejected():
    with pytest.raises(ValueError):
        ind.rms([])
    with pytest.raises(ValueError):
        ind.kurtosis(np.zeros((3, 3)))


# -- M6A, M8A --------------------------------------------------------------------------
def test_m6a_m8a_of_ideal_gaussian_sample():
    # a deterministic "perfectly Gaussian" sample: the normal quantiles; only the tails
    # beyond +/- 4.6 sigma are missing, which lowers E[x^8] by less than 1 %
    n = 200_000
    x = stats.norm.ppf((np.arange(n) + 0.5) / n)
    assert ind.kurtosis(x) == pytest.approx(3.0, rel=1e-3)
    assert ind.m6a(x) == pytest.approx(15.0, rel=3e-3)
    assert ind.m8a(x) == pytest.approx(105.0, rel=1e-2)


def test_m6a_m8a_of_random_gaussian_noise():
    n = 1_000_000
    x = np.random.default_rng(7).normal(0.0, 3.0, n)
    # 4 sigma of the numerator alone: Var(z^6) = 10395 - 15^2, Var(z^8) = 2027025 - 105^2
    assert ind.m6a(x) == pytest.approx(15.0, abs=4 * math.sqrt((10395 - 225) / n))
    assert ind.m8a(x) == pytest.approx(105.0, abs=4 * math.sqrt((2027025 - 11025) / n))


def test_m8a_uses_n_cubed_and_is_scale_free():
    rng = np.random.default_rng(3)
    d = rng.standard_t(5, 4096)
    d = d - d.mean()
    n = d.size
    by_formula = n ** 3 * np.sum(d ** 8) / np.sum(d ** 2) ** 4
    m6_formula = n ** 2 * np.sum(d ** 6) / np.sum(d ** 2) ** 3
    assert ind.m8a(d) == pytest.approx(by_formula, rel=1e-10)
    assert ind.m6a(d) == pytest.approx(m6_formula, rel=1e-10)
    assert ind.m8a(1e-6 * d) == pytest.approx(by_formula, rel=1e-10)


# -- spectral lines (time domain) ------------------------------------------------------
def test_line_amplitude_of_sine_at_non_bin_frequency_within_0p1_percent():
    n = 15360                       # 10 revolutions at 2000 rpm; bin = 3.333 Hz
    t = np.arange(n) / FS
    rng = np.random.default_rng(11)
    freqs = np.array([1234.567, 1000.0 + 0.37 * FS / n, 4011.1, 17.3 * FS / n])
    amps = np.array([1.7, 0.02, 0.5, 3.0])
    phases = rng.uniform(-np.pi, np.pi, freqs.size)
    for f, a, p in zip(freqs, amps, phases):
        x = a * np.cos(2 * np.pi * f * t + p)
        la = ind.LineAmplitudes([f], FS, n)
        assert la.amplitudes(x)[0] == pytest.approx(a, rel=1e-3)
        c = la.complex_amplitudes(x)[0]
        assert abs(np.angle(c * np.exp(-1j * p))) < 1e-3


def test_line_amplitudes_of_mesh_and_sidebands_of_a_non_synchronous_block():
    n = 15360
    t = np.arange(n) / FS
    shaft = SHAFT_HZ * 1.00123     # speed slightly off: nothing lands on a bin
    table = ind.sideband_frequencies(Z * shaft, shaft, [1, 4], 3)
    amps = np.array([[0.01, 0.03, 0.1, 1.0, 0.1, 0.05, 0.02],
                     [0.02, 0.04, 0.08, 0.5, 0.06, 0.03, 0.01]])
    rng = np.random.default_rng(5)
    x = np.zeros(n)
    for f, a in zip(table.ravel(), amps.ravel()):
        x += a * np.cos(2 * np.pi * f * t + rng.uniform(0, 2 * np.pi))
    got = ind.LineAmplitudes(table, FS, n).amplitudes(x)
    assert got.shape == table.shape
    np.testing.assert_allclose(got, amps, rtol=1e-3)
    # batch of blocks: rows give the same as one block each
    two = ind.LineAmplitudes(table, FS, n).amplitudes(np.vstack((x, 2 * x)))
    np.testing.assert_allclose(two[1], 2 * two[0], rtol=1e-12)


def test_flat_top_tolerates_half_a_bin_of_frequency_error_and_hann_does_not():
    n = 8192
    t = np.arange(n) / FS
    f_true = 2345.678
    x = 1.0 * np.cos(2 * np.pi * f_true * t + 0.4)
    f_eval = f_true + 0.5 * FS / n
    assert ind.line_amplitudes(x, FS, [f_eval])[0] == pytest.approx(1.0, rel=1e-3)
    # Hann's scalloping at half a bin is 1.4 dB (15 %): this test could fail
    assert ind.line_amplitudes(x, FS, [f_eval], 'hann')[0] < 0.9


def test_sideband_frequency_table():
    table = ind.sideband_frequencies(1000.0, 33.25, [1, 3], 2)
    expected = [[1000 - 66.5, 1000 - 33.25, 1000, 1033.25, 1066.5],
                [3000 - 66.5, 3000 - 33.25, 3000, 3033.25, 3066.5]]
    np.testing.assert_allclose(table, expected, rtol=1e-15)
    np.testing.assert_array_equal(ind.sideband_orders(30, [2], 1), [[59, 60, 61]])


# -- TSA -------------------------------------------------------------------------------
ORDERS = {1: (0.3, 0.2), 3: (0.1, -1.0), 30: (1.0, 0.5), 60: (0.4, 2.0), 61: (0.05, 0.1)}


def shaft_locked(theta: np.ndarray) -> np.ndarray:
    return sum(a * np.cos(m * theta + p) for m, (a, p) in ORDERS.items())


def varying_angle(n: int, theta0: float = 0.0) -> np.ndarray:
    """Pinion angle with a 4.5 % speed ripple at 5 Hz (non-synchronous sampling)."""
    t = np.arange(n) / FS
    return theta0 + 2 * np.pi * SHAFT_HZ * t + 0.3 * np.sin(2 * np.pi * 5.0 * t)


def test_tsa_recovers_shaft_orders_as_fft_bins():
    n = int(12.5 * FS / SHAFT_HZ)
    theta = varying_angle(n, theta0=0.7)
    tsa = ind.tsa_from_angle(shaft_locked(theta), theta, points_per_rev=1024, angle='shaft')
    assert tsa.points_per_rev == 1024 and tsa.first_rev == 1 and tsa.n_revs >= 10
    amp = ind.order_amplitudes(tsa.signal)
    spec = np.fft.rfft(tsa.signal)
    for m, (a, p) in ORDERS.items():
        assert amp[m] == pytest.approx(a, rel=2e-4)
        assert abs(np.angle(spec[m] * np.exp(-1j * p))) < 1e-3
    others = np.delete(amp, list(ORDERS))
    assert others.max() < 1e-4
    # the TSA is the shaft-locked signal at angles 2 pi j / P
    theta_j = 2 * np.pi * np.arange(1024) / 1024
    np.testing.assert_allclose(tsa.signal, shaft_locked(theta_j), atol=2e-4)


def test_tsa_noise_falls_as_one_over_sqrt_m():
    sigma = 1.0
    errors = {}
    for m_revs in (4, 16, 64, 256):
        n = int(math.ceil((m_revs + 1.5) * FS / SHAFT_HZ))
        theta = varying_angle(n)
        rng = np.random.default_rng(100 + m_revs)
        x = shaft_locked(theta) + rng.normal(0.0, sigma, n)
        tsa = ind.tsa_from_angle(x, theta, points_per_rev=2048, angle='shaft')
        assert tsa.n_revs == m_revs
        truth = shaft_locked(2 * np.pi * np.arange(2048) / 2048)
        errors[m_revs] = ind.rms(tsa.signal - truth)
    scaled = [e * math.sqrt(m) for m, e in errors.items()]
    # error * sqrt(M) is constant (within the ~5 % scatter of an RMS over 2048 points)
    assert max(scaled) / min(scaled) < 1.25
    assert errors[4] / errors[256] == pytest.approx(8.0, rel=0.15)
    # and of the order of sigma (interpolated white noise keeps most of its variance)
    assert 0.5 * sigma < scaled[0] < 1.05 * sigma


def test_tsa_from_pulses_matches_tsa_from_angle_at_constant_speed():
    spr = FS / SHAFT_HZ                  # 1536 samples per revolution
    n = int(11 * spr)
    offset = 123.4                       # first pulse between samples
    theta = 2 * np.pi * (np.arange(n) - offset) / spr
    x = shaft_locked(theta)
    pulses = offset + spr * np.arange(11)
    pulses = pulses[pulses < n]
    a = ind.tsa_from_pulses(x, pulses, points_per_rev=512)
    revs, first = ind.resample_revolutions(x, theta, points_per_rev=512)
    # revolutions between pulses, with a pulse before and after each
    assert a.first_rev == 1 and a.n_revs == pulses.size - 3
    b = revs[a.first_rev - first:a.first_rev - first + a.n_revs].mean(axis=0)
    np.testing.assert_allclose(a.signal, b, atol=1e-9)
    c = ind.tsa_from_pulses(x, pulses, points_per_rev=512, method='cubic')
    assert c.n_revs == pulses.size - 1
    np.testing.assert_allclose(ind.angle_from_pulses(pulses, n), theta, atol=1e-9)


def test_tsa_rejects_bad_angles():
    x = np.zeros(5000)
    with pytest.raises(ValueError, match='increasing'):
        ind.tsa_from_angle(x, -np.linspace(0, 20, 5000))
    with pytest.raises(ValueError, match='no complete revolution'):
        ind.tsa_from_angle(x, np.linspace(0.1, 6.0, 5000))


def test_rolling_tsa_streams_like_the_batch_tsa():
    n = int(14.2 * FS / SHAFT_HZ)
    theta = varying_angle(n, theta0=0.2)
    x = shaft_locked(theta) + np.random.default_rng(4).normal(0, 0.3, n)
    revs, first = ind.resample_revolutions(x, theta, 2048)
    roll = ind.RollingTSA(points_per_rev=2048, n_revs=5)
    done = 0
    for i in range(0, n, 1024):
        done += roll.push(x[i:i + 1024], theta[i:i + 1024])
    assert roll.full and roll.n_stored == 5 and done == roll.total_revs
    tsa = roll.tsa()
    stored = roll.revolutions()
    k = tsa.first_rev - first
    np.testing.assert_allclose(stored, revs[k:k + 5], atol=1e-7)
    np.testing.assert_allclose(tsa.signal, revs[k:k + 5].mean(axis=0), atol=1e-7)


# -- regular / residual / difference and the indicators --------------------------------
P = 1920     # 64 points per mesh period: the mesh peaks are sampled


def order_wave(order: int, amp: float, phase: float = 0.0) -> np.ndarray:
    return amp * np.cos(2 * np.pi * order * np.arange(P) / P + phase)


def test_streaming_resampler_is_the_cubic_spline_with_margins(monkeypatch):
    """
    The streaming resampler is the cubic spline with margins.

    With samples beyond both ends of the wanted angles (a stream), the resampler is
    the time-grid spline (scipy.ndimage); at constant speed it must be the interpolating
    cubic spline in angle (CubicSpline) to 1e-8, and under a speed ramp it must be at
    least as close as CubicSpline to the true signal.
    """
    from scipy.interpolate import CubicSpline
    rng = np.random.default_rng(3)
    fs, n, spr = 51200.0, 12 * 1536, 1536
    x = rng.standard_normal(n)
    a = 2 * math.pi * np.arange(n) / spr + 0.3

    def no_spline(*_args, **_kw):
        raise AssertionError('the streaming path must not fall back to CubicSpline')
    with monkeypatch.context() as m:                 # the fast path, not the fallback
        m.setattr(ind, 'CubicSpline', no_spline)
        got = ind._resample(x, a, 1, 10, 2048, 'cubic', pad=16, angle='shaft')
    theta = (2 * math.pi * np.arange(1, 10)[:, None]
             + 2 * math.pi * np.arange(2048) / 2048).ravel()
    want = CubicSpline(a, x)(theta).reshape(9, 2048)
    assert np.max(np.abs(got - want)) < 1e-8 * np.max(np.abs(want))
    # speed ramp 2000 -> 2200 rpm: a 3 kHz tone in time, angle known exactly
    t = np.arange(n) / fs
    w0, dw = 2000 * math.pi / 30, 200 * math.pi / 30 / t[-1]
    a = w0 * t + 0.5 * dw * t * t
    sig = np.sin(2 * math.pi * 3000.0 * t)
    r_end = int(a[-17] // (2 * math.pi))
    with monkeypatch.context() as m:
        m.setattr(ind, 'CubicSpline', no_spline)
        got = ind._resample(sig, a, 1, r_end, 2048, 'cubic', pad=16, angle='shaft')
    theta = (2 * math.pi * np.arange(1, r_end)[:, None]
             + 2 * math.pi * np.arange(2048) / 2048).ravel()
    t_true = (-w0 + np.sqrt(w0 * w0 + 2 * dw * theta)) / dw
    truth = np.sin(2 * math.pi * 3000.0 * t_true).reshape(got.shape)
    spline = CubicSpline(a, sig)(theta).reshape(got.shape)
    err, err_spline = np.max(np.abs(got - truth)), np.max(np.abs(spline - truth))
    assert err < 1e-3 and err <= 1.05 * err_spline, (err, err_spline)


def test_decomposition_sorts_the_orders():
    regular = 0.5 + order_wave(1, 0.2) + order_wave(2, 0.1, 1.0) + order_wave(Z, 1.0) + \
        order_wave(2 * Z, 0.5, 0.3) + order_wave(3 * Z, 0.2)
    first_sb = order_wave(Z - 1, 0.05) + order_wave(Z + 1, 0.04, 2.0) + \
        order_wave(2 * Z + 1, 0.03)
    rest = order_wave(Z + 2, 0.02) + order_wave(7, 0.01, 0.5) + order_wave(45, 0.015)
    parts = ind.decompose_tsa(regular + first_sb + rest, Z, n_shaft_orders=2)
    np.testing.assert_allclose(parts.regular, regular, atol=1e-12)
    np.testing.assert_allclose(parts.residual, first_sb + rest, atol=1e-12)
    np.testing.assert_allclose(parts.difference, rest, atol=1e-12)
    # with no shaft orders in the regular signal, orders 1 and 2 stay in the residual
    p0 = ind.decompose_tsa(regular + first_sb + rest, Z, n_shaft_orders=0)
    np.testing.assert_allclose(p0.residual, first_sb + rest + order_wave(1, 0.2) +
                               order_wave(2, 0.1, 1.0), atol=1e-12)


def test_fm0_of_pure_mesh_sine_is_2():
    assert ind.fm0(order_wave(Z, 1.3, 0.0), Z) == pytest.approx(2.0, rel=1e-12)
    # two harmonics in phase: peak 1.5 at theta = 0, trough from the sampled waveform
    two = order_wave(Z, 1.0) + order_wave(2 * Z, 0.5)
    lo = min(np.cos(u) + 0.5 * np.cos(2 * u) for u in 2 * np.pi * Z * np.arange(P) / P)
    assert ind.fm0(two, Z) == pytest.approx((1.5 - lo) / 1.5, rel=1e-12)


def test_energy_ratio_of_two_sines():
    parts = ind.decompose_tsa(order_wave(Z, 2.0) + order_wave(7, 0.3, 1.0), Z)
    assert ind.energy_ratio(parts.difference, parts.regular) == pytest.approx(0.15, rel=1e-12)


def test_sideband_amplitudes_and_ser_from_exact_bins():
    sbs = {1: (0.1, 0.08), 2: (0.05, 0.06), 3: (0.02, 0.01), 6: (0.01, 0.02), 7: (0.5, 0.5)}
    x = order_wave(Z, 2.0) + order_wave(2 * Z, 1.0)
    for k, (lo, hi) in sbs.items():
        x = x + order_wave(Z - k, lo, 0.3 * k) + order_wave(Z + k, hi, -0.2 * k)
    amp = ind.order_amplitudes(x)
    table = ind.sideband_amplitudes(amp, Z, [1, 2], 3)
    np.testing.assert_allclose(table[0], [0.02, 0.05, 0.1, 2.0, 0.08, 0.06, 0.01], atol=1e-12)
    np.testing.assert_allclose(table[1], [0, 0, 0, 1.0, 0, 0, 0], atol=1e-12)
    # SER: k = 1..6 both sides (k = 7 excluded) over A(fm)
    expected = sum(lo + hi for k, (lo, hi) in sbs.items() if k <= 6) / 2.0
    assert ind.tsa_sideband_energy_ratio(amp, Z) == pytest.approx(expected, rel=1e-12)
    assert math.isnan(ind.sideband_energy_ratio([1.0, 0.0, 1.0], 1))


def test_time_domain_ser_matches_the_built_in_sidebands():
    n = 15360
    t = np.arange(n) / FS
    x = 1.0 * np.cos(2 * np.pi * Z * SHAFT_HZ * t)
    side = 0.0
    for k in range(1, 7):
        for s in (-1, 1):
            x += 0.01 * k * np.cos(2 * np.pi * (Z + s * k) * SHAFT_HZ * t + k)
            side += 0.01 * k
    row = ind.LineAmplitudes(ind.sideband_frequencies(Z * SHAFT_HZ, SHAFT_HZ, [1], 6)[0],
                             FS, n).amplitudes(x)
    assert ind.sideband_energy_ratio(row) == pytest.approx(side, rel=1e-3)


def once_per_rev_impulse(theta: np.ndarray, height: float = 0.5) -> np.ndarray:
    """Return a Gaussian pulse (sigma 50 us: broadband up to ~4 kHz) at pinion angle 1 rad."""
    lag = np.mod(theta - 1.0 + np.pi, 2 * np.pi) - np.pi      # angle from the hit, +/- pi
    return height * np.exp(-0.5 * (lag / (2 * np.pi * SHAFT_HZ * 50e-6)) ** 2)


def gear_tsa(impulse: bool, seed: int, n_revs: int = 10) -> ind.TSA:
    """Mesh harmonics of a 30-tooth pinion + noise (+ an impulse once per revolution)."""
    spr = FS / SHAFT_HZ
    n = int((n_revs + 0.2) * spr)
    t = np.arange(n) / FS
    theta = 2 * np.pi * SHAFT_HZ * t
    x = sum(a * np.cos(h * Z * theta + h) for h, a in ((1, 1.0), (2, 0.5), (3, 0.3), (4, 0.2)))
    x = x + np.random.default_rng(seed).normal(0.0, 0.02, n)
    if impulse:
        x = x + once_per_rev_impulse(theta)
    return ind.tsa_from_angle(x, theta, points_per_rev=2048)


def test_impulse_once_per_rev_raises_sidebands_fm4_na4_ser():
    healthy = gear_tsa(False, seed=1)
    cracked = gear_tsa(True, seed=1)
    ph = ind.decompose_tsa(healthy.signal, Z)
    pc = ind.decompose_tsa(cracked.signal, Z)
    # healthy difference signal is Gaussian noise: FM4 ~ 3 (sd sqrt(24/2048) = 0.11)
    assert ind.fm4(ph.difference) == pytest.approx(3.0, abs=0.5)
    assert ind.fm4(pc.difference) > 2 * ind.fm4(ph.difference)
    assert ind.m6a(pc.difference) > 3 * ind.m6a(ph.difference)
    assert ind.m8a(pc.difference) > 5 * ind.m8a(ph.difference)
    sb_h = ind.sideband_amplitudes(ph.amplitudes, Z, [1, 2, 3, 4], 6)
    sb_c = ind.sideband_amplitudes(pc.amplitudes, Z, [1, 2, 3, 4], 6)
    side = np.r_[0:6, 7:13]
    assert np.all(sb_c[:, side].sum(axis=1) > 3 * sb_h[:, side].sum(axis=1))
    assert ind.tsa_sideband_energy_ratio(pc.amplitudes, Z, 4) > 3 * \
        ind.tsa_sideband_energy_ratio(ph.amplitudes, Z, 4)
    assert ind.energy_ratio(pc.difference, pc.regular) > 2 * \
        ind.energy_ratio(ph.difference, ph.regular)
    # NA4: a run of healthy records, then one more healthy or one with the impulse
    hist = ind.NA4History()
    for seed in range(10, 15):
        hist.update(ind.decompose_tsa(gear_tsa(False, seed).signal, Z).residual)
    na4_healthy = hist.peek(ph.residual)
    na4_cracked = hist.peek(pc.residual)
    assert na4_healthy == pytest.approx(3.0, abs=0.6)
    assert na4_cracked > 3 * na4_healthy


def test_na4_history_uses_the_mean_of_all_residual_variances():
    u = np.tile([1.0, -1.0], 512)        # zero mean, m2 = m4 = 1
    scales = [1.0, 1.0, 2.0, 1.0, 3.0]
    hist = ind.NA4History()
    for j, s in enumerate(scales, start=1):
        mean_var = np.mean(np.square(scales[:j]))
        assert hist.peek(s * u) == pytest.approx(s ** 4 / mean_var ** 2, rel=1e-12)
        assert hist.n_records == j - 1
        assert hist.update(s * u) == pytest.approx(s ** 4 / mean_var ** 2, rel=1e-12)
    assert hist.mean_variance == pytest.approx(np.mean(np.square(scales)), rel=1e-12)
    hist.reset()
    assert hist.update(3.0 * u) == pytest.approx(1.0, rel=1e-12)


def test_method2_residual():
    c = np.array([1.0, 2.0, 4.0])
    h = np.array([0.5, 2.5, 1.0])
    np.testing.assert_array_equal(ind.method2_residual(c, h), [0.5, -0.5, 3.0])
    with pytest.raises(ValueError):
        ind.method2_residual(c, h[:2])


# -- streaming moments -----------------------------------------------------------------
def batch_stats(x):
    return (x.size, np.mean(x), np.var(x), stats.skew(x), stats.kurtosis(x, fisher=False))


def moment_stats(m):
    return (m.n, m.mean, m.variance, m.skewness, m.kurtosis)


@pytest.mark.parametrize('seed', range(5))
def test_streaming_moments_equal_batch_for_random_splits(seed):
    rng = np.random.default_rng(seed)
    x = 3.0 * rng.gamma(2.0, size=20_000) + 1e3     # skewed, with an offset
    cuts = np.sort(rng.integers(0, x.size, size=rng.integers(1, 60)))
    pieces = np.split(x, cuts)                      # includes empty pieces now and then
    seq = ind.Moments()
    for p in pieces:
        seq = seq.merge(ind.Moments.of(p))
    np.testing.assert_allclose(moment_stats(seq), batch_stats(x), rtol=1e-10)
    tree = [ind.Moments.of(p) for p in pieces]
    while len(tree) > 1:
        tree = [tree[i] + tree[i + 1] if i + 1 < len(tree) else tree[i]
                for i in range(0, len(tree), 2)]
    np.testing.assert_allclose(moment_stats(tree[0]), batch_stats(x), rtol=1e-10)


def test_per_sample_welford_updates_equal_batch():
    x = np.random.default_rng(9).standard_t(6, 500) + 50.0
    m = ind.Moments()
    for v in x:                         # Welford/Terriberry = merging one-sample blocks
        m = m.merge(ind.Moments.of([v]))
    np.testing.assert_allclose(moment_stats(m), batch_stats(x), rtol=1e-10)


def test_merge_is_associative_and_commutative():
    rng = np.random.default_rng(2)
    a, b, c = (ind.Moments.of(rng.exponential(s, k)) for s, k in ((1, 100), (5, 7), (2, 900)))
    left, right = (a + b) + c, a + (b + c)
    fields = ('n', 'mean', 'sum2', 'sum3', 'sum4')
    np.testing.assert_allclose([getattr(left, f) for f in fields],
                               [getattr(right, f) for f in fields], rtol=1e-12)
    np.testing.assert_allclose([getattr(a + b, f) for f in fields],
                               [getattr(b + a, f) for f in fields], rtol=1e-12)
    assert (a + ind.Moments()) == a and (ind.Moments() + a) == a


def test_moments_are_stable_under_a_large_dc_offset():
    x = np.random.default_rng(8).normal(0.0, 1.0, 100_000)
    k0 = ind.Moments.of(x).kurtosis
    blocks = ind.Moments()
    for blk in np.array_split(x + 1e6, 97):
        blocks = blocks + ind.Moments.of(blk)
    assert blocks.kurtosis == pytest.approx(k0, rel=1e-6)
    assert ind.Moments.of(x + 1e6).kurtosis == pytest.approx(k0, rel=1e-6)
    assert ind.kurtosis(x + 1e6) == pytest.approx(k0, rel=1e-6)
    assert blocks.skewness == pytest.approx(ind.Moments.of(x).skewness, abs=1e-6)


def test_raw_power_sums_fail_the_dc_offset_test():
    # sanity check of the test above: the naive method does not pass it
    y = np.random.default_rng(8).normal(0.0, 1.0, 100_000) + 1e6
    s1, s2, s3, s4 = (np.sum(y ** p) for p in (1, 2, 3, 4))
    n = y.size
    mu = s1 / n
    m2 = s2 / n - mu ** 2
    m4 = s4 / n - 4 * mu * s3 / n + 6 * mu ** 2 * s2 / n - 3 * mu ** 4
    naive = m4 / m2 ** 2
    assert not abs(naive - ind.Moments.of(y).kurtosis) < 1e-6 * 3


def test_rolling_moments_cover_the_last_n_blocks():
    rng = np.random.default_rng(6)
    roll = ind.RollingMoments(4)
    blocks = []
    for _ in range(13):
        blk = rng.normal(rng.uniform(-5, 5), rng.uniform(0.5, 2), rng.integers(1, 300))
        blocks.append(blk)
        total = roll.push(blk)
        assert len(roll) == min(len(blocks), 4)
        np.testing.assert_allclose(moment_stats(total),
                                   batch_stats(np.concatenate(blocks[-4:])), rtol=1e-10)


# -- pipeline --------------------------------------------------------------------------
def test_pipeline_produces_every_indicator_and_sees_the_impulse():
    cfg = ind.PipelineConfig(window_revs=5, points_per_rev=1024)
    n = int(8 * FS / SHAFT_HZ)
    t = np.arange(n) / FS
    theta = 2 * np.pi * SHAFT_HZ * t
    base = np.cos(Z * theta) + 0.3 * np.cos(2 * Z * theta)
    base = base + np.random.default_rng(0).normal(0.0, 0.05, n)
    hit = once_per_rev_impulse(theta)
    results = {}
    for name, x in (('healthy', base), ('cracked', base + hit)):
        pipe = ind.IndicatorPipeline(cfg)
        for i in range(0, n, 1024):
            frame = pipe.push(x[i:i + 1024], theta[i:i + 1024])
        assert all(math.isfinite(v) for v in frame.scalars.values()), frame.scalars
        assert frame.lines.shape == (4, 13) and frame.sidebands.shape == (4, 13)
        results[name] = frame.scalars
    assert results['cracked']['fm4'] > 2 * results['healthy']['fm4']
    assert results['cracked']['line_ser'] > results['healthy']['line_ser']
    assert results['cracked']['ser'] > results['healthy']['ser']


# -- the band-limited TSA on known order content ------------------------------------------
KNOWN = {30: 1.0, 60: 0.6, 90: 0.3, 120: 0.2, 29: 0.01, 31: 0.007}   # mesh + one sideband pair


def _known_signal(rpm_start: float, rpm_end: float, seconds: float = 2.0):
    """Mesh harmonics and one sideband pair, speed ramped linearly (angle exact)."""
    t = np.arange(int(seconds * FS)) / FS
    w0 = 2 * np.pi * rpm_start / 60
    alpha = 2 * np.pi * (rpm_end - rpm_start) / 60 / seconds
    theta = 0.4 + w0 * t + 0.5 * alpha * t * t
    return sum(a * np.cos(m * theta + 0.3 * m) for m, a in KNOWN.items()), theta


@pytest.mark.parametrize('angle', ['once_per_rev', 'shaft'])
@pytest.mark.parametrize('rpm', [(2000.0, 2000.0), (1500.0, 2500.0), (2600.0, 1700.0)])
def test_the_tsa_recovers_known_orders_and_adds_nothing_at_hz_plus_minus_2(angle, rpm):
    """
    Constant speed and run-ups: every amplitude to 1e-3, nothing at hZ +/- 2 or elsewhere.

    Ramps of 500 and 450 rpm/s over 2 s.
    """
    x, theta = _known_signal(*rpm)
    tsa = ind.tsa_from_angle(x, theta, 2048, angle=angle)
    assert tsa.n_revs >= 55
    amp = ind.order_amplitudes(tsa.signal)
    for m, a in KNOWN.items():
        assert amp[m] == pytest.approx(a, rel=1e-3), m
    # "nothing": below 1e-5 of the largest line (-100 dB) at hZ +/- 2, 3e-5 elsewhere
    for h in (1, 2, 3, 4):
        assert amp[30 * h - 2] < 1e-5 and amp[30 * h + 2] < 1e-5
    assert np.delete(amp, list(KNOWN)).max() < 3e-5


def test_the_spline_tsa_puts_images_at_hz_plus_minus_2():
    """The interpolating spline (method='cubic') fails the test above: this test can fail."""
    x, theta = _known_signal(2000.0, 2000.0)
    x = x + 0.5 * np.cos(420 * theta)         # content at 14 kHz, whose images fold back
    amp = ind.order_amplitudes(ind.tsa_from_angle(x, theta, 2048, method='cubic',
                                                  angle='shaft').signal)
    bl = ind.order_amplitudes(ind.tsa_from_angle(x, theta, 2048).signal)
    # 420 -> 1536 - 420 = 1116 -> 2048 - 1116 = 932, and 1536 + 420 - 2048 = -92 -> 92 = 90 + 2
    assert amp[92] > 1e-4 and bl[92] < 1e-6


def test_a_degenerate_residual_has_no_shape_indicators():
    """Pure mesh harmonics: residual ~ 1e-16 of the TSA, its kurtosis & co. not defined."""
    P = 2048
    j = np.arange(P) * 2 * np.pi / P
    tsa = 3.0 * np.cos(30 * j) + np.cos(60 * j + 1.0) + 0.2 * np.cos(j)
    got = ind.tsa_indicators(tsa, 30, [1, 2], 6, ser_harmonic=2, na4=ind.NA4History())
    v = got.values
    assert v['residual_rms'] < 1e-12
    for k in ('residual_kurtosis', 'residual_crest_factor', 'fm4', 'm6a', 'm8a', 'na4'):
        assert math.isnan(v[k]), k
    assert v['fm0'] == pytest.approx(np.ptp(tsa) / 4.0)
    # a residual above the guard keeps its indicators
    noisy = tsa + 1e-4 * np.random.default_rng(1).standard_normal(P)
    w = ind.tsa_indicators(noisy, 30, [1, 2], 6, na4=ind.NA4History()).values
    assert 2.5 < w['fm4'] < 3.5 and 2.5 < w['residual_kurtosis'] < 3.5 and w['na4'] > 0
    assert ind.degenerate(noisy - tsa, tsa) is False and ind.degenerate(tsa * 1e-7, tsa)


def test_ser_of_a_chosen_harmonic():
    P = 2048
    j = np.arange(P) * 2 * np.pi / P
    tsa = (np.cos(30 * j) + 0.1 * np.cos(29 * j) + 4.0 * np.cos(90 * j) + 0.2 * np.cos(92 * j)
           + 0.2 * np.cos(87 * j))
    assert ind.tsa_indicators(tsa, 30, ser_harmonic=1).values['ser'] == pytest.approx(0.1)
    assert ind.tsa_indicators(tsa, 30, ser_harmonic=3).values['ser'] == pytest.approx(0.1)
    assert ind.tsa_indicators(tsa, 30, ser_harmonic=2).values['ser'] != \
        ind.tsa_indicators(tsa, 30, ser_harmonic=2).values['ser']          # no line: nan
    with pytest.raises(ValueError, match='ser_harmonic'):
        ind.tsa_indicators(tsa, 30, ser_harmonic=40)
