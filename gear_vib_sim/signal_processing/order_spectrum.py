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
Time-synchronous average by a chirp-z transform, at constant speed (an order-domain check).

Over a record of whole revolutions at a nearly constant speed, the shaft-order coefficients

    c_m = sum_n w_n x_n exp(-i m theta_n) / sum_n w_n,       m = 0 .. P/2,

with theta_n fitted as a straight line in n (the shaft's mean speed over the record) are
one chirp-z transform (scipy.signal.czt), O(N log N); orders above the sampling Nyquist are
left out (they are aliases).  The TSA is then the inverse rFFT of c at P points per
revolution: point j at angle 2 pi j / P, order m in bin m, as for
:func:`indicators.tsa_from_angle`.

This is an independent computation of the same average as the band-limited
:func:`indicators.tsa_from_angle` (which the monitor and ``gear-vib indicators`` use and
which follows any speed profile); the tests compare the two.  Weights ``w_n``:

* ``'boxcar'`` (default): equal weights, the TSA of the literature.  Over whole
  revolutions every shaft order other than m falls on a zero of the Dirichlet kernel: no
  leakage between orders;
* ``'blackmanharris'``: a 4-term Blackman-Harris window over the record.  Its side lobes
  are -92 dB, but its main lobe is 8 bins of 1 / M orders wide: with M = 3 revolutions a
  mesh line leaks into its +/-1 sidebands (45 m/s^2 at orders 119 and 121 of the simulated
  through-width crack, where the equal-weight average reads 0.38 and 0.69),
  and the window halves the effective number of averages (noise RMS sqrt(2) above the
  equal-weight TSA's: NA4 of a noisy record a few percent low).

Pure module: no ROS import.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.signal import czt
from scipy.signal.windows import blackmanharris, boxcar

from .indicators import TSA

__all__ = ['tsa_chirp_z', 'SpeedVariationError']

TWO_PI = 2.0 * math.pi


class SpeedVariationError(ValueError):
    """The shaft speed varies too much over the record for a constant-speed average."""


def tsa_chirp_z(x, angle_rad, points_per_rev: int = 2048,
                max_speed_variation: float = 0.002, weights: str = 'boxcar') -> TSA:
    """
    Band-limited TSA of the whole revolutions of a record (module docstring).

    ``angle_rad``: unwrapped shaft angle per sample.  Raises ValueError if the record
    holds less than one revolution, :class:`SpeedVariationError` if the angle departs
    from a straight line by more than ``max_speed_variation`` of a revolution.
    ``weights``: ``'boxcar'`` or ``'blackmanharris'`` (module docstring).
    """
    windows = {'boxcar': boxcar, 'blackmanharris': blackmanharris}
    if weights not in windows:
        raise ValueError(f"weights must be 'boxcar' or 'blackmanharris', got {weights!r}")
    xs = np.asarray(x, dtype=float).ravel()
    a = np.asarray(angle_rad, dtype=float).ravel()
    if xs.size != a.size or xs.size < 8:
        raise ValueError('signal and angle must have the same length (at least 8)')
    r_first = math.ceil(a[0] / TWO_PI)
    r_end = math.floor((a[-1] + (a[-1] - a[-2])) / TWO_PI + 1e-9)  # last sample's cell
    if r_end <= r_first:
        raise ValueError('record holds no complete revolution')
    i0 = int(np.searchsorted(a, TWO_PI * r_first))
    i1 = int(np.searchsorted(a, TWO_PI * r_end))
    seg, ang = xs[i0:i1], a[i0:i1]
    n = np.arange(seg.size, dtype=float)
    slope, offset = np.polyfit(n, ang, 1)
    if not slope > 0:
        raise ValueError('angle must increase')
    misfit = np.max(np.abs(ang - (offset + slope * n))) / TWO_PI
    if misfit > max_speed_variation:
        raise SpeedVariationError(f'the angle departs from constant speed by {misfit:.2e} '
                                  'revolutions over the record')
    w = windows[weights](seg.size, sym=False)
    n_orders = points_per_rev // 2 + 1
    nyquist_order = math.pi / slope
    coeffs = czt(w * seg, m=n_orders, w=np.exp(-1j * slope)) / w.sum()
    orders = np.arange(n_orders)
    coeffs = coeffs * np.exp(-1j * orders * offset)
    coeffs[orders >= nyquist_order] = 0.0
    # irfft(C)[j] = (C_0 + 2 Re sum_m C_m e^{i 2 pi m j / P}) / P and the signal is
    # c_0 + 2 Re sum_m c_m e^{i m theta}: C = P c
    signal = np.fft.irfft(coeffs * points_per_rev, n=points_per_rev)
    return TSA(signal, r_end - r_first, r_first)
