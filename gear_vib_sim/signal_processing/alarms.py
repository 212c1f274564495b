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
Alarm logic for gear condition indicators: thresholds, baselines, state machines.

One :class:`IndicatorAlarm` watches one indicator (FM4, NA4, RMS, ...): it turns a stream of
``(value, t)`` into a level OK / WARN / ERROR, with

* two limits (``warn``, ``error``), absolute or relative to a baseline learned from the
  first windows of healthy operation (:class:`BaselineLearner`: median and MAD);
* direction: alarm when the value is above the limit (the usual case) or below it;
* a hold time (the limit must be met continuously that long before the level is raised),
  optionally a clearing hold, and a hysteresis deadband for clearing;
* a STALE level when no valid value came for ``stale_after_s`` seconds (:meth:`check`);
* a :class:`Transition` record returned exactly once per level change;
* runtime changes of the whole spec, validated first (:meth:`IndicatorAlarm.set_spec`).

:class:`AlarmBank` holds one alarm per indicator.  Practice behind the defaults:
``docs/monitor.md``, section "Alarm logic".

Levels are an IntEnum whose values match diagnostic_msgs/DiagnosticStatus (OK 0, WARN 1,
ERROR 2, STALE 3), so a node can copy them into a message; no ROS import here.  Times are
seconds on any monotonic clock (ROS time, sample time): the module never reads a clock.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from enum import IntEnum
import math
from typing import Any, Iterable, Mapping

import numpy as np

from ..physics.params import ParameterError

__all__ = [
    'Level', 'SpecError', 'ThresholdSpec', 'BaselineLearner', 'Transition', 'IndicatorAlarm',
    'AlarmBank', 'MAD_TO_SIGMA',
]

MAD_TO_SIGMA = 1.4826
"""Robust sigma = 1.4826 * MAD (consistent with the standard deviation for Gaussian data)."""

_NAN = float('nan')


class Level(IntEnum):
    """Alarm level; values as in diagnostic_msgs/DiagnosticStatus."""

    OK = 0
    WARN = 1
    ERROR = 2
    STALE = 3


class SpecError(ParameterError):
    """An invalid threshold spec; ``field`` (also ``name``) is the offending field."""

    def __init__(self, field: str, reason: str):
        super().__init__(field, reason)
        self.field = field


_MODES = ('absolute', 'relative')
_BASES = ('factor', 'sigma')
_DIRECTIONS = ('above', 'below')
_DEADBAND_MODES = ('absolute', 'fraction')


def _number(field: str, value: Any, allow_none: bool = False) -> float | None:
    if value is None and allow_none:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise SpecError(field, f'must be a number, got {value!r}')
    value = float(value)
    if not math.isfinite(value):
        raise SpecError(field, f'must be finite, got {value!r}')
    return value


