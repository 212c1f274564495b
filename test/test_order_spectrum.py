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

"""The band-limited (chirp-z) time-synchronous average."""
import math

from gear_vib_sim.signal_processing import indicators as ind
from gear_vib_sim.signal_processing.order_spectrum import SpeedVariationError, tsa_chirp_z
import numpy as np
import pytest

FS = 51200.0


def shaft_signal(rpm, seconds, lines, phase0=0.3):
    """
    Return a sum of shaft-locked sines {order: amplitude}, with its angle.

    No content above Nyquist (so any line that appears elsewhere is an artefact of the
    method).
    """
    t = np.arange(int(seconds * FS)) / FS
    omega = rpm / 60 * 2 * math.pi
    angle = phase0 + omega * t
    x = sum(a * np.cos(m * angle + 0.1 * m) for m, a in lines.items())
    return x, angle


def test_shaft_locked_content_equals_the_exact_average_at_integer_samples_per_rev():
    rng = np.random.default_rng(3)
    x = rng.normal(size=1536 * 12)
    angle = 2 * math.pi * np.arange(x.size) / 1536
    exact = x.reshape(12, 1536).mean(axis=0)
    got = tsa_chirp_z(x, angle, 1536)
    # equal weights: the average of the revolutions, noise included (below the Nyquist
    # order, which the chirp-z average leaves out)
    assert got.n_revs == 12
    np.testing.assert_allclose(np.fft.rfft(got.signal)[:768], np.fft.rfft(exact)[:768],
                               atol=1e-8)
    # Blackman-Harris weights: equal on shaft-locked content only
    y = np.tile(np.sin(2 * math.pi * 7 * np.arange(1536) / 1536), 12) + 0.2 * np.tile(
        np.cos(2 * math.pi * 701 * np.arange(1536) / 1536), 12)
    bh = tsa_chirp_z(y, angle, 1536, weights='blackmanharris')
    np.testing.assert_allclose(bh.signal, y[:1536], atol=1e-9)
    # ... and it averages noise over fewer effective revolutions: sqrt(2) more noise RMS
    ratio = np.std(tsa_chirp_z(x, angle, 1536, weights='blackmanharris').signal) / np.std(
        exact)
    assert 1.25 < ratio < 1.6


def test_blackman_harris_weights_leak_a_mesh_line_into_its_sidebands_on_short_records():
    """Three revolutions: the window's main lobe (8 bins of 1/3 order) reaches order 30 +/- 1."""
    x, angle = shaft_signal(2000.0, 3 * 0.03 + 1e-4, {30: 1.0, 29: 1e-3, 31: 1e-3})
    box = ind.order_amplitudes(tsa_chirp_z(x, angle, 2048).signal)
    bh = ind.order_amplitudes(tsa_chirp_z(x, angle, 2048, weights='blackmanharris').signal)
    assert box[29] == pytest.approx(1e-3, rel=1e-2) and box[31] == pytest.approx(1e-3, rel=1e-2)
    assert bh[29] > 2e-3 and bh[31] > 2e-3


@pytest.mark.parametrize('rpm', [2137.0, 1234.5])
def test_high_orders_come_back_without_images(rpm):
    lines = {30: 1.0, 60: 0.5, 120: 2.0, 600: 1.5, 690: 1.0}
    x, angle = shaft_signal(rpm, 0.6, lines)
    spr = FS / (rpm / 60)
    assert max(lines) < spr / 2
    amp = ind.order_amplitudes(tsa_chirp_z(x, angle, 2048, weights='blackmanharris').signal)
    for m, a in lines.items():
        assert amp[m] == pytest.approx(a, rel=1e-5)
    others = np.delete(amp, list(lines))
    assert others.max() < 1e-5 * max(lines.values())
    # the spline TSA on the same signal shows images between the lines
    spline = ind.order_amplitudes(
        ind.tsa_from_angle(x, angle, 2048, method='cubic', angle='shaft').signal)
    assert np.delete(spline, list(lines)).max() > 100 * others.max()


@pytest.mark.parametrize('rpm', [2137.0, 1234.5])
@pytest.mark.parametrize('angle_kind', ['once_per_rev', 'shaft'])
def test_the_band_limited_tsa_agrees_with_the_chirp_z_average_below_0_4_fs(rpm, angle_kind):
    """The band-limited TSA is flat and image-free up to 0.4 fs, as the chirp-z average."""
    spr = FS / (rpm / 60)
    lines = {30: 1.0, 60: 0.5, 120: 2.0, int(0.39 * spr): 1.5, int(0.2 * spr): 1.0}
    x, angle = shaft_signal(rpm, 0.6, lines)
    bl = ind.tsa_from_angle(x, angle, 2048, angle=angle_kind)
    amp = ind.order_amplitudes(bl.signal)
    # flat to 3e-4 up to 0.39 fs (the cubic spline at 4 fs), images below 5e-5
    for m, a in lines.items():
        assert amp[m] == pytest.approx(a, rel=3e-4), m
    assert np.delete(amp, list(lines)).max() < 5e-5 * max(lines.values())
    cz = ind.order_amplitudes(tsa_chirp_z(x, angle, 2048, weights='blackmanharris').signal)
    np.testing.assert_allclose(amp[:int(0.4 * spr)], cz[:int(0.4 * spr)], atol=5e-4)


def test_orders_above_the_sampling_nyquist_are_left_out():
    x, angle = shaft_signal(2000.0, 0.3, {30: 1.0})
    amp = ind.order_amplitudes(tsa_chirp_z(x, angle, 4096).signal)
    assert amp[30] == pytest.approx(1.0, rel=1e-6)
    assert np.all(amp[768:] < 1e-12)


def test_a_varying_speed_is_refused():
    t = np.arange(int(0.5 * FS)) / FS
    angle = 2 * math.pi * (33.3 * t + 10 * t ** 2)   # +60 % over the record
    with pytest.raises(SpeedVariationError):
        tsa_chirp_z(np.sin(30 * angle), angle)
    with pytest.raises(ValueError):
        tsa_chirp_z(np.zeros(100), np.linspace(0, 1, 100))


@pytest.mark.parametrize('n', [1, 5, 17, 35, 36, 1000, 8191])
def test_the_polyphase_upsampling_is_scipys_resample_poly(n):
    """Every phase, the centre tap's scaled copy included, as scipy's upfirdn computes it."""
    from scipy.signal import resample_poly
    x = np.random.default_rng(n).standard_normal(n)
    ref = resample_poly(x, 4, 1, window=ind.anti_imaging_fir())
    np.testing.assert_allclose(ind.upsample_band_limited(x), ref, rtol=0, atol=1e-13)
