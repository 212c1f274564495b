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
Indicator report of one channel of a recording (what ``gear-vib indicators`` prints).

Time-domain RMS, kurtosis and crest factor (paper Eqs. 23-24) of the raw signal; from the
time-synchronous average over whole pinion revolutions (angle from the ``pinion_angle``
channel; the band-limited chirp-z TSA of
:mod:`gear_vib_sim.signal_processing.order_spectrum` at constant speed, the spline TSA
otherwise): the mesh-harmonic and sideband amplitudes (exact shaft-order bins), the residual
(TSA minus regular: shaft orders 1-2 and the mesh harmonics) with its RMS and kurtosis, FM0,
FM4 (on the difference signal) and SER; and, with a healthy baseline recording of the same
operating point, the paper's "Method 2" residual (cracked minus healthy) with its RMS and
kurtosis.

Pure module: no ROS import.
"""
from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from .recording import Recording
from ..signal_processing import indicators as ind
from ..signal_processing.order_spectrum import SpeedVariationError, tsa_chirp_z

__all__ = ['indicator_report']


def _tsa(rec: Recording, channel: str, points_per_rev: int) -> tuple[np.ndarray, str]:
    """Return the band-limited chirp-z TSA at constant speed, the spline TSA otherwise."""
    x, angle = rec.channels[channel], rec.channels['pinion_angle']
    try:
        return tsa_chirp_z(x, angle, points_per_rev).signal, 'chirp-z'
    except SpeedVariationError:
        return ind.tsa_from_angle(x, angle, points_per_rev).signal, 'spline'


def indicator_report(rec: Recording, channel: str = 'pinion_y_accel',
                     harmonics: Sequence[int] = (1, 2, 3, 4), n_sidebands: int = 3,
                     baseline: Recording | None = None,
                     points_per_rev: int = 2048) -> dict[str, Any]:
    """Return the indicators of ``channel`` (see the module docstring); amplitudes in its unit."""
    if channel not in rec.channels:
        known = ', '.join(sorted(rec.channels))
        raise ValueError(f'no channel {channel!r}; the file has: {known}')
    if 'pinion_angle' not in rec.channels:
        raise ValueError('the recording has no pinion_angle channel (needed for the TSA)')
    x = rec.channels[channel]
    teeth = int(rec.params['pinion_teeth'])
    rpm = float(rec.params['pinion_speed_rpm'])
    shaft_hz, mesh_hz = rpm / 60.0, teeth * rpm / 60.0
    tsa, method = _tsa(rec, channel, points_per_rev)
    parts = ind.decompose_tsa(tsa, teeth)
    amps = ind.sideband_amplitudes(parts.amplitudes, teeth, list(harmonics), n_sidebands)
    orders = ind.sideband_orders(teeth, list(harmonics), n_sidebands)
    lines = []
    for h, row_a, row_o in zip(harmonics, amps, orders):
        lines.append({'harmonic': int(h), 'mesh_hz': h * mesh_hz,
                      'mesh_amplitude': float(row_a[n_sidebands]),
                      'sidebands': [{'k': int(o - h * teeth), 'hz': float(o * shaft_hz),
                                     'amplitude': float(a)}
                                    for o, a in zip(row_o, row_a) if o != h * teeth]})
    revs = int(np.floor(rec.channels['pinion_angle'][-1] / (2 * np.pi))
               - np.ceil(rec.channels['pinion_angle'][0] / (2 * np.pi)))
    out: dict[str, Any] = {
        'channel': channel, 'unit': rec.units.get(channel, ''),
        'duration_s': rec.duration_s, 'sample_rate_hz': rec.sample_rate_hz,
        'mesh_frequency_hz': mesh_hz, 'shaft_frequency_hz': shaft_hz,
        'revolutions_averaged': revs, 'tsa_method': method,
        'raw': {'rms': ind.rms(x), 'kurtosis': ind.kurtosis(x),
                'crest_factor': ind.crest_factor(x, centre=True)},
        'tsa_residual': {'rms': ind.rms(parts.residual), 'kurtosis': ind.kurtosis(parts.residual)},
        'fm0': ind.fm0(tsa, teeth), 'fm4': ind.fm4(parts.difference),
        'ser': ind.tsa_sideband_energy_ratio(parts.amplitudes, teeth, 1, 6),
        'lines': lines,
    }
    if baseline is not None:
        if channel not in baseline.channels:
            raise ValueError(f'the baseline has no channel {channel!r}')
        n = min(len(x), len(baseline.channels[channel]))
        r = ind.method2_residual(x[:n], baseline.channels[channel][:n])
        out['method2_residual'] = {'rms': ind.rms(r), 'kurtosis': ind.kurtosis(r)}
    return out
