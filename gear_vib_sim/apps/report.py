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
time-synchronous average over whole pinion revolutions (the band-limited TSA of
:func:`gear_vib_sim.signal_processing.indicators.tsa_from_angle`, on the ``pinion_angle``
channel, equal weights, the monitor's TSA; angle convention ``tsa_angle``): the
mesh-harmonic and sideband amplitudes (exact shaft-order bins) and the indicators of
:func:`gear_vib_sim.signal_processing.indicators.tsa_indicators` (the residual = TSA minus
regular: shaft orders 1-2 and the mesh harmonics, with its RMS, kurtosis and crest factor,
FM0, FM4, M6A, M8A on the difference signal, energy ratio, SER of ``ser_harmonic``); and,
with a healthy baseline recording of the same operating point, the paper's "Method 2"
residual (cracked minus healthy) with its RMS and kurtosis.  Indicators that are not
defined (a degenerate residual) are ``None``.

Pure module: no ROS import.
"""
from __future__ import annotations

import math
from typing import Any, Sequence

from .recording import Recording
from ..signal_processing import indicators as ind

__all__ = ['indicator_report', 'json_safe']


def json_safe(value: Any) -> Any:
    """``value`` with every non-finite float replaced by None (JSON has no NaN)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    return value


def _defined(value: float) -> float | None:
    value = float(value)
    return value if math.isfinite(value) else None


def indicator_report(rec: Recording, channel: str = 'pinion_y_accel',
                     harmonics: Sequence[int] = (1, 2, 3, 4), n_sidebands: int = 3,
                     baseline: Recording | None = None,
                     points_per_rev: int = 2048, ser_harmonic: int = 1,
                     tsa_angle: str = 'once_per_rev',
                     revs: tuple[int, int] | None = None) -> dict[str, Any]:
    """
    Return the indicators of ``channel`` (see the module docstring); amplitudes in its unit.

    ``revs = (first, end)``: average only revolutions ``first .. end - 1`` (the window of
    a monitor update: its ``end_rev`` and ``window_revs``).
    """
    if channel not in rec.channels:
        known = ', '.join(sorted(rec.channels))
        raise ValueError(f'no channel {channel!r}; the file has: {known}')
    if 'pinion_angle' not in rec.channels:
        raise ValueError('the recording has no pinion_angle channel (needed for the TSA)')
    if tsa_angle not in ind.TSA_ANGLES:
        raise ValueError(f"tsa_angle must be one of {', '.join(ind.TSA_ANGLES)}, "
                         f'got {tsa_angle!r}')
    x = rec.channels[channel]
    angle = rec.channels['pinion_angle']
    teeth = int(rec.params['pinion_teeth'])
    rpm = float(rec.params['pinion_speed_rpm'])
    shaft_hz, mesh_hz = rpm / 60.0, teeth * rpm / 60.0
    lo, hi = (None, None) if revs is None else revs
    rows, first = ind.resample_revolutions(x, angle, points_per_rev, angle=tsa_angle,
                                           min_rev=lo, max_rev=hi)
    if revs is not None and (first != lo or first + rows.shape[0] != hi):
        raise ValueError(f'revolutions {lo}..{hi - 1} are not all in the recording (with the '
                         'interpolation margin)')
    tsa = rows.mean(axis=0)
    got = ind.tsa_indicators(tsa, teeth, list(harmonics), n_sidebands, ser_harmonic)
    v = got.values
    amps = got.sidebands
    orders = ind.sideband_orders(teeth, list(harmonics), n_sidebands)
    lines = []
    for h, row_a, row_o in zip(harmonics, amps, orders):
        lines.append({'harmonic': int(h), 'mesh_hz': h * mesh_hz,
                      'mesh_amplitude': float(row_a[n_sidebands]),
                      'sidebands': [{'k': int(o - h * teeth), 'hz': float(o * shaft_hz),
                                     'amplitude': float(a)}
                                    for o, a in zip(row_o, row_a) if o != h * teeth]})
    out: dict[str, Any] = {
        'channel': channel, 'unit': rec.units.get(channel, ''),
        'duration_s': rec.duration_s, 'sample_rate_hz': rec.sample_rate_hz,
        'mesh_frequency_hz': mesh_hz, 'shaft_frequency_hz': shaft_hz,
        'revolutions_averaged': int(rows.shape[0]), 'first_revolution': int(first),
        'tsa_method': 'band-limited', 'tsa_angle': tsa_angle,
        'raw': {'rms': ind.rms(x), 'kurtosis': ind.kurtosis(x),
                'crest_factor': ind.crest_factor(x, centre=True)},
        'tsa_residual': {'rms': v['residual_rms'], 'kurtosis': _defined(v['residual_kurtosis']),
                         'crest_factor': _defined(v['residual_crest_factor'])},
        'fm0': _defined(v['fm0']), 'fm4': _defined(v['fm4']), 'm6a': _defined(v['m6a']),
        'm8a': _defined(v['m8a']), 'energy_ratio': _defined(v['energy_ratio']),
        'ser': _defined(v['ser']), 'ser_harmonic': int(ser_harmonic),
        'lines': lines,
    }
    if baseline is not None:
        if channel not in baseline.channels:
            raise ValueError(f'the baseline has no channel {channel!r}')
        n = min(len(x), len(baseline.channels[channel]))
        r = ind.method2_residual(x[:n], baseline.channels[channel][:n])
        out['method2_residual'] = {'rms': ind.rms(r), 'kurtosis': _defined(ind.kurtosis(r))}
    return json_safe(out)