@dataclass(frozen=True)
class ThresholdSpec:
    """
    Thresholds and timing of one indicator's alarm.  Validated on construction.

    Limits (``warn``, ``error``; either may be None, not both):

    * ``mode='absolute'``: the limits are values of the indicator.
    * ``mode='relative'``: the limits come from a baseline learned over the first
      ``baseline_windows`` valid values (median ``m``, ``sigma = 1.4826 MAD``):
      ``basis='factor'``: limit = ``warn * m`` (e.g. 1.5 for 1.5x the healthy value;
      meant for positive indicators); ``basis='sigma'``: limit = ``m + warn * sigma``
      (``m - warn * sigma`` for ``direction='below'``), with sigma floored at
      ``min_sigma_fraction * |m|`` so that a constant baseline (noise-free simulation,
      MAD = 0) does not alarm on a rounding error.  No alarm is raised while learning.

    ``direction='above'``: a level is set when value >= limit and cleared when value <
    limit - deadband; ``'below'``: set when value <= limit, cleared when value > limit +
    deadband.  ERROR must be at least as severe as WARN (above: error >= warn; below:
    error <= warn, in the sigma basis the multiplier error >= warn).

    ``deadband``: in indicator units (``deadband_mode='absolute'``) or as a fraction of the
    limit's magnitude (``'fraction'``, < 1), per level.

    ``hold_s``: a level is raised only when its set condition held at every update for at
    least ``hold_s`` (first update meeting it at t0, raised at the first update with
    t - t0 >= hold_s).  ``clear_hold_s`` (default 0: clear at once; the deadband already
    stops chatter): a level is lowered only after its hold condition failed that long.

    ``stale_after_s``: STALE when no valid value came for more than this (None: never).
    """

    name: str
    warn: float | None = None
    error: float | None = None
    mode: str = 'absolute'
    basis: str = 'factor'
    direction: str = 'above'
    deadband: float = 0.0
    deadband_mode: str = 'absolute'
    hold_s: float = 0.0
    clear_hold_s: float = 0.0
    stale_after_s: float | None = None
    baseline_windows: int = 20
    min_sigma_fraction: float = 0.01

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise SpecError('name', f'must be a non-empty string, got {self.name!r}')
        for f, choices in (('mode', _MODES), ('basis', _BASES), ('direction', _DIRECTIONS),
                           ('deadband_mode', _DEADBAND_MODES)):
            if getattr(self, f) not in choices:
                raise SpecError(f, f'must be one of {", ".join(choices)}, '
                                   f'got {getattr(self, f)!r}')
        warn = _number('warn', self.warn, allow_none=True)
        error = _number('error', self.error, allow_none=True)
        if warn is None and error is None:
            raise SpecError('warn', 'at least one of warn and error must be set')
        relative_factor = self.mode == 'relative' and self.basis == 'factor'
        multiplier = self.mode == 'relative' and self.basis == 'sigma'
        for f, v in (('warn', warn), ('error', error)):
            if v is not None and relative_factor and v <= 0.0:
                raise SpecError(f, f'a factor of the baseline must be > 0, got {v!r}')
            if v is not None and multiplier and v < 0.0:
                raise SpecError(f, f'a number of sigmas must be >= 0, got {v!r}')
        if warn is not None and error is not None:
            higher = self.direction == 'above' or multiplier
            if higher and error < warn:
                raise SpecError('error', f'must be >= warn ({warn!r}), got {error!r}')
            if not higher and error > warn:
                raise SpecError('error', f'must be <= warn ({warn!r}) for direction '
                                         f"'below', got {error!r}")
        deadband = _number('deadband', self.deadband)
        if deadband < 0.0:
            raise SpecError('deadband', f'must be >= 0, got {deadband!r}')
        if self.deadband_mode == 'fraction' and deadband >= 1.0:
            raise SpecError('deadband', f'a fraction of the limit must be < 1, got {deadband!r}')
        for f in ('hold_s', 'clear_hold_s', 'min_sigma_fraction'):
            v = _number(f, getattr(self, f))
            if v < 0.0:
                raise SpecError(f, f'must be >= 0, got {v!r}')
            object.__setattr__(self, f, v)
        stale = _number('stale_after_s', self.stale_after_s, allow_none=True)
        if stale is not None and stale <= 0.0:
            raise SpecError('stale_after_s', f'must be > 0 (or None: never), got {stale!r}')
        n = self.baseline_windows
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise SpecError('baseline_windows', f'must be an integer >= 1, got {n!r}')
        object.__setattr__(self, 'warn', warn)
        object.__setattr__(self, 'error', error)
        object.__setattr__(self, 'deadband', deadband)
        object.__setattr__(self, 'stale_after_s', stale)
        object.__setattr__(self, 'baseline_windows', int(n))

    def with_changes(self, changes: Mapping[str, Any]) -> ThresholdSpec:
        """
        Return a new, validated spec with some fields changed (no side effects).

        Raises :class:`SpecError` naming the field for an unknown field, a name change or
        a bad value.  Suitable for a ROS on-set-parameters callback (validate only).
        """
        fields = {f.name for f in dataclasses.fields(self)}
        for key in changes:
            if key not in fields:
                known = ', '.join(sorted(fields))
                raise SpecError(key, f'no such threshold field (known: {known})')
        if 'name' in changes and changes['name'] != self.name:
            raise SpecError('name', f'cannot rename alarm {self.name!r}')
        return dataclasses.replace(self, **dict(changes))


