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
Tests of the monitor's pure core (no ROS).

The monitor's pure core (gear_vib_sim.signal_processing.monitor): parameters, windows and
indicators, input checks, alarm boundaries, STALE, baseline and reconfiguration.  No ROS
here.
"""
import math
from pathlib import Path

from gear_vib_sim.physics.params import ParameterError
from gear_vib_sim.signal_processing import indicators as ind
from gear_vib_sim.signal_processing.alarms import Level
from gear_vib_sim.signal_processing.monitor import BAD_INPUT, InputChecker, Monitor, WindowEngine
from gear_vib_sim.signal_processing.monitor_config import (check_param, indicator_names,
                                                           MONITOR_ALARM_GROUPS, monitor_defaults,
                                                           MONITOR_PARAMS, MONITOR_TABLE,
                                                           MonitorConfig)
from gear_vib_sim.signal_processing.stream import Stamp
import numpy as np
import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
FS = 51200.0
RPM = 2000.0
T0 = 1.7e9                          # ROS-time-like stamps: float64 resolution 0.24 us
LABELS = 'time_s,pinion_angle_rad,pinion_y_accel_mps2'


# -- synthetic streams ---------------------------------------------------------------------
def tone(amps: dict[int, float], noise: float = 0.0, seed: int = 0):
    """x(theta) = sum a_m cos(m theta) (shaft orders m) plus white noise."""
    rng = np.random.default_rng(seed)

    def x(theta):
        out = sum(a * np.cos(m * theta) for m, a in amps.items())
        return out + (rng.normal(0.0, noise, theta.size) if noise else 0.0)
    return x


class Stream:
    """Blocks of (time, pinion angle, signal) as the simulator publishes them."""

    def __init__(self, signal, rpm=RPM, fs=FS, block=1024, t0=T0):
        self.signal, self.fs, self.block = signal, fs, block
        self.omega = rpm / 60.0 * 2 * math.pi
        self.n, self.t0, self.theta = 0, t0, 0.0

    def next(self, n=None, signal=None, rpm=None):  # noqa: A003 (test_monitor_node uses it)
        """Return the next block as a (labels, sizes, strides, offset, flat data) message."""
        n = n or self.block
        if rpm is not None:
            self.omega = rpm / 60.0 * 2 * math.pi
        k = np.arange(n)
        t = self.t0 + (self.n + k) / self.fs
        theta = self.theta + self.omega * k / self.fs
        x = (signal or self.signal)(theta)
        self.theta += self.omega * n / self.fs
        self.n += n
        return message(np.column_stack([t, theta, x]))

    def skip(self, n):
        self.theta += self.omega * n / self.fs
        self.n += n


def message(rows, labels=LABELS):
    rows = np.ascontiguousarray(rows, dtype=float)
    n, c = rows.shape
    return ['samples', labels], [n, c], [n * c, c], 0, rows.ravel()


def feed(mon, msgs, wall=0.0):
    frames, trs = [], []
    for m in msgs:
        u = mon.on_message(*m, wall, wall)
        frames += u.frames
        trs += u.transitions
    return frames, trs


def config(**kw):
    return MonitorConfig.from_params(kw)


def only(check, mode='absolute', warn=1.0, error=5.0, deadband=0.1, hold=0.0, **kw):
    """Return a config with every alarm off except one."""
    p = {f'alarms.{g}.mode': 'disabled' for g in MONITOR_ALARM_GROUPS}
    p.update({f'alarms.{check}.mode': mode, f'alarms.{check}.warn': warn,
              f'alarms.{check}.error': error, f'alarms.{check}.deadband_fraction': deadband,
              f'alarms.{check}.hold_s': hold})
    p.update(kw)
    return MonitorConfig.from_params(p)


# -- parameters ----------------------------------------------------------------------------
def test_config_file_holds_every_default():
    data = yaml.safe_load((ROOT / 'config' / 'monitor.yaml').read_text())

    def flat(tree, prefix=''):          # nested maps are dotted names, as rcl reads them
        for key, value in tree.items():
            if isinstance(value, dict):
                yield from flat(value, f'{prefix}{key}.')
            else:
                yield f'{prefix}{key}', value
    params = dict(flat(data['/**/monitor']['ros__parameters']))
    assert set(params) == set(MONITOR_PARAMS)
    for name, value in params.items():
        spec = MONITOR_TABLE[name]
        assert value == spec.default and type(value) is spec.kind, name
        assert check_param(name, value) == value
    for name in MONITOR_PARAMS:
        assert MONITOR_TABLE[name].description and MONITOR_TABLE[name].unit, name


@pytest.mark.parametrize('name, value, word', [
    ('channel', 3, 'channel'), ('channel', ' ', 'channel'),
    ('watched_gear', 'wheel', 'pinion, gear'), ('alarms.fm4.mode', 'loud', 'disabled, absolute'),
    ('alarms.fm4.mode', True, 'string'),
    ('harmonics', [], 'harmonics'), ('harmonics', [1, 1], 'twice'), ('harmonics', [0], '>= 1'),
    ('harmonics', [1.5], 'integers'), ('window_revs', 0, 'minimum'),
    ('stale_after_s', float('nan'), 'finite'), ('alarms.rms.deadband_fraction', 1.0, 'maximum'),
    ('sample_rate_hz', 1e4, 'not a parameter of the monitor'),
])
def test_check_param_rejects_with_the_name(name, value, word):
    with pytest.raises(ParameterError) as err:
        check_param(name, value)
    assert err.value.name == name and word in str(err.value)


@pytest.mark.parametrize('values, changed, name', [
    ({'update_revs': 11}, {'update_revs'}, 'update_revs'),
    ({'window_revs': 4}, {'window_revs'}, 'window_revs'),
    ({'n_sidebands': 15}, {'n_sidebands'}, 'n_sidebands'),
    ({'pinion_teeth': 12}, {'pinion_teeth'}, 'pinion_teeth'),
    ({'harmonics': [1, 40]}, {'harmonics'}, 'harmonics'),
    ({'points_per_rev': 240}, {'points_per_rev'}, 'points_per_rev'),
    ({'n_shaft_orders': 25}, {'n_shaft_orders'}, 'n_shaft_orders'),
    ({'alarms.fm4.error': 1.2}, {'alarms.fm4.error'}, 'alarms.fm4.error'),
    ({'alarms.fm4.warn': 2.5}, {'alarms.fm4.warn'}, 'alarms.fm4.warn'),
    ({'alarms.fm4.warn': 0.0}, {'alarms.fm4.warn'}, 'alarms.fm4.warn'),
])
def test_inconsistent_sets_name_the_changed_parameter(values, changed, name):
    with pytest.raises(ParameterError) as err:
        MonitorConfig.from_params(values, changed)
    assert err.value.name == name, str(err.value)


def test_defaults_are_consistent_and_relative_to_the_baseline():
    c = MonitorConfig.from_params(monitor_defaults())
    assert c == MonitorConfig()
    assert c.shaft_channel == 'pinion_angle' and c.teeth == 30
    assert c.baseline_windows == math.ceil(c.baseline_revs / c.update_revs)
    names = indicator_names(c.harmonics)
    assert names[-4:] == ['sideband_h1', 'sideband_h2', 'sideband_h3', 'sideband_h4']
    for n in names:
        s = c.threshold_spec(n)
        assert s.mode == 'relative' and s.error >= s.warn and s.hold_s == 3.0
    g = MonitorConfig.from_params({'watched_gear': 'gear'})
    assert g.teeth == 25 and g.shaft_channel == 'gear_angle'


# -- windows and indicators ----------------------------------------------------------------
@pytest.mark.parametrize('block', [1024, 700, 3000])
def test_stream_time_to_update_predicts_the_next_frame(block):
    """
    The predicted stream time to the next update says which block completes it.

    What the node's wake-ups rely on: before each block, the predicted stream time
    to the next update says whether that block completes it.
    """
    eng = WindowEngine(config())
    s = Stream(tone({30: 1.0}), block=block)
    assert eng.stream_time_to_update() is None          # nothing yet
    checked = frames = 0
    for _ in range(400):
        ahead = eng.stream_time_to_update()
        t, a, x = s.next()[4].reshape(-1, 3).T
        frame = eng.push(t, a, x)
        frames += frame is not None
        if ahead is not None:
            checked += 1
            assert (frame is not None) == (ahead <= block / FS + 1e-9), (ahead, frame)
    assert checked > 100 and frames > 10


def test_indicators_of_known_lines():
    """
    Indicators of known spectral lines.

    Mesh 30 (1.0), sidebands 31 (0.2) and 27 (0.1), 2nd harmonic 60 (0.5): every
    indicator has a closed form or equals the core function on the same revolutions.
    """
    amps = {30: 1.0, 31: 0.2, 27: 0.1, 60: 0.5}
    c = config()
    eng = WindowEngine(c)
    s = Stream(tone(amps))
    frames = []
    for _ in range(60):
        t, a, x = s.next()[4].reshape(-1, 3).T
        f = eng.push(t, a, x)
        if f is not None:
            frames.append(f)
    f = frames[-1]
    v = f.values
    assert f.speed_rpm == pytest.approx(RPM, rel=1e-6)
    assert f.t_s - f.t_start_s == pytest.approx(c.window_revs * 60 / RPM, abs=1e-6)
    assert v['rms'] == pytest.approx(math.sqrt(sum(a * a for a in amps.values()) / 2),
                                     rel=1e-6)
    assert v['sideband_h1'] == pytest.approx(0.3, rel=1e-5)
    assert v['ser'] == pytest.approx(0.3, rel=1e-5)
    assert v['sideband_h2'] == pytest.approx(0.0, abs=1e-6)
    assert f.sidebands[0, 6 + 1] == pytest.approx(0.2, rel=1e-5)   # order 31 = 30 + 1
    assert f.sidebands[0, 6 - 3] == pytest.approx(0.1, rel=1e-5)   # order 27 = 30 - 3
    # the TSA of the window's revolutions, computed by the core in one go
    n_rev = int(round(FS * 60 / RPM))
    theta = 2 * math.pi * np.arange(n_rev * c.window_revs) / n_rev
    tsa = ind.tsa_from_angle(tone(amps)(theta), theta, c.points_per_rev).signal
    parts = ind.decompose_tsa(tsa, 30, c.n_shaft_orders)
    assert v['fm0'] == pytest.approx(ind.fm0(tsa, 30), rel=1e-6)
    assert v['residual_rms'] == pytest.approx(ind.rms(parts.residual), rel=1e-5)
    assert v['residual_rms'] == pytest.approx(math.sqrt((0.2 ** 2 + 0.1 ** 2) / 2), rel=1e-5)
    assert v['kurtosis'] == pytest.approx(ind.kurtosis(tone(amps)(theta)), rel=1e-6)
    assert v['crest_factor'] == pytest.approx(ind.crest_factor(tone(amps)(theta)), rel=1e-6)


def test_windows_follow_a_speed_change():
    """
    The windows follow a speed change.

    The signal is locked to the shaft angle: after a change from 2000 to 1400 rpm the
    windows still hold window_revs revolutions and the sideband amplitude is unchanged.
    """
    c = config()
    mon = Monitor(c, 0.0)
    s = Stream(tone({30: 1.0, 31: 0.2}, noise=0.01))
    before, _ = feed(mon, [s.next() for _ in range(50)])
    after, _ = feed(mon, [s.next(rpm=1400.0) for _ in range(80)])
    assert before[-1].speed_rpm == pytest.approx(2000.0, rel=1e-4)
    assert after[-1].speed_rpm == pytest.approx(1400.0, rel=1e-4)
    assert after[-1].t_s - after[-1].t_start_s == pytest.approx(10 * 60 / 1400.0, rel=1e-4)
    assert after[-1].values['sideband_h1'] == pytest.approx(0.2, rel=0.05)
    assert after[-1].values['rms'] == pytest.approx(before[-1].values['rms'], rel=1e-3)
    assert sum(mon.counters.values()) == 0     # a speed change is not bad input
    revs = [f.end_rev for f in after]
    assert set(np.diff(revs)) == {c.update_revs}


def test_one_update_per_update_revs_equals_the_sliding_window():
    """
    One TSA update per update_revs equals the sliding window.

    Feeding the TSA once per update (update_revs 5) gives the same frames as updating
    every revolution, at the same revolutions.
    """
    out = {}
    for hop in (1, 5):
        mon = Monitor(config(update_revs=hop), 0.0)
        s = Stream(tone({30: 1.0, 29: 0.05, 90: 0.3}, noise=0.2, seed=3), block=1000)
        frames, _ = feed(mon, [s.next() for _ in range(160)])
        out[hop] = {f.end_rev: f for f in frames}
    common = sorted(set(out[1]) & set(out[5]))
    assert len(common) >= 15
    for r in common:
        a, b = out[1][r].values, out[5][r].values
        for k in a:
            if k == 'na4':     # its run history holds every update: more of them at hop 1
                continue
            assert b[k] == pytest.approx(a[k], rel=1e-6, abs=1e-9), (r, k)


# -- input checks --------------------------------------------------------------------------
def _fresh():
    mon = Monitor(config(), 0.0)
    s = Stream(tone({30: 1.0, 31: 0.2}, noise=0.05))
    frames, _ = feed(mon, [s.next() for _ in range(30)])
    assert frames and sum(mon.counters.values()) == 0
    return mon, s


def _recovers(mon, s, n=40):
    frames, _ = feed(mon, [s.next() for _ in range(n)])
    assert frames, 'the windows did not recover'
    return frames


@pytest.mark.parametrize('kind', sorted(BAD_INPUT))
def test_each_kind_of_bad_input_is_counted_and_the_windows_recover(kind):
    mon, s = _fresh()
    used = mon.accepted
    if kind == 'layout':
        labels, sizes, strides, off, data = s.next()
        mon.on_message(['samples'], sizes[:1], strides[:1], off, data, 0, 0)
        mon.on_message(labels, [sizes[0], 4], strides, off, data, 0, 0)
    elif kind == 'missing_channel':
        m = s.next()
        mon.on_message(['samples', 'time_s,pinion_angle_rad,gear_y_accel_mps2'], *m[1:],
                       0, 0)
    elif kind == 'non_finite':
        for bad in (math.nan, math.inf):
            m = list(s.next())
            m[4] = m[4].copy()
            m[4][3 * 100 + 2] = bad
            mon.on_message(*m, 0, 0)
    elif kind == 'gap':
        s.skip(512)
        mon.on_message(*s.next(), 0, 0)
    elif kind == 'out_of_order':      # B before A: B shows a gap, then A is late
        older = s.next()
        mon.on_message(*s.next(), 0, 0)
        mon.on_message(*older, 0, 0)
        assert mon.counters['gap'] == 1
        mon.counters['gap'] = 0
    elif kind == 'duplicate':
        m = s.next()
        mon.on_message(*m, 0, 0)
        mon.on_message(*m, 0, 0)
    elif kind == 'sample_rate':
        s.fs = 25600.0
        mon.on_message(*s.next(), 0, 0)
    elif kind == 'angle':
        m = list(s.next())
        rows = m[4].reshape(-1, 3).copy()
        rows[500:, 1] -= 1.0
        mon.on_message(*message(rows), 0, 0)
    expected = 2 if kind in ('layout', 'non_finite') else 1
    assert mon.counters[kind] == expected, mon.counters
    assert sum(mon.counters.values()) == expected
    assert mon.last_bad.startswith(BAD_INPUT[kind])
    # one lost message is a loss rate far below max_loss_fraction, not a WARN
    assert mon.input_level(0.1)[0] == (Level.OK if kind == 'gap' else Level.WARN)
    if kind == 'non_finite':
        assert mon.non_finite_samples == 2
    frames = _recovers(mon, s)
    assert mon.accepted > used
    assert frames[-1].speed_rpm == pytest.approx(RPM, rel=1e-3)
    if kind == 'sample_rate':
        assert mon.checker.sample_rate_hz == pytest.approx(25600.0, rel=1e-5)
    status = mon.statuses(0.1)[0]
    assert dict(status.values)[f'bad input: {BAD_INPUT[kind]} (messages)'] == str(expected)
    feed(mon, [s.next()], wall=6.0)
    assert mon.input_level(6.0)[0] == Level.OK       # bad_input_hold_s (5 s) later


def _stamped(msg, t0_ns, first_index, time_error_s=0.0):
    """
    Return the same message with the stream's exact stamp on dim[0].

    The same message with the stream's exact stamp on dim[0] (and its time column
    shifted by time_error_s, which the stamp overrides).
    """
    labels, sizes, strides, off, data = msg
    data = data.copy()
    data[0::3] += time_error_s
    return [Stamp(t0_ns, first_index, FS).label(), labels[1]], sizes, strides, off, data


def test_the_monitor_takes_sample_times_from_the_stamp():
    """
    The monitor takes sample times from the stamp, not from the time column.

    A stamped stream whose float time column is wrong by up to 4 sample periods
    (alternating) is continuous by its stamp: no gap, no bad input, frames at the stamp's
    times; the same messages without the stamp are gaps and out-of-order messages.
    """
    t0_ns = int(T0 * 1e9)
    s = Stream(tone({30: 1.0}))
    msgs = [s.next() for _ in range(60)]
    stamped = [_stamped(m, t0_ns, 1024 * i, (4 if i % 2 else -4) / FS)
               for i, m in enumerate(msgs)]
    mon = Monitor(config(), 0.0)
    frames, _ = feed(mon, stamped)
    assert sum(mon.counters.values()) == 0 and mon.accepted == 60
    assert frames, 'no indicator update'
    end = frames[-1]
    k_end = 1536 * end.end_rev          # the window ends at a whole revolution: sample k
    assert end.t_s == pytest.approx(T0 + k_end / FS, abs=1e-6)
    raw = Monitor(config(), 0.0)
    feed(raw, [(['samples', m[0][1]], *m[1:]) for m in stamped])
    assert raw.counters['gap'] + raw.counters['out_of_order'] > 0


def test_lost_messages_are_counted_exactly_and_warn_only_as_a_rate():
    """
    Lost messages are counted exactly and warn only as a rate.

    Lost samples come from the stamp's index jump; one lost message (1024 samples) in
    the 10 s loss window (512000 samples at 51.2 kHz) is 0.2 %, below the 1 % limit: OK.
    Five are 0.99 %: still OK; the sixth makes 1.19 %: WARN with the rate in the message;
    it clears once the losses leave the window.
    """
    t0_ns = int(T0 * 1e9)
    s = Stream(tone({30: 1.0}))
    mon = Monitor(config(), 0.0)
    index = 0
    levels = []
    for i in range(40):
        lose = i in (5, 10, 15, 20, 25, 30)
        if lose:
            s.skip(1024)
            index += 1024
        wall = 0.02 * i
        mon.on_message(*_stamped(s.next(), t0_ns, index), wall, wall)
        index += 1024
        levels.append(mon.input_level(wall)[0])
        if lose:
            assert mon.lost_samples == 1024 * (i // 5)
    assert mon.counters['gap'] == 6 and sum(mon.counters.values()) == 6
    assert levels[:30] == [Level.OK] * 30
    assert levels[30:] == [Level.WARN] * 10
    level, text = mon.input_level(0.8)
    assert '1.19 %' in text and 'limit 1 %' in text
    values = dict(mon.statuses(0.8)[0].values)
    assert values['lost samples (total)'] == str(6 * 1024)
    # the window slides on the arrival time: losses at 0.1, 0.2, ..., 0.6 s leave it
    assert mon.loss_fraction(10.05) == pytest.approx(6144 / (6144 + 512000), rel=1e-12)
    assert mon.loss_fraction(10.15) == pytest.approx(5120 / (5120 + 512000), rel=1e-12)
    assert mon.loss_fraction(10.65) == 0.0


def test_a_stream_that_restarts_with_an_earlier_clock_is_taken_after_three_blocks():
    mon, s = _fresh()
    s.n -= 20 * 1024                      # the publisher restarted 20 blocks back
    feed(mon, [s.next() for _ in range(3)])
    assert mon.counters['out_of_order'] == 3 and mon.checker.restarts == 1
    _recovers(mon, s)


def test_checker_distinguishes_a_late_message_from_a_duplicate():
    ck = InputChecker()
    s = Stream(tone({30: 1.0}))
    blocks = [s.next()[4].reshape(-1, 3) for _ in range(4)]
    for b in blocks[:3]:
        assert ck.check(*b.T).accept
    assert ck.check(*blocks[1].T).kinds == ('duplicate',)
    late = blocks[2].copy()
    late[:, 0] -= 300 / FS                 # overlaps the stream without repeating a block
    assert ck.check(*late.T).kinds == ('out_of_order',)
    assert ck.check(*blocks[3].T).accept


def test_a_stopped_shaft_pauses_the_indicators():
    mon, s = _fresh()
    n = mon.updates
    feed(mon, [s.next(rpm=10.0) for _ in range(20)])
    assert mon.updates == n and 'paused' in mon.input_level(0.0)[1]
    assert sum(mon.counters.values()) == 0
    feed(mon, [s.next(rpm=RPM) for _ in range(40)])
    assert mon.updates > n


# -- alarms --------------------------------------------------------------------------------
def _per_rev_stream(levels_rms):
    """
    Return a stream of one message per revolution with a set RMS each.

    One message per revolution (1536 samples at 2000 rpm): a mesh tone whose RMS over
    that revolution is exactly the given value.
    """
    s = Stream(tone({30: 1.0}), block=1536)
    return s, [s.next(signal=tone({30: math.sqrt(2) * r})) for r in levels_rms]


def test_hold_time_at_its_boundary():
    """
    The hold time at its boundary.

    hold 0.285 s = 9.5 revolutions at 2000 rpm: 10 updates at or above the limit span
    0.27 s (not raised), 11 span 0.30 s (raised at the 11th).
    """
    c = only('rms', warn=1.0, error=5.0, hold=0.285, window_revs=1, update_revs=1)
    mon = Monitor(c, 0.0)
    _, msgs = _per_rev_stream([0.5] * 5 + [1.02] * 10 + [0.5] * 5 + [1.02] * 11 + [0.5] * 2)
    out = []
    for i, m in enumerate(msgs):
        u = mon.on_message(*m, 0, 0)
        out += [(i, tr) for tr in u.transitions]
    raised = [(i, tr) for i, tr in out if tr.to_level == Level.WARN]
    assert len(raised) == 1, out
    i, tr = raised[0]
    # the frame of revolution r comes with the message two after it (the once-per-revolution
    # TSA needs the crossing at the end of the next revolution, inside the samples)
    assert i == 5 + 10 + 5 + 11 + 1
    assert tr.reason == 'raise' and tr.limit == 1.0 and tr.value == pytest.approx(1.02)
    first_above = T0 + (5 + 10 + 5 + 1) * 60 / RPM
    assert tr.t - first_above == pytest.approx(10 * 60 / RPM, abs=1e-6)


def test_hysteresis_at_its_boundary():
    """
    Hysteresis at its boundary.

    warn 1.0, deadband 0.1: set at >= 1.0, kept down to 0.9, cleared below 0.9.
    """
    c = only('rms', warn=1.0, error=5.0, deadband=0.1, hold=0.0, window_revs=1,
             update_revs=1)
    mon = Monitor(c, 0.0)
    seq = [0.5, 0.5, 0.99, 1.01, 0.99, 0.91, 0.95, 0.91, 0.89, 0.95, 0.99, 1.01, 0.5, 0.5]
    _, msgs = _per_rev_stream(seq)
    levels, trs = [], []
    for m in msgs:
        u = mon.on_message(*m, 0, 0)
        trs += u.transitions
        for f in u.frames:
            levels.append((round(f.values['rms'], 3), mon.bank['rms'].level))
    want = [(0.5, Level.OK), (0.99, Level.OK), (1.01, Level.WARN), (0.99, Level.WARN),
            (0.91, Level.WARN), (0.95, Level.WARN), (0.91, Level.WARN), (0.89, Level.OK),
            (0.95, Level.OK), (0.99, Level.OK), (1.01, Level.WARN)]
    assert levels[-len(want):] == want
    clear = [t for t in trs if t.reason == 'clear']
    assert len(clear) == 1 and clear[0].limit == pytest.approx(0.9)


def test_stale_on_the_wall_clock_and_recovery_to_the_held_level():
    c = only('rms', warn=1.0, error=5.0, hold=0.0, window_revs=1, update_revs=1,
             stale_after_s=2.0)
    mon = Monitor(c, wall_now=100.0)
    assert mon.tick(101.0, 1.0) == []
    trs = mon.tick(102.5, 2.5)      # no input since the start
    want = {('rms', Level.STALE), ('input', Level.STALE)}
    assert {(t.name, t.to_level) for t in trs} == want
    s, msgs = _per_rev_stream([1.5] * 6)
    feed(mon, msgs, wall=103.0)
    assert mon.bank['rms'].level == Level.WARN
    assert mon.tick(104.9, 4.9) == []
    trs = mon.tick(105.1, 5.1)      # 2.1 s after the last message
    assert [(t.name, t.from_level, t.to_level) for t in trs] == [
        ('rms', Level.WARN, Level.STALE), ('input', Level.OK, Level.STALE)]
    assert trs[0].t == 5.1 and mon.tick(106.0, 6.0) == []     # once per change
    # input again (the same level): input recovers at once, the check at its next value,
    # to the level it held (a gap neither clears nor confirms an alarm)
    _, trs = feed(mon, [s.next(signal=tone({30: math.sqrt(2) * 1.2}))], wall=106.1)
    assert [(t.name, t.to_level) for t in trs] == [('input', Level.OK)]
    _, trs = feed(mon, [s.next(signal=tone({30: math.sqrt(2) * 1.2})) for _ in range(3)],
                  wall=106.2)
    assert [(t.name, t.from_level, t.to_level, t.reason) for t in trs] == [
        ('rms', Level.STALE, Level.WARN, 'recover')]


def test_messages_that_arrive_but_are_unusable_are_an_input_error():
    mon = Monitor(config(stale_after_s=1.0), 0.0)
    s = Stream(tone({30: 1.0}))
    for k in range(30):
        m = s.next()
        mon.on_message(['samples', 'time_s,pinion_angle_rad'], *m[1:], 0.05 * k, 0)
    mon.tick(1.5, 0)
    level, text = mon.input_level(1.5)
    assert level == Level.ERROR and 'none was usable' in text


def test_relative_limits_come_from_the_baseline_and_can_be_learned_again():
    c = config(baseline_revs=20, **{'alarms.fm0.hold_s': 0.0})
    mon = Monitor(c, 0.0)
    s = Stream(tone({30: 1.0, 31: 0.01, 60: 0.3}, noise=0.05))
    feed(mon, [s.next() for _ in range(60)])
    alarm = mon.bank['fm0']
    assert alarm.baseline.frozen and alarm.baseline.n_windows == 4
    assert alarm.limit(Level.WARN) == pytest.approx(1.15 * alarm.baseline.median)
    assert alarm.limit(Level.ERROR) == pytest.approx(1.3 * alarm.baseline.median)
    mon.reset_baseline()
    assert alarm.learning and not alarm.baseline.frozen
    status = {s.check: s for s in mon.statuses(0.0)}['fm0']
    assert 'learning' in dict(status.values)['baseline']
    feed(mon, [s.next() for _ in range(40)])
    assert alarm.baseline.frozen


def test_reconfigure_keeps_levels_or_rebuilds():
    c = only('rms', warn=1.0, error=5.0, window_revs=1, update_revs=1)
    mon = Monitor(c, 0.0)
    _, msgs = _per_rev_stream([1.5] * 4)
    feed(mon, msgs)
    assert mon.bank['rms'].level == Level.WARN
    kind, trs = mon.reconfigure(only('rms', warn=1.2, error=5.0, window_revs=1,
                                     update_revs=1), 0.0)
    assert kind == 'updated' and trs == [] and mon.bank['rms'].level == Level.WARN
    assert mon.bank['rms'].limit(Level.WARN) == 1.2
    p = {f'alarms.{g}.mode': 'disabled' for g in MONITOR_ALARM_GROUPS}
    off = MonitorConfig.from_params({**p, 'window_revs': 1, 'update_revs': 1})
    kind, trs = mon.reconfigure(off, 0.0)
    assert kind == 'updated' and [(t.name, t.to_level, t.reason) for t in trs] == [
        ('rms', Level.OK, 'reconfigured')]
    assert not mon.bank.alarms
    kind, _ = mon.reconfigure(config(window_revs=8), 0.0)
    assert kind == 'rebuilt' and len(mon.bank.alarms) == len(mon.names)


def test_the_raw_buffer_stays_within_a_window_and_an_update():
    c = config()
    eng = WindowEngine(c)
    s = Stream(tone({30: 1.0}, noise=0.1))
    per_rev = FS * 60 / RPM
    sizes = []
    for _ in range(400):
        t, a, x = s.next()[4].reshape(-1, 3).T
        eng.push(t, a, x)
        sizes.append(eng._n_raw)
    assert max(sizes[100:]) <= (c.window_revs + c.update_revs + 2) * per_rev + 2048


# -- batches ---------------------------------------------------------------------------------
def _eventful_stream():
    """
    Return messages with every kind of event a batch may straddle.

    Messages with every kind of bad input, a speed change, a small and a large
    sample-rate change, a stopped shaft, shorter blocks and a fault that raises alarms:
    what a batch may straddle.  Returns the messages and the indices of the events.
    """
    healthy = tone({30: 1.0, 31: 0.05, 60: 0.3}, noise=0.05, seed=3)
    cracked = tone({30: 1.0, 29: 0.6, 31: 0.6, 60: 0.3, 7: 0.4}, noise=0.3, seed=4)
    s = Stream(healthy)
    msgs = [s.next() for _ in range(70)]
    events = []

    def event(*ms):
        events.append(len(msgs))
        msgs.extend(ms)

    def normal(k, **kw):
        msgs.extend(s.next(**kw) for _ in range(k))

    def rate(fs):                         # time continues at the new rate
        t_next = s.t0 + s.n / s.fs
        s.fs = fs
        s.t0 = t_next - s.n / s.fs

    s.skip(300)
    event(s.next())                       # gap between messages
    normal(12)
    dup = s.next()
    msgs.append(dup)
    event(dup)
    normal(6)
    older, newer = s.next(), s.next()
    msgs.append(newer)
    event(older)
    normal(6)
    m = list(s.next())
    m[4] = m[4].copy()
    m[4][3 * 7 + 2] = math.nan
    event(tuple(m))
    m = s.next()
    event((['samples'], m[1][:1], m[2][:1], 0, m[4]))
    event((['samples', 'time_s,pinion_angle_rad,gear_y_accel_mps2'], *m[1:]))
    empty = message(np.zeros((0, 3)))
    event(empty, empty)                   # too short: a layout error each, also when
    event(message(np.zeros((1, 3))))      # a batch holds nothing else
    normal(10)
    rows = s.next()[4].reshape(-1, 3).copy()
    rows[600:, 0] += 3.0 / FS             # a gap inside a message
    event(message(rows))
    normal(6)
    event(s.next(rpm=1500.0))
    for k in range(30):                   # a ramp: every message at another speed
        msgs.append(s.next(rpm=1500.0 + 10.0 * k))
    event(s.next(n=700))
    normal(12, n=700)
    rate(FS * 1.01)                       # within every step test, not the rate test
    event(s.next())
    normal(8)
    rate(25600.0)
    event(s.next(n=512))
    normal(8, n=512)
    rate(FS)
    event(s.next())
    normal(6)
    rows = s.next()[4].reshape(-1, 3).copy()
    rows[:, 1] -= 20.0
    event(message(rows))
    normal(8)
    event(s.next(rpm=10.0))
    normal(3, rpm=10.0)
    event(s.next(rpm=RPM))
    normal(30)
    event(s.next(signal=cracked))
    normal(60, signal=cracked)
    event(s.next(signal=healthy))
    normal(80, signal=healthy)
    return msgs, events


def _partitions(n, events, seed):
    """Batch sizes: random (1..8); every event first, last, third in its batch."""
    rng = np.random.default_rng(seed)
    rand = []
    while sum(rand) < n:
        rand.append(int(min(rng.integers(1, 9), n - sum(rand))))
    out = [rand]
    for shift in (0, -1, 2):
        cuts = sorted({0, n, *(min(max(e - shift, 0), n) for e in events)})
        sizes = []
        for a, b in zip(cuts, cuts[1:]):
            while b - a > 8:
                sizes.append(5)
                a += 5
            sizes.append(b - a)
        out.append(sizes)
    return out


def _run(msgs, sizes, batched):
    """
    Feed ``msgs`` in batches of ``sizes`` and return what the monitor gave.

    Feed ``msgs`` in batches of ``sizes`` (each batch at the wall time of its last
    message, one tick after it); what the monitor gave, its state after each batch, and
    what it holds at the end.
    """
    mon = Monitor(config(baseline_revs=10, bad_input_hold_s=0.3, loss_window_s=0.3,
                         **{'alarms.rms.hold_s': 0.05}), 0.0)
    frames, trs, states = [], [], []
    i = 0
    for size in sizes:
        batch = msgs[i:i + size]
        i += size
        wall = 0.02 * i
        if batched:
            u = mon.on_messages(batch, wall, wall)
            frames += u.frames
            trs += u.transitions
        else:
            f, t = feed(mon, batch, wall)
            frames += f
            trs += t
        trs += mon.tick(wall, wall)
        states.append((mon.input_level(wall), mon.received, mon.accepted,
                       mon.checker.samples_per_message, mon.checker.sample_rate_hz,
                       mon.engine.total_revs, mon.engine.revs_in_window))
    assert i == len(msgs)
    held = (dict(mon.counters), mon.non_finite_samples, mon.checker.restarts,
            mon.updates, mon.bank.levels(), mon.statuses(0.02 * i))
    return frames, trs, states, held


@pytest.mark.parametrize('seed', [0, 1])
def test_a_batch_gives_what_its_messages_give_one_by_one(seed, monkeypatch):
    msgs, events = _eventful_stream()
    for sizes in _partitions(len(msgs), events, seed):
        ref_frames, ref_trs, ref_states, ref_held = _run(msgs, sizes, batched=False)
        # the stream exercises what it should: every bad-input kind, frames, alarms
        assert all(ref_held[0][k] >= 1 for k in BAD_INPUT), ref_held[0]
        assert len(ref_frames) > 25
        raised = {t.name for t in ref_trs if t.to_level in (Level.WARN, Level.ERROR)}
        assert raised - {Monitor.INPUT}, raised
        assert any(t.name == Monitor.INPUT and t.to_level == Level.OK for t in ref_trs)

        one_by_one = Monitor.on_message
        calls = []
        with monkeypatch.context() as mp:
            mp.setattr(Monitor, 'on_message',
                       lambda self, *a: calls.append(1) or one_by_one(self, *a))
            frames, trs, states, held = _run(msgs, sizes, batched=True)
        assert len(calls) < 0.6 * len(msgs), 'the batch path was hardly ever taken'
        assert len(frames) == len(ref_frames)
        for f, g in zip(frames, ref_frames):
            assert (f.t_s, f.t_start_s, f.speed_rpm, f.revs, f.end_rev) == (
                g.t_s, g.t_start_s, g.speed_rpm, g.revs, g.end_rev)
            assert repr(f.values) == repr(g.values)          # bit for bit, NaN where NaN
            assert np.array_equal(f.sidebands, g.sidebands)
        assert repr(trs) == repr(ref_trs)
        for k, (a, b) in enumerate(zip(states, ref_states)):
            assert repr(a) == repr(b), f'after batch {k} ({sum(sizes[:k + 1])} messages)'
        assert repr(held) == repr(ref_held)


def test_a_clean_batch_is_checked_as_one(monkeypatch):
    mon, s = _fresh()
    monkeypatch.setattr(Monitor, 'on_message', None)     # any per-message call fails
    n = mon.updates
    for _ in range(20):
        u = mon.on_messages([s.next() for _ in range(5)], 0.0, 0.0)
        assert not u.bad
    assert mon.updates > n and mon.checker.samples_per_message == 1024


# -- the monitor's TSA against the CLI's analysis of the same samples ---------------------
@pytest.fixture(scope='module')
def simulated():
    """0.8 s of the simulator (after 0.2 s of start-up) for three crack states."""
    from gear_vib_sim.physics.simulator import Simulator
    cases = {'healthy': {}, 'partial': {'crack_depth_m': 1.5e-3, 'crack_length_m': 0.01},
             'through': {'crack_depth_m': 1.5e-3, 'crack_length_m': 0.02,
                         'crack_depth_end_m': 1.5e-3}}
    out = {}
    for name, p in cases.items():
        sim = Simulator(p, channels=['time_s', 'pinion_angle', 'pinion_y_accel'])
        sim.step(int(0.2 * FS))
        out[name] = sim.step(int(0.8 * FS))
    return out


def _monitor_frames(block, noise, **params):
    x = block['pinion_y_accel']
    if noise:
        x = x + np.random.default_rng(7).normal(0.0, noise, x.size)
    rows = np.column_stack([T0 + block['time_s'], block['pinion_angle'], x])
    mon = Monitor(config(**params), 0.0)
    frames, _ = feed(mon, [message(rows[i:i + 1024]) for i in range(0, rows.shape[0], 1024)])
    return frames, x


def _report(block, x, end_rev, **kw):
    from gear_vib_sim.apps.recording import Recording
    from gear_vib_sim.apps.report import indicator_report
    rec = Recording({'time_s': block['time_s'], 'pinion_angle': block['pinion_angle'],
                     'pinion_y_accel': x}, FS, {'pinion_y_accel': 'm/s^2'},
                    {'pinion_teeth': 30, 'pinion_speed_rpm': RPM})
    return indicator_report(rec, harmonics=[1, 2, 3, 4], n_sidebands=6,
                            revs=(end_rev - 10, end_rev), **kw)


@pytest.mark.parametrize('case', ['healthy', 'partial', 'through'])
@pytest.mark.parametrize('noise', [0.0, 20.0])
def test_the_monitor_and_gear_vib_indicators_agree_on_the_same_window(simulated, case, noise):
    """
    Same samples, same revolutions: SER, sidebands, FM0, FM4, residual agree to 1e-6.

    The noise-free healthy residual is at the TSA's floor: FM4 and the residual kurtosis
    are not defined in both.
    """
    frames, x = _monitor_frames(simulated[case], noise, ser_harmonic=12)
    assert len(frames) >= 2
    for f in frames:
        r = _report(simulated[case], x, f.end_rev, ser_harmonic=12)
        assert r['revolutions_averaged'] == 10 and r['first_revolution'] == f.end_rev - 10
        v = f.values
        for key, got in (('ser', r['ser']), ('fm0', r['fm0']), ('fm4', r['fm4']),
                         ('residual_rms', r['tsa_residual']['rms']),
                         ('residual_kurtosis', r['tsa_residual']['kurtosis'])):
            if got is None:           # not defined (a degenerate residual): nan in the core
                assert math.isnan(v[key]), key
            else:
                assert v[key] == pytest.approx(got, rel=1e-6), key
        for h, line in enumerate(r['lines']):
            want = [sb['amplitude'] for sb in line['sidebands']]
            sb = np.delete(f.sidebands[h], 6)
            np.testing.assert_allclose(sb, want, rtol=1e-6, atol=1e-9 * line['mesh_amplitude'])
            assert f.sidebands[h][6] == pytest.approx(line['mesh_amplitude'], rel=1e-6)


def test_the_healthy_noise_free_stream_has_no_sideband_artefacts(simulated):
    """
    Regression: the rolling spline TSA read SER 0.51 on this stream (images at hZ +/- 2).

    Band-limited: SER of the first harmonic below 1e-2, sidebands at hZ +/- 2 (h = 1..4) more
    than 100 dB below the largest of these mesh lines (the spline: 55 dB), and a
    through-width crack raises SER by more than 30x.
    """
    healthy, _ = _monitor_frames(simulated['healthy'], 0.0)
    cracked, _ = _monitor_frames(simulated['through'], 0.0)
    for f in healthy:
        assert f.values['ser'] < 1e-2
        sb = f.sidebands
        assert max(sb[:, 4].max(), sb[:, 8].max()) < 1e-5 * sb[:, 6].max()
    assert min(f.values['ser'] for f in cracked) > 30 * max(f.values['ser'] for f in healthy)


def test_a_high_mesh_harmonic_shows_the_crack_through_measurement_noise(simulated):
    """With 20 m/s^2 of noise, SER on h1 is noise; on h12 (order 360) the crack stands out."""
    h1 = [_monitor_frames(simulated[c], 20.0)[0][-1].values['ser']
          for c in ('healthy', 'through')]
    h12 = [_monitor_frames(simulated[c], 20.0, ser_harmonic=12)[0][-1].values['ser']
           for c in ('healthy', 'partial', 'through')]
    assert h1[1] < 3 * h1[0]
    assert h12[1] > 20 * h12[0] and h12[2] > 100 * h12[0]
