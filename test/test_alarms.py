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
Tests of gear_vib_sim.signal_processing.alarms.

Hold times, hysteresis, transitions, STALE, baselines, specs.

Boundaries are probed a hair (1e-6 s or 1e-6 units) on each side of the documented rule.
"""
import math

from gear_vib_sim.physics.params import ParameterError
from gear_vib_sim.signal_processing.alarms import (AlarmBank, BaselineLearner, IndicatorAlarm,
                                                   Level, SpecError, ThresholdSpec, Transition)
import pytest

EPS = 1e-6


def alarm(**kw) -> IndicatorAlarm:
    kw.setdefault('name', 'fm4')
    return IndicatorAlarm(ThresholdSpec(**kw))


def feed(a: IndicatorAlarm, samples) -> list[Transition]:
    out = []
    for t, v in samples:
        level, tr = a.update(v, t)
        assert level == a.level
        if tr is not None:
            out.append(tr)
    return out


# -- hold time -------------------------------------------------------------------------
def test_value_above_limit_for_slightly_less_than_hold_raises_nothing():
    a = alarm(warn=5.0, error=8.0, hold_s=2.0)
    assert a.update(6.0, 10.0) == (Level.OK, None)
    assert a.update(6.0, 12.0 - EPS) == (Level.OK, None)
    assert a.update(4.0, 12.5) == (Level.OK, None)          # dropped out: timer restarts
    assert a.update(6.0, 13.0)[0] == Level.OK
    assert a.update(6.0, 15.0 - EPS)[0] == Level.OK


def test_value_above_limit_for_slightly_more_than_hold_raises():
    a = alarm(warn=5.0, error=8.0, hold_s=2.0)
    a.update(5.0, 10.0)                                      # set when value >= limit
    level, tr = a.update(5.5, 12.0 + EPS)
    assert level == Level.WARN
    assert (tr.from_level, tr.to_level, tr.t, tr.value, tr.limit, tr.reason) == (
        Level.OK, Level.WARN, 12.0 + EPS, 5.5, 5.0, 'raise')


def test_each_level_has_its_own_hold_and_error_can_come_directly():
    a = alarm(warn=5.0, error=8.0, hold_s=1.0)
    trs = feed(a, [(0.0, 9.0), (0.5, 9.0), (1.0 + EPS, 9.0)])
    assert [(t.from_level, t.to_level) for t in trs] == [(Level.OK, Level.ERROR)]
    b = alarm(warn=5.0, error=8.0, hold_s=1.0)
    trs = feed(b, [(0.0, 6.0), (0.5, 9.0), (1.0, 9.0), (1.5 - EPS, 9.0), (1.5, 9.0)])
    assert [(t.t, t.to_level) for t in trs] == [(1.0, Level.WARN), (1.5, Level.ERROR)]


def test_zero_hold_raises_at_once():
    a = alarm(warn=1.0)
    assert a.update(0.999, 0.0)[0] == Level.OK
    assert a.update(1.0, 0.1)[0] == Level.WARN


# -- hysteresis ------------------------------------------------------------------------
def test_hysteresis_absolute_deadband_boundaries():
    a = alarm(warn=5.0, deadband=0.5)
    assert a.update(4.9, 0.0)[0] == Level.OK       # inside the deadband: no raise either
    assert a.update(5.0, 1.0)[0] == Level.WARN
    assert a.update(4.5 + EPS, 2.0) == (Level.WARN, None)
    level, tr = a.update(4.5 - EPS, 3.0)
    assert level == Level.OK
    assert (tr.reason, tr.limit, tr.from_level, tr.to_level) == (
        'clear', pytest.approx(4.5), Level.WARN, Level.OK)


def test_hysteresis_fraction_deadband_and_error_steps_down_to_warn():
    a = alarm(warn=4.0, error=10.0, deadband=0.1, deadband_mode='fraction')
    feed(a, [(0.0, 11.0)])
    assert a.level == Level.ERROR
    assert a.update(9.0 + EPS, 1.0)[0] == Level.ERROR     # clears below 10 - 1.0
    assert a.update(9.0 - EPS, 2.0)[0] == Level.WARN
    assert a.update(3.6 + EPS, 3.0)[0] == Level.WARN      # clears below 4 - 0.4
    assert a.update(3.6 - EPS, 4.0)[0] == Level.OK


def test_direction_below():
    a = alarm(warn=2.0, error=1.0, direction='below', deadband=0.25)
    assert a.update(2.0 + EPS, 0.0)[0] == Level.OK
    assert a.update(2.0, 1.0)[0] == Level.WARN
    assert a.update(0.5, 2.0)[0] == Level.ERROR
    assert a.update(1.25 - EPS, 3.0)[0] == Level.ERROR
    assert a.update(1.25 + EPS, 4.0)[0] == Level.WARN
    assert a.update(2.25 + EPS, 5.0)[0] == Level.OK


def test_clear_hold_delays_clearing():
    a = alarm(warn=5.0, clear_hold_s=1.0)
    feed(a, [(0.0, 6.0)])
    assert a.update(1.0, 1.0)[0] == Level.WARN
    assert a.update(1.0, 2.0 - EPS)[0] == Level.WARN
    assert a.update(1.0, 2.0)[0] == Level.OK


# -- transitions -----------------------------------------------------------------------
def test_exactly_one_transition_per_level_change():
    a = alarm(warn=3.0, error=6.0, deadband=0.5, hold_s=0.25)
    values = [1, 4, 4, 4, 4, 4, 7, 7, 7, 7, 7, 7, 5.8, 5.8, 5.4, 5.4, 2, 2, 2, 8, 8, 8, 8, 1]
    levels = [Level.OK]
    transitions = []
    for i, v in enumerate(values):
        level, tr = a.update(v, 0.1 * i)
        if tr is not None:
            transitions.append(tr)
        levels.append(level)
    changes = [(x, y) for x, y in zip(levels, levels[1:]) if x != y]
    assert [(t.from_level, t.to_level) for t in transitions] == changes
    assert changes == [(Level.OK, Level.WARN), (Level.WARN, Level.ERROR),
                       (Level.ERROR, Level.WARN), (Level.WARN, Level.OK),
                       (Level.OK, Level.ERROR), (Level.ERROR, Level.OK)]
    assert all(t.name == 'fm4' and t.from_level != t.to_level for t in transitions)


# -- non-finite values and STALE -------------------------------------------------------
def test_nan_and_inf_are_no_data():
    a = alarm(warn=5.0, hold_s=1.0)
    assert a.update(6.0, 0.0) == (Level.OK, None)
    for bad in (math.nan, math.inf, -math.inf, None, 'x'):
        assert a.update(bad, 0.5) == (Level.OK, None)
    assert a.update(6.0, 1.2)[0] == Level.OK     # the nan broke the continuous hold
    assert a.update(6.0, 2.2)[0] == Level.WARN
    assert a.update(math.nan, 3.0) == (Level.WARN, None)   # and does not clear
    assert a.n_invalid == 6


def test_stale_after_timeout_and_recovery():
    a = alarm(warn=5.0, stale_after_s=1.0)
    a.update(1.0, 0.0)
    assert a.check(1.0) == (Level.OK, None)        # not more than the timeout yet
    level, tr = a.check(1.0 + EPS)
    assert level == Level.STALE and (tr.from_level, tr.to_level, tr.reason) == (
        Level.OK, Level.STALE, 'stale')
    assert a.check(5.0) == (Level.STALE, None)      # once
    assert a.update(math.nan, 5.5) == (Level.STALE, None)
    level, tr = a.update(1.0, 6.0)
    assert level == Level.OK and (tr.from_level, tr.to_level, tr.reason) == (
        Level.STALE, Level.OK, 'recover')
    assert a.check(6.9) == (Level.OK, None)


def test_only_nans_go_stale():
    a = alarm(warn=5.0, stale_after_s=1.0)
    a.update(1.0, 0.0)
    for t in (0.3, 0.6, 0.9, 1.2):
        a.update(math.nan, t)
    assert a.check(1.2)[0] == Level.STALE


def test_stale_without_any_input_counts_from_first_call():
    a = alarm(warn=5.0, stale_after_s=2.0)
    assert a.check(100.0) == (Level.OK, None)
    assert a.check(102.0 + EPS)[0] == Level.STALE


def test_recovery_keeps_the_alarm_if_the_value_still_holds_it():
    a = alarm(warn=5.0, error=8.0, deadband=1.0, hold_s=1.0, stale_after_s=2.0)
    feed(a, [(0.0, 9.0), (1.0, 9.0)])
    assert a.level == Level.ERROR
    assert a.check(3.5)[0] == Level.STALE
    level, tr = a.update(7.5, 4.0)                   # within the ERROR deadband
    assert level == Level.ERROR and tr.reason == 'recover'
    b = alarm(warn=5.0, error=8.0, hold_s=1.0, stale_after_s=2.0)
    feed(b, [(0.0, 6.0), (1.0, 6.0)])
    assert b.level == Level.WARN
    b.check(3.5)
    assert b.update(9.0, 4.0)[0] == Level.WARN       # higher than before: hold again
    assert b.update(9.0, 5.0)[0] == Level.ERROR


# -- baselines -------------------------------------------------------------------------
def test_baseline_learner_median_mad_freeze_and_reset():
    b = BaselineLearner(9)
    for v in [5, 1, 9, 3, 7, 2, 8, 4, math.nan]:
        assert not b.add(v)
    assert math.isnan(b.median)
    assert b.add(6)
    assert (b.median, b.mad) == (5.0, 2.0)          # |v - 5| = 0,1,1,2,2,3,3,4,4
    assert b.sigma == pytest.approx(1.4826 * 2.0)
    b.add(1000.0)
    assert b.median == 5.0
    b.reset()
    assert not b.frozen and math.isnan(b.median)


def test_relative_factor_thresholds():
    a = alarm(warn=1.5, error=3.0, mode='relative', basis='factor', baseline_windows=4)
    for i, v in enumerate([2.0, 2.2, 1.8, 2.0]):
        assert a.update(100.0 if i == 0 else v, i)[0] == Level.OK   # learning: no alarm
    assert a.baseline.median == pytest.approx(2.1)
    assert a.limit(Level.WARN) == pytest.approx(1.5 * 2.1)
    assert a.update(1.5 * 2.1 - EPS, 10.0)[0] == Level.OK
    assert a.update(1.5 * 2.1 + EPS, 11.0)[0] == Level.WARN
    assert a.update(3.0 * 2.1 + EPS, 12.0)[0] == Level.ERROR


def test_relative_sigma_thresholds_with_floor():
    a = alarm(warn=3.0, mode='relative', basis='sigma', baseline_windows=5)
    for i, v in enumerate([10.0, 11.0, 9.0, 10.5, 9.5]):
        a.update(v, i)
    # median 10, MAD 0.5, sigma = 0.7413
    assert a.limit(Level.WARN) == pytest.approx(10.0 + 3 * 1.4826 * 0.5)
    c = alarm(warn=3.0, mode='relative', basis='sigma', baseline_windows=3)
    for i in range(3):
        c.update(4.0, i)                             # constant baseline: MAD = 0
    assert c.limit(Level.WARN) == pytest.approx(4.0 + 3 * 0.01 * 4.0)
    assert c.update(4.0 + 1e-9, 5.0)[0] == Level.OK


# -- specs at runtime ------------------------------------------------------------------
@pytest.mark.parametrize('changes, field', [
    ({'warn': math.nan}, 'warn'),
    ({'warn': 'high'}, 'warn'),
    ({'error': 1.0}, 'error'),                       # below warn
    ({'warn': None, 'error': None}, 'warn'),
    ({'hold_s': -1.0}, 'hold_s'),
    ({'clear_hold_s': math.inf}, 'clear_hold_s'),
    ({'deadband': -0.1}, 'deadband'),
    ({'deadband': 1.0, 'deadband_mode': 'fraction'}, 'deadband'),
    ({'mode': 'sometimes'}, 'mode'),
    ({'basis': 'gut'}, 'basis'),
    ({'direction': 'sideways'}, 'direction'),
    ({'stale_after_s': 0.0}, 'stale_after_s'),
    ({'baseline_windows': 0}, 'baseline_windows'),
    ({'baseline_windows': 2.5}, 'baseline_windows'),
    ({'mode': 'relative', 'warn': -1.0, 'error': 2.0}, 'warn'),
    ({'no_such': 1}, 'no_such'),
    ({'name': 'other'}, 'name'),
])
def test_invalid_spec_rejected_with_reason_and_old_spec_kept(changes, field):
    a = alarm(warn=5.0, error=8.0, hold_s=0.0)
    old = a.spec
    with pytest.raises(ValueError) as info:
        a.set_spec(changes)
    assert isinstance(info.value, SpecError) and isinstance(info.value, ParameterError)
    assert info.value.field == field
    assert str(info.value).startswith(field + ':')
    assert a.spec is old
    assert a.update(6.0, 0.0)[0] == Level.WARN       # still the old thresholds


def test_valid_runtime_change_applies_from_next_update():
    a = alarm(warn=5.0)
    assert a.update(6.0, 0.0)[0] == Level.WARN
    new = a.set_spec({'warn': 7.0, 'hold_s': 1})
    assert new.warn == 7.0 and new.hold_s == 1.0 and a.spec is new
    assert a.level == Level.WARN
    assert a.update(6.0, 1.0)[0] == Level.OK
    with pytest.raises(SpecError):
        ThresholdSpec(name='x', warn=2.0, error=1.0)


def test_alarm_bank():
    bank = AlarmBank([ThresholdSpec('fm4', warn=4.0, error=6.0),
                      ThresholdSpec('rms', warn=1.0, stale_after_s=1.0)])
    trs = bank.update({'fm4': 5.0, 'rms': 0.5, 'unwatched': 99.0}, 0.0)
    assert [(t.name, t.to_level) for t in trs] == [('fm4', Level.WARN)]
    assert [t.name for t in bank.check(1.5)] == ['rms']     # fm4 has no stale timeout
    assert bank.levels() == {'fm4': Level.WARN, 'rms': Level.STALE}
    with pytest.raises(SpecError):
        bank.set_spec('nope', {'warn': 1.0})
    bank.set_spec('rms', {'warn': 2.0})
    assert bank['rms'].spec.warn == 2.0