class BaselineLearner:
    """
    Learn a healthy baseline: the first ``n_windows`` valid values, then frozen.

    Frozen statistics: ``median``, ``mad`` (median absolute deviation from the median) and
    ``sigma = 1.4826 * mad``; ``nan`` while learning.  Non-finite values are ignored.
    :meth:`reset` learns again; :meth:`load` restores a stored baseline.
    """

    def __init__(self, n_windows: int = 20):
        self.n_windows = int(n_windows)
        if self.n_windows < 1:
            raise ValueError(f'n_windows must be >= 1, got {n_windows}')
        self.reset()

    def reset(self) -> None:
        self._values: list[float] = []
        self.median = _NAN
        self.mad = _NAN
        self.frozen = False

    @property
    def n_values(self) -> int:
        return len(self._values)

    @property
    def sigma(self) -> float:
        return MAD_TO_SIGMA * self.mad

    def add(self, value: float) -> bool:
        """Add a value while learning; return True once (and while) frozen."""
        if self.frozen:
            return True
        value = float(value)
        if math.isfinite(value):
            self._values.append(value)
        if len(self._values) >= self.n_windows:
            v = np.asarray(self._values)
            self.load(float(np.median(v)), float(np.median(np.abs(v - np.median(v)))))
        return self.frozen

    def load(self, median: float, mad: float) -> None:
        """Freeze at a given baseline (e.g. one stored at commissioning)."""
        if not (math.isfinite(median) and math.isfinite(mad) and mad >= 0.0):
            raise ValueError(f'baseline needs a finite median and MAD >= 0, got {median}, {mad}')
        self.median, self.mad, self.frozen = float(median), float(mad), True
        self._values = []


@dataclass(frozen=True)
class Transition:
    """
    One level change of one alarm.

    ``reason``: ``'raise'`` (``limit`` = the set limit of the new level), ``'clear'``
    (``limit`` = the clearing threshold, limit -/+ deadband, of the level left), ``'stale'``
    and ``'recover'`` (``value`` and ``limit`` nan for 'stale').
    """

    name: str
    from_level: Level
    to_level: Level
    t: float
    value: float
    limit: float
    reason: str


