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
The monitor's parameters and their validation (the contract of the monitor node).

:data:`MONITOR_SPECS` lists every parameter of the monitor besides ``pinion_teeth`` and
``gear_teeth`` (taken from the model's contract, :data:`gear_vib_sim.physics.params.SPECS`);
:func:`check_param` checks one value (strings with their choices, the integer list
``harmonics``, numbers by :func:`gear_vib_sim.physics.params.check_value`), and
:class:`MonitorConfig` a whole set, with the rules that tie them together.
:data:`MONITOR_ALARM_GROUPS` holds the alarm groups and their default thresholds.

Pure module: no ROS import.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
import math
from typing import Any, Mapping, Sequence

import numpy as np

from .alarms import SpecError, ThresholdSpec
from ..physics.params import check_value, ParameterError, ParamSpec, SPECS

__all__ = [
    'MONITOR_SPECS', 'MONITOR_ALARM_GROUPS', 'MONITOR_PARAMS', 'MONITOR_TABLE', 'ALARM_MODES',
    'INDICATOR_INFO', 'check_param', 'monitor_defaults', 'MonitorConfig', 'indicator_names',
    'alarm_group', 'indicator_unit',
]


def _s(name, default, unit, description, low=None, high=None, **kw) -> ParamSpec:
    return ParamSpec(name, default, unit, description, low, high, **kw)


_MONITOR = [
    _s('channel', 'pinion_y_accel', '-', 'Vibration channel to watch, as labelled on the '
       'vibration topic (with or without its unit suffix, e.g. pinion_y_accel or '
       'pinion_y_accel_mps2).', group='monitor'),
    _s('watched_gear', 'pinion', '-', 'Wheel whose shaft the windows and the time-synchronous '
       "average follow: 'pinion' (shaft channel pinion_angle_rad, pinion_teeth) or 'gear' "
       '(gear_angle_rad, gear_teeth).', group='monitor'),
    _s('window_revs', 10, '1', 'Length of the rolling windows in revolutions of the watched '
       'shaft: raw-signal statistics and the time-synchronous average (TSA).', 1, 1000,
       group='monitor'),
    _s('update_revs', 5, '1', 'Revolutions between two indicator updates (the hop of the '
       'rolling windows); at most window_revs.', 1, 1000, group='monitor'),
    _s('points_per_rev', 2048, '1', 'Points per revolution of the TSA (at least twice the '
       'highest shaft order of interest).', 64, 65536, group='monitor'),
    _s('harmonics', [1, 2, 3, 4], '-', 'Mesh harmonics h whose sidebands h Z +/- k are '
       'measured (integers >= 1, highest below points_per_rev / 2 / Z).', group='monitor'),
    _s('ser_harmonic', 1, '1', 'Mesh harmonic whose Sideband Energy Ratio is the ser '
       'indicator (1: the mesh frequency, as Bently Nevada defines it; a higher harmonic '
       'whose line stands above the noise can show a crack more clearly).', 1, 1000,
       group='monitor'),
    _s('tsa_angle', 'once_per_rev', '-', 'Angle of the time-synchronous average: '
       "'once_per_rev' (the shaft angle channel read once per revolution, as a tachometer "
       "gives it: the classical TSA) or 'shaft' (the angle of every sample, which follows "
       'the torsional vibration too).', group='monitor'),
    _s('n_sidebands', 6, '1', 'Sidebands k = 1..n on each side of every mesh harmonic '
       '(shaft orders of the watched shaft; SER uses min(n, 6)).', 1, 50, group='monitor'),
    _s('n_shaft_orders', 2, '1', 'Shaft orders 1..n counted as regular signal (removed from '
       'the residual together with the mesh harmonics).', 0, 50, group='monitor'),
    _s('baseline_revs', 100, '1', 'Revolutions of indicator updates, from the first full '
       'window on, that form the healthy baseline (median and MAD of each indicator); '
       'learned again on the ~/reset_baseline service.', 1, 1000000, group='monitor'),
    _s('stale_after_s', 2.0, 's', 'Every check goes STALE when no usable vibration message '
       'arrived for this long (wall clock).', 0.1, 3600.0, group='monitor'),
    _s('diagnostics_period_s', 1.0, 's', 'Period of /diagnostics (also published at once on '
       'every level change).', 0.05, 60.0, group='monitor'),
    _s('bad_input_hold_s', 5.0, 's', 'The input status stays WARN this long (wall clock) '
       'after a bad message (a malformed, non-finite, out-of-order or duplicated one; lost '
       'messages count as a loss rate instead, see max_loss_fraction).', 0.0, 3600.0,
       group='monitor'),
    _s('max_loss_fraction', 0.01, '1', 'The input status is WARN while the samples lost '
       '(gaps between messages, e.g. best-effort drops) over the last loss_window_s exceed '
       'this fraction of the samples a full window holds.', 0.0, 1.0, group='monitor'),
    _s('loss_window_s', 10.0, 's', 'Window of arrival time (wall clock) over which the loss '
       'rate is measured.', 0.1, 3600.0, group='monitor'),
    _s('min_speed_rpm', 30.0, 'rpm', 'No indicators below this speed of the watched shaft '
       '(shaft stopped or crawling); the windows restart when it is exceeded again.',
       0.0, 1.0e5, group='monitor'),
    _s('hardware_id', '', '-', 'hardware_id of the diagnostic statuses (empty: '
       '<namespace>/gear_pair).', group='monitor'),
    _s('diagnostic_updater.use_fqn', True, '-', 'Status names on /diagnostics: true (the '
       "default) '<fully qualified node name>: <check>' (/gearbox_1/monitor: fm4), so that "
       'the statuses of several gearboxes stay apart in diagnostic_aggregator; false '
       "'<node name>: <check>' (monitor: fm4), diagnostic_updater's default, for one "
       "gearbox.  Same name and meaning as diagnostic_updater's parameter.", runtime=False,
       why_fixed='the status names are what aggregators match on', group='monitor'),
]

MONITOR_ALARM_GROUPS: dict[str, tuple[str, str, float, float, str]] = {
    # group: (unit: 'signal' = the channel's unit or '1', default mode, warn, error, what)
    'rms': ('signal', 'factor', 1.25, 1.6, 'RMS of the raw signal over the window'),
    'kurtosis': ('1', 'factor', 1.5, 2.0, 'kurtosis of the raw signal over the window'),
    'crest_factor': ('1', 'factor', 1.15, 1.3, 'crest factor of the raw signal over the window'),
    'residual_rms': ('signal', 'factor', 1.5, 2.0, 'RMS of the TSA residual'),
    'residual_kurtosis': ('1', 'factor', 1.5, 2.0, 'kurtosis of the TSA residual'),
    'residual_crest_factor': ('1', 'factor', 1.5, 2.0, 'crest factor of the TSA residual'),
    'fm0': ('1', 'factor', 1.15, 1.3, 'FM0 of the TSA'),
    'fm4': ('1', 'factor', 1.5, 2.0, 'FM4 (kurtosis of the TSA difference signal)'),
    'na4': ('1', 'factor', 2.0, 4.0, 'NA4 of the TSA residual (run history)'),
    'ser': ('1', 'factor', 1.5, 2.0, 'Sideband Energy Ratio of mesh harmonic ser_harmonic'),
    'sidebands': ('signal', 'factor', 2.0, 4.0, 'sum of the 2 n sideband amplitudes of each '
                  'mesh harmonic (one check per harmonic, sideband_h<h>)'),
}
"""Alarm groups of the monitor and their default thresholds (relative to the baseline)."""

for _group, (_unit, _mode, _warn, _error, _what) in MONITOR_ALARM_GROUPS.items():
    _key = f'alarms.{_group}.'
    _unit_text = "the channel's unit" if _unit == 'signal' else 'dimensionless'
    _MONITOR += [
        _s(_key + 'mode', _mode, '-', f"Alarm on the {_what}: 'disabled', 'absolute' (warn and "
           f"error are values of the indicator, {_unit_text}), 'factor' (multiples of the "
           "baseline median) or 'sigma' (robust standard deviations above the baseline "
           "median); a bare off (YAML's false) also disables.", group='alarms'),
        _s(_key + 'warn', _warn, '-', f'WARN limit of the {_what} (meaning set by mode); '
           'raised when the value is >= the limit for hold_s.', 0.0, 1.0e12, group='alarms'),
        _s(_key + 'error', _error, '-', f'ERROR limit of the {_what} (meaning set by mode), '
           '>= warn.', 0.0, 1.0e12, group='alarms'),
        _s(_key + 'deadband_fraction', 0.05, '1', f'Hysteresis of the {_what}: a level clears '
           'when the value falls below limit * (1 - deadband_fraction).', 0.0, 0.99,
           group='alarms'),
        _s(_key + 'hold_s', 3.0, 's', f'Hold time of the {_what}: a level is raised only after '
           'its limit was met at every update for this long (time of the vibration samples; '
           'practice: 3-15 s).', 0.0, 3600.0, group='alarms'),
    ]

MONITOR_SPECS: dict[str, ParamSpec] = {s.name: s for s in _MONITOR}
"""The monitor node's own parameters (besides pinion_teeth and gear_teeth)."""


MONITOR_PARAMS: tuple[str, ...] = ('pinion_teeth', 'gear_teeth', *MONITOR_SPECS)
"""Every parameter the monitor node declares."""

MONITOR_TABLE: dict[str, ParamSpec] = {n: SPECS[n] if n in SPECS else MONITOR_SPECS[n]
                                       for n in MONITOR_PARAMS}
"""The spec of every parameter the monitor node declares."""

ALARM_MODES = ('disabled', 'absolute', 'factor', 'sigma')
_CHOICES: dict[str, tuple[str, ...]] = {
    'watched_gear': ('pinion', 'gear'),
    'tsa_angle': ('once_per_rev', 'shaft'),
    **{f'alarms.{g}.mode': ALARM_MODES for g in MONITOR_ALARM_GROUPS},
}
_ALARM_FIELDS = ('mode', 'warn', 'error', 'deadband_fraction', 'hold_s')

INDICATOR_INFO: dict[str, tuple[str, str]] = {
    'rms': ('signal', 'RMS of the raw signal over the window (about its mean)'),
    'kurtosis': ('1', 'kurtosis m4 / m2^2 of the raw signal over the window'),
    'crest_factor': ('1', 'crest factor max|x| / RMS of the raw signal over the window'),
    'residual_rms': ('signal', 'RMS of the TSA residual'),
    'residual_kurtosis': ('1', 'kurtosis of the TSA residual'),
    'residual_crest_factor': ('1', 'crest factor of the TSA residual'),
    'fm0': ('1', 'FM0: peak-to-peak of the TSA / sum of the mesh-harmonic amplitudes'),
    'fm4': ('1', 'FM4: kurtosis of the TSA difference signal'),
    'na4': ('1', 'NA4: m4 of the residual / (mean residual variance of the run)^2'),
    'ser': ('1', 'Sideband Energy Ratio of mesh harmonic ser_harmonic'),
}
"""Indicators besides the per-harmonic ``sideband_h<h>``: (unit, description); unit
'signal' is the watched channel's unit."""


# -- parameters ---------------------------------------------------------------------------
def check_param(name: str, value: Any) -> Any:
    """
    Check one monitor parameter (type, range, choices) and return it in its type.

    Handles the kinds :func:`gear_vib_sim.physics.params.check_value` does not (strings with their
    choices, the integer list ``harmonics``); raises ParameterError naming ``name``.
    """
    if name not in MONITOR_PARAMS:
        raise ParameterError(name, 'not a parameter of the monitor')
    spec = MONITOR_TABLE[name]
    if spec.kind is str:
        if value is False and name.endswith('.mode'):
            return 'disabled'      # YAML reads a bare off / no / false as false
        if not isinstance(value, str):
            raise ParameterError(name, f'must be a string, got {value!r}')
        choices = _CHOICES.get(name)
        if choices is not None and value not in choices:
            raise ParameterError(name, f'must be one of {", ".join(choices)}, got {value!r}')
        if name == 'channel' and not value.strip():
            raise ParameterError(name, 'must name a channel')
        return value
    if name == 'harmonics':
        if (not isinstance(value, (list, tuple)) or not value
                or not all(isinstance(v, (int, np.integer)) and not isinstance(v, bool)
                           for v in value)):
            raise ParameterError(name, f'must be a non-empty list of integers, got {value!r}')
        out = [int(v) for v in value]
        if min(out) < 1:
            raise ParameterError(name, f'harmonics must be >= 1, got {out}')
        if len(set(out)) != len(out):
            raise ParameterError(name, f'a harmonic is listed twice: {out}')
        return out
    return check_value(name, value, MONITOR_TABLE)


def monitor_defaults() -> dict[str, Any]:
    """Return the default value of every monitor parameter (a fresh dict)."""
    out = {}
    for n in MONITOR_PARAMS:
        d = MONITOR_TABLE[n].default
        out[n] = list(d) if isinstance(d, list) else d
    return out


def _default_alarms() -> dict[str, dict[str, Any]]:
    return {g: {f: MONITOR_TABLE[f'alarms.{g}.{f}'].default for f in _ALARM_FIELDS}
            for g in MONITOR_ALARM_GROUPS}


def indicator_names(harmonics: Sequence[int]) -> list[str]:
    """Return the indicators of a configuration, in publishing order."""
    return [*INDICATOR_INFO, *(f'sideband_h{h}' for h in harmonics)]


def alarm_group(indicator: str) -> str:
    """Return the parameter group (``alarms.<group>.*``) of an indicator."""
    return 'sidebands' if indicator.startswith('sideband_h') else indicator


def indicator_unit(indicator: str, channel_unit: str) -> str:
    """Return the unit of an indicator given the watched channel's unit ('' if unknown)."""
    kind = MONITOR_ALARM_GROUPS[alarm_group(indicator)][0]
    return channel_unit if kind == 'signal' else '1'


@dataclass(frozen=True)
class MonitorConfig:
    """A validated set of monitor parameters (build it with :meth:`from_params`)."""

    channel: str = 'pinion_y_accel'
    watched_gear: str = 'pinion'
    pinion_teeth: int = 30
    gear_teeth: int = 25
    window_revs: int = 10
    update_revs: int = 5
    points_per_rev: int = 2048
    harmonics: tuple[int, ...] = (1, 2, 3, 4)
    ser_harmonic: int = 1
    tsa_angle: str = 'once_per_rev'
    n_sidebands: int = 6
    n_shaft_orders: int = 2
    baseline_revs: int = 100
    stale_after_s: float = 2.0
    diagnostics_period_s: float = 1.0
    bad_input_hold_s: float = 5.0
    max_loss_fraction: float = 0.01
    loss_window_s: float = 10.0
    min_speed_rpm: float = 30.0
    hardware_id: str = ''
    use_fqn: bool = True
    alarms: Mapping[str, Mapping[str, Any]] = dataclasses.field(
        default_factory=lambda: _default_alarms())

    @classmethod
    def from_params(cls, values: Mapping[str, Any] | None = None,
                    changed: set[str] | None = None) -> MonitorConfig:
        """
        Defaults, then ``values``; each checked, then their consistency.

        Raises ParameterError naming a parameter (when the rule involves several, the one
        in ``changed`` if any, so a rejected update names what the user just set).
        """
        v = monitor_defaults()
        for name, value in (values or {}).items():
            if name in MONITOR_PARAMS:
                v[name] = check_param(name, value)
        alarms = {g: {f: v[f'alarms.{g}.{f}'] for f in _ALARM_FIELDS}
                  for g in MONITOR_ALARM_GROUPS}
        cfg = cls(channel=v['channel'], watched_gear=v['watched_gear'],
                  pinion_teeth=v['pinion_teeth'], gear_teeth=v['gear_teeth'],
                  window_revs=v['window_revs'], update_revs=v['update_revs'],
                  points_per_rev=v['points_per_rev'], harmonics=tuple(v['harmonics']),
                  ser_harmonic=v['ser_harmonic'], tsa_angle=v['tsa_angle'],
                  n_sidebands=v['n_sidebands'], n_shaft_orders=v['n_shaft_orders'],
                  baseline_revs=v['baseline_revs'], stale_after_s=v['stale_after_s'],
                  diagnostics_period_s=v['diagnostics_period_s'],
                  bad_input_hold_s=v['bad_input_hold_s'],
                  max_loss_fraction=v['max_loss_fraction'], loss_window_s=v['loss_window_s'],
                  min_speed_rpm=v['min_speed_rpm'],
                  hardware_id=v['hardware_id'], use_fqn=v['diagnostic_updater.use_fqn'],
                  alarms=alarms)
        cfg._check(changed or set())
        return cfg

    def _check(self, changed: set[str]) -> None:
        def pick(*names: str) -> str:
            return next((n for n in names if n in changed), names[0])

        teeth_name = f'{self.watched_gear}_teeth'
        z = self.teeth
        if self.update_revs > self.window_revs:
            raise ParameterError(pick('update_revs', 'window_revs'),
                                 f'update_revs ({self.update_revs}) must not exceed '
                                 f'window_revs ({self.window_revs})')
        if 2 * self.n_sidebands >= z:
            raise ParameterError(pick('n_sidebands', teeth_name),
                                 f'{self.n_sidebands} sidebands a side overlap those of the '
                                 f'next mesh harmonic ({teeth_name} = {z}); at most '
                                 f'{(z - 1) // 2}')
        if self.n_shaft_orders >= z - self.n_sidebands:
            raise ParameterError(pick('n_shaft_orders', 'n_sidebands', teeth_name),
                                 f'shaft orders 1..{self.n_shaft_orders} reach the sidebands '
                                 f'of the mesh order {z}')
        top = max(self.harmonics) * z + self.n_sidebands
        if top >= self.points_per_rev // 2:
            raise ParameterError(pick('harmonics', 'points_per_rev', 'n_sidebands', teeth_name),
                                 f'shaft order {top} (harmonic {max(self.harmonics)} + '
                                 f'{self.n_sidebands} sidebands) is not below the TSA '
                                 f'Nyquist order points_per_rev / 2 = {self.points_per_rev // 2}')
        top = self.ser_harmonic * z + min(self.n_sidebands, 6)
        if top >= self.points_per_rev // 2:
            raise ParameterError(pick('ser_harmonic', 'points_per_rev', teeth_name),
                                 f'the SER of harmonic {self.ser_harmonic} reaches shaft '
                                 f'order {top}, not below the TSA Nyquist order '
                                 f'points_per_rev / 2 = {self.points_per_rev // 2}')
        for name in indicator_names(self.harmonics):
            try:
                self.threshold_spec(name)
            except SpecError as err:
                g = alarm_group(name)
                field = {'deadband': 'deadband_fraction'}.get(err.field, err.field)
                if field not in _ALARM_FIELDS:
                    field = 'warn'
                param = f'alarms.{g}.{field}'
                if field in ('warn', 'error'):
                    param = pick(param, f'alarms.{g}.warn', f'alarms.{g}.error',
                                 f'alarms.{g}.mode')
                raise ParameterError(param, err.reason) from None

    @property
    def teeth(self) -> int:
        """Teeth of the wheel on the watched shaft (its mesh order)."""
        return self.pinion_teeth if self.watched_gear == 'pinion' else self.gear_teeth

    @property
    def other_teeth(self) -> int:
        return self.gear_teeth if self.watched_gear == 'pinion' else self.pinion_teeth

    @property
    def shaft_channel(self) -> str:
        """Name of the shaft angle channel (``pinion_angle`` or ``gear_angle``)."""
        return f'{self.watched_gear}_angle'

    @property
    def baseline_windows(self) -> int:
        """Return the number of indicator updates that form the baseline."""
        return max(1, math.ceil(self.baseline_revs / self.update_revs))

    def structure(self) -> tuple:
        """Return what the windows, indicator set and baselines depend on (a change rebuilds)."""
        return (self.channel, self.watched_gear, self.teeth, self.window_revs,
                self.update_revs, self.points_per_rev, self.harmonics, self.n_sidebands,
                self.n_shaft_orders, self.ser_harmonic, self.tsa_angle)

    def threshold_spec(self, indicator: str) -> ThresholdSpec | None:
        """Return the alarm spec of an indicator, None when its group is 'disabled'."""
        a = self.alarms[alarm_group(indicator)]
        if a['mode'] == 'disabled':
            return None
        return ThresholdSpec(
            name=indicator, warn=float(a['warn']), error=float(a['error']),
            mode='absolute' if a['mode'] == 'absolute' else 'relative',
            basis='sigma' if a['mode'] == 'sigma' else 'factor', direction='above',
            deadband=float(a['deadband_fraction']), deadband_mode='fraction',
            hold_s=float(a['hold_s']), stale_after_s=float(self.stale_after_s),
            baseline_windows=self.baseline_windows)


def transition_text(tr: Any, channel_unit: str) -> tuple[str, str]:
    """
    Return (message, unit) of an alarm transition, as the monitor publishes it.

    ``'<check>: <from> -> <to> (<reason>), value V U, limit L U'`` (value and limit only
    when finite); the unit is the indicator's ('' for the input check and for ratios).
    """
    from .monitor import Monitor
    u = '' if tr.name == Monitor.INPUT else indicator_unit(tr.name, channel_unit)
    u = '' if u == '1' else u
    text = f'{tr.name}: {tr.from_level.name} -> {tr.to_level.name} ({tr.reason})'
    if math.isfinite(tr.value):
        text += f', value {tr.value:.6g}{" " + u if u else ""}'
    if math.isfinite(tr.limit):
        text += f', limit {tr.limit:.6g}{" " + u if u else ""}'
    return text, u
