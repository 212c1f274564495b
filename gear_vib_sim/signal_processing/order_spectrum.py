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
Band-limited time-synchronous average by a chirp-z transform (no resampling).

The TSA of :mod:`gear_vib_sim.signal_processing.indicators` resamples the signal to an angle
grid with a cubic spline; content near the Nyquist frequency (a gear's acceleration has
plenty: the stiffness jumps) comes back as images between the mesh harmonics.  This module
computes the same average in the order domain instead: over a record of whole revolutions at
a nearly constant speed, the shaft-order coefficients

    c_m = sum_n w_n x_n exp(-i m theta_n) / sum_n w_n,       m = 0 .. P/2,

with theta_n fitted as a straight line in n (the shaft's mean speed over the record) are
one chirp-z transform (scipy.signal.czt), O(N log N).  The weights w_n are a 4-term
Blackman-Harris window over the record, so the record's ends leak nothing measurable
(-92 dB side lobes) into neighbouring orders; orders above the sampling Nyquist are left
out (they are aliases).  The TSA is then the inverse rFFT of c at P points per revolution:
point j at angle 2 pi j / P, order m in bin m, as for :func:`indicators.tsa_from_angle`.

Use it when the speed varies by less than ``max_speed_variation`` over the record
(checked); otherwise use the spline TSA, which follows any speed profile.

Pure module: no ROS import.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.signal import czt
from scipy.signal.windows import blackmanharris

from .indicators import TSA

__all__ = ['tsa_chirp_z', 'SpeedVariationError']

TWO_PI = 2.0 * math.pi


class SpeedVariationError(ValueError):
    """The shaft speed varies too much over the record for a constant-speed average."""


def tsa_chirp_z(x, angle_rad, points_per_rev: int = 2048,
                max_speed_variation: float = 0.002) -> TSA:
    """
    Band-limited TSA of the whole revolutions of a record (module docstring).

    ``angle_rad``: unwrapped shaft angle per sample.  Raises ValueError if the record
    holds less than one revolution, :class:`SpeedVariationError` if the angle departs
    from a straight line by more than ``max_speed_variation`` of a revolution.
    """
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
    w = blackmanharris(seg.size, sym=False)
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