class IndicatorAlarm:
    """
    The alarm state machine of one indicator (see :class:`ThresholdSpec`).

    :meth:`update` and :meth:`check` return ``(level, transition)``, ``transition`` being
    a :class:`Transition` exactly when the level changed, else None.

    Rules that the spec does not state:

    * Levels escalate directly: a value beyond the error limit for the hold time goes
      OK -> ERROR in one transition; each level has its own hold timer, so WARN may come
      first if its limit was crossed earlier.
    * A non-finite value (nan, inf, or anything float() rejects) is "no data": the level
      is kept, no transition, the hold timers restart (a raise needs continuous valid
      evidence), and it does not count as input for the STALE timeout.  A non-finite time
      stamp is ignored the same way (without touching the timers).
    * A gap longer than ``stale_after_s`` between valid values, or time going backwards,
      also restarts the hold timers.
    * STALE (from :meth:`check`) remembers the level before it.  The first valid value
      afterwards recovers at once to the highest level up to that remembered one which the
      value still holds (with hysteresis), so a gap neither clears an alarm nor confirms a
      new one; going higher needs the hold time again.
    * Before any input, the STALE timeout runs from the first call of :meth:`check` or
      :meth:`update` (or from ``t_start``).
    * In relative mode nothing is evaluated while the baseline is learning (level kept).
    * A spec change keeps the level and restarts the hold timers; it applies from the
      next update.  Changing ``baseline_windows`` or the mode resets the baseline.
    """

    def __init__(self, spec: ThresholdSpec, t_start: float | None = None):
        if not isinstance(spec, ThresholdSpec):
            raise TypeError('spec must be a ThresholdSpec')
        self.spec = spec
        self.baseline = BaselineLearner(spec.baseline_windows)
        self.level = Level.OK
        self._pre_stale = Level.OK
        self._since: dict[Level, float | None] = {Level.WARN: None, Level.ERROR: None}
        self._drop_since: float | None = None
        self._t_last: float | None = None
        self._t_valid: float | None = t_start
        self.last_value = _NAN
        self.n_invalid = 0

    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def learning(self) -> bool:
        """Return True while a relative spec waits for its baseline."""
        return self.spec.mode == 'relative' and not self.baseline.frozen

    # -- limits ---------------------------------------------------------------------
    def limit(self, level: Level) -> float | None:
        """
        Return the set limit of a level.

        The set limit of WARN or ERROR under the current spec and baseline (None: off).
        """
        s = self.spec
        raw = s.warn if level == Level.WARN else s.error if level == Level.ERROR else None
        if raw is None:
            return None
        if s.mode == 'absolute':
            return raw
        if not self.baseline.frozen:
            return None
        m = self.baseline.median
        if s.basis == 'factor':
            return raw * m
        sigma = max(self.baseline.sigma, s.min_sigma_fraction * abs(m))
        return m + raw * sigma if s.direction == 'above' else m - raw * sigma

    def clear_limit(self, level: Level) -> float | None:
        """Return the threshold below (above, for 'below') which ``level`` clears."""
        lim = self.limit(level)
        if lim is None:
            return None
        s = self.spec
        db = s.deadband if s.deadband_mode == 'absolute' else s.deadband * abs(lim)
        return lim - db if s.direction == 'above' else lim + db

    def _meets(self, value: float, lim: float) -> bool:
        return value >= lim if self.spec.direction == 'above' else value <= lim

    def _held(self, value: float, upto: Level) -> Level:
        """Highest level <= ``upto`` that ``value`` keeps under hysteresis."""
        for lev in (Level.ERROR, Level.WARN):
            if lev <= upto:
                c = self.clear_limit(lev)
                if c is not None and self._meets(value, c):
                    return lev
        return Level.OK

    def _restart_timers(self) -> None:
        self._since = {Level.WARN: None, Level.ERROR: None}
        self._drop_since = None

    # -- input ----------------------------------------------------------------------
    def update(self, value: float, t: float) -> tuple[Level, Transition | None]:
        """Feed one indicator value at time ``t`` (s); see the class docstring."""
        try:
            value = float(value)
        except (TypeError, ValueError):
            value = _NAN
        t = float(t)
        if not math.isfinite(t):            # no usable time stamp: no data either
            self.n_invalid += 1
            return self.level, None
        if self._t_valid is None:
            self._t_valid = t
        if self._t_last is not None and t < self._t_last:
            self._restart_timers()
        self._t_last = t
        self.last_value = value
        if not math.isfinite(value):
            self.n_invalid += 1
            self._restart_timers()
            return self.level, None
        stale = self.spec.stale_after_s
        if stale is not None and t - self._t_valid > stale:
            self._restart_timers()
        self._t_valid = t
        if self.spec.mode == 'relative' and not self.baseline.frozen:
            self.baseline.add(value)
            if self.level == Level.STALE:
                return self._change(self._pre_stale, t, value, _NAN, 'recover')
            return self.level, None
        self._arm(value, t)
        if self.level == Level.STALE:
            target = self._held(value, self._pre_stale)
            lim = self.limit(target) if target > Level.OK else _NAN
            return self._change(target, t, value, _NAN if lim is None else lim, 'recover')
        return self._evaluate(value, t)

    def _arm(self, value: float, t: float) -> None:
        for lev in (Level.WARN, Level.ERROR):
            lim = self.limit(lev)
            if lim is not None and self._meets(value, lim):
                if self._since[lev] is None:
                    self._since[lev] = t
            else:
                self._since[lev] = None

    def _evaluate(self, value: float, t: float) -> tuple[Level, Transition | None]:
        hold = self.spec.hold_s
        raised = Level.OK
        for lev in (Level.ERROR, Level.WARN):
            since = self._since[lev]
            if since is not None and t - since >= hold:
                raised = lev
                break
        target = max(raised, self._held(value, self.level))
        if target > self.level:
            self._drop_since = None
            return self._change(target, t, value, self.limit(target), 'raise')
        if target < self.level:
            if self._drop_since is None:
                self._drop_since = t
            if t - self._drop_since >= self.spec.clear_hold_s:
                lim = self.clear_limit(self.level)
                self._drop_since = None
                return self._change(target, t, value, _NAN if lim is None else lim, 'clear')
            return self.level, None
        self._drop_since = None
        return self.level, None

    def _change(self, to: Level, t: float, value: float, limit: float | None,
                reason: str) -> tuple[Level, Transition | None]:
        if to == self.level:
            return self.level, None
        tr = Transition(self.name, self.level, Level(to), t, value,
                        _NAN if limit is None else float(limit), reason)
        self.level = Level(to)
        return self.level, tr

    def check(self, t_now: float) -> tuple[Level, Transition | None]:
        """Go STALE if no valid value came for more than ``stale_after_s`` before ``t_now``."""
        t_now = float(t_now)
        if self._t_valid is None:
            self._t_valid = t_now
        stale = self.spec.stale_after_s
        if stale is None or self.level == Level.STALE or t_now - self._t_valid <= stale:
            return self.level, None
        self._pre_stale = self.level
        self._restart_timers()
        return self._change(Level.STALE, t_now, _NAN, _NAN, 'stale')

    # -- configuration --------------------------------------------------------------
    def set_spec(self, spec: ThresholdSpec | Mapping[str, Any]) -> ThresholdSpec:
        """
        Replace the spec (a whole :class:`ThresholdSpec` or a mapping of changed fields).

        Validates first: on a bad value raises :class:`SpecError` (a ValueError) whose
        message starts with the field name, and changes nothing.  Returns the new spec.
        """
        if isinstance(spec, ThresholdSpec):
            if spec.name != self.spec.name:
                raise SpecError('name', f'cannot rename alarm {self.spec.name!r}')
            new = spec
        elif isinstance(spec, Mapping):
            new = self.spec.with_changes(spec)
        else:
            raise SpecError('spec', f'expected a ThresholdSpec or a mapping, got {spec!r}')
        old = self.spec
        self.spec = new
        if new.mode != old.mode or new.baseline_windows != old.baseline_windows:
            self.baseline = BaselineLearner(new.baseline_windows)
        self._restart_timers()
        return new

    def reset_baseline(self) -> None:
        """Learn the baseline again from the next ``baseline_windows`` values."""
        self.baseline.reset()


