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
Signal processing: condition indicators, the TSA, alarms and the monitor's core.

Pure Python (numpy, scipy): no ROS import.

Indicators (:mod:`.indicators`)
    ``rms``, ``kurtosis``, ``crest_factor`` (Eqs. 23-24), ``line_amplitudes``,
    time-synchronous averages (``tsa_from_angle``, ``tsa_from_pulses``, ``RollingTSA``),
    ``decompose_tsa`` (regular, residual, difference), ``fm0``, ``fm4``, ``m6a``, ``m8a``,
    ``NA4History``, ``energy_ratio``, ``sideband_amplitudes``, ``sideband_energy_ratio``,
    ``method2_residual``, streaming moments (``Moments``, ``RollingMoments``).
Order spectrum (:mod:`.order_spectrum`)
    ``tsa_chirp_z``: the TSA of a constant-speed record in the order domain (a check).
Alarms (:mod:`.alarms`)
    ``Level``, ``ThresholdSpec``, ``IndicatorAlarm``, ``AlarmBank``, ``Transition``:
    thresholds, baselines, hysteresis, hold times, STALE.
The monitor (:mod:`.monitor`, :mod:`.monitor_config`)
    ``Monitor`` (input checks, rolling windows, indicators, alarms), ``MonitorConfig``.
The vibration stream (:mod:`.stream`, :mod:`.realtime`)
    the contract of the ``vibration`` topic: ``encode``, ``decode``, ``Block``,
    ``LayoutError``; pacing a stream against the wall clock: ``Pacer``, ``Lateness``.
"""
from .._lazy import lazy_exports

_EXPORTS = {
    **dict.fromkeys(['rms', 'kurtosis', 'crest_factor', 'line_amplitudes', 'tsa_from_angle',
                     'tsa_from_pulses', 'RollingTSA', 'TSA', 'decompose_tsa', 'fm0', 'fm4',
                     'm6a', 'm8a', 'NA4History', 'energy_ratio', 'sideband_amplitudes',
                     'sideband_energy_ratio', 'method2_residual', 'Moments', 'RollingMoments'],
                    'indicators'),
    **dict.fromkeys(['tsa_chirp_z', 'SpeedVariationError'], 'order_spectrum'),
    **dict.fromkeys(['Level', 'ThresholdSpec', 'IndicatorAlarm', 'AlarmBank', 'Transition'],
                    'alarms'),
    'Monitor': 'monitor',
    'MonitorConfig': 'monitor_config',
    **dict.fromkeys(['encode', 'decode', 'Block', 'LayoutError'], 'stream'),
    **dict.fromkeys(['Pacer', 'Lateness'], 'realtime'),
}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, globals())