class AlarmBank:
    """One :class:`IndicatorAlarm` per indicator name."""

    def __init__(self, specs: Iterable[ThresholdSpec], t_start: float | None = None):
        self.alarms: dict[str, IndicatorAlarm] = {}
        for s in specs:
            if s.name in self.alarms:
                raise SpecError('name', f'duplicate alarm {s.name!r}')
            self.alarms[s.name] = IndicatorAlarm(s, t_start)

    def __getitem__(self, name: str) -> IndicatorAlarm:
        return self.alarms[name]

    def update(self, values: Mapping[str, float], t: float) -> list[Transition]:
        """Feed the values whose names have an alarm (others are ignored)."""
        out = []
        for name, value in values.items():
            alarm = self.alarms.get(name)
            if alarm is not None:
                tr = alarm.update(value, t)[1]
                if tr is not None:
                    out.append(tr)
        return out

    def check(self, t_now: float) -> list[Transition]:
        """:meth:`IndicatorAlarm.check` for every alarm."""
        return [tr for a in self.alarms.values() if (tr := a.check(t_now)[1]) is not None]

    def levels(self) -> dict[str, Level]:
        return {name: a.level for name, a in self.alarms.items()}

    def set_spec(self, name: str, spec: ThresholdSpec | Mapping[str, Any]) -> ThresholdSpec:
        """Change one alarm's spec (validated; unknown name -> SpecError)."""
        if name not in self.alarms:
            raise SpecError('name', f'no alarm named {name!r}')
        return self.alarms[name].set_spec(spec)
