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
The monitor node over real DDS, in its own process.

The monitor node over real DDS, in its own process, with the simulator or a synthetic
publisher in the test: healthy, a growing crack, STALE and recovery, every kind of bad
input, hysteresis and hold time at their boundaries, parameters, the baseline service and
the entry points.  Deadlines everywhere, never fixed sleeps.
"""
import array
import math
from pathlib import Path
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from gear_vib_sim.signal_processing.monitor_config import MONITOR_ALARM_GROUPS
import numpy as np
import pytest
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import DescribeParameters, SetParameters
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from rosutil import block_of, LATCHED, NodeProcess, Probe
from std_msgs.msg import Float64MultiArray, MultiArrayDimension
from std_srvs.srv import Trigger
from test_monitor import LABELS, message, Stream, tone

pytestmark = pytest.mark.timeout(240)
RELIABLE = QoSProfile(depth=500, reliability=ReliabilityPolicy.RELIABLE)
SHAFT_HZ = 2000.0 / 60.0
OK, WARN, ERROR, STALE = (DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR,
                          DiagnosticStatus.STALE)
SIM_ARGS = ['-p', 'noise_accel_mps2:=20.0', '-p', 'noise_seed:=2', '-p',
            'real_time_factor:=4.0', '-p', "channels:=['pinion_y_accel']"]


# -- helpers --------------------------------------------------------------------------------
class View:
    """What a probe saw of one monitor: /diagnostics, alarm, indicators/all."""

    def __init__(self, probe: Probe, ns: str):
        self.probe, self.ns = probe, ns
        self.prefix = f'{ns}/monitor: '
        self.diag, self.alarms, self.frames = [], [], []
        node = probe.node          # own lists: several views may share one probe
        node.create_subscription(DiagnosticArray, '/diagnostics', self.diag.append, RELIABLE)
        node.create_subscription(DiagnosticStatus, f'{ns}/alarm', self.alarms.append,
                                 RELIABLE)
        node.create_subscription(Float64MultiArray, f'{ns}/indicators/all',
                                 self.frames.append, RELIABLE)

    def statuses(self) -> dict:
        """Latest status per check of this monitor: {check: DiagnosticStatus}."""
        out = {}
        for arr in self.diag:
            for st in arr.status:
                if st.name.startswith(self.prefix):
                    out[st.name[len(self.prefix):]] = st
        return out

    def kv(self, check: str) -> dict:
        st = self.statuses().get(check)
        return {} if st is None else {k.key: k.value for k in st.values}

    def frame(self, i: int = -1) -> dict:
        b = block_of(self.frames[i])
        return dict(zip(b.labels, b.data[0]))

    def transitions(self, start: int = 0, check: str | None = None) -> list:
        out = []
        for m in self.alarms[start:]:
            kv = {k.key: k.value for k in m.values}
            if m.name.startswith(self.prefix) and (check is None or kv['check'] == check):
                out.append((kv['check'], kv['from'], kv['to'], float(kv['time (s)']), m))
        return out

    def until(self, cond, timeout: float, what: str):
        assert self.probe.spin_until(cond, timeout), f'{what} within {timeout} s'

    def learned(self) -> bool:
        checks = {k: v for k, v in self.statuses().items() if k != 'input'}
        return bool(checks) and all(self.kv(k).get('baseline') == 'learned' for k in checks)


def to_msg(m) -> Float64MultiArray:
    labels, sizes, strides, offset, data = m
    msg = Float64MultiArray()
    dims = [MultiArrayDimension(label=lb, size=s, stride=st)
            for lb, s, st in zip(labels, sizes, strides)]
    msg.layout.dim = dims
    msg.layout.data_offset = offset
    msg.data = array.array('d', np.asarray(data, dtype=float).tobytes())
    return msg


class Publisher:
    """Publishes synthetic vibration messages from the test, paced (no burst drops)."""

    def __init__(self, probe: Probe, ns: str, period: float = 0.004):
        self.probe, self.period = probe, period
        self.pub = probe.node.create_publisher(Float64MultiArray, f'{ns}/vibration',
                                               RELIABLE)
        probe.spin_until(lambda: self.pub.get_subscription_count() > 0, 20)

    def send(self, *msgs) -> None:
        for m in msgs:
            self.pub.publish(m if isinstance(m, (Float64MultiArray, bytes)) else to_msg(m))
            self.probe.spin_for(self.period)

    def send_until(self, make, cond, timeout: float, what: str) -> None:
        """
        Send make() messages until cond().

        Send make() messages until cond() (the first ones may be lost while the
        best-effort subscriber is still matching the publisher).
        """
        end = time.monotonic() + timeout
        while not cond():
            assert time.monotonic() < end, f'{what} within {timeout} s'
            self.send(make())


def fault(msg) -> dict:
    b = block_of(msg)
    return dict(zip(b.labels, b.data[0]))


@pytest.fixture
def probe():
    p = Probe('monitor_probe')
    yield p
    p.close()


class Pair:
    """The simulator and the monitor in one namespace, as a user runs them."""

    NS = '/t_mon'

    def __init__(self):
        self.monitor = NodeProcess('monitor_node', '-r', f'__ns:={self.NS}')
        self.sim = None
        self.start_sim()

    def start_sim(self, *extra):
        self.sim = NodeProcess('simulator_node', '-r', f'__ns:={self.NS}', *SIM_ARGS, *extra)

    def close(self):
        codes = []
        for node in (self.sim, self.monitor):
            if node is not None and node.proc.poll() is None:
                codes.append(node.stop())
        return codes


@pytest.fixture(scope='module')
def pair():
    p = Pair()
    yield p
    for code, _, err in p.close():
        assert code == 0 and 'Traceback' not in err, err[-3000:]


# -- with the simulator ---------------------------------------------------------------------
def test_healthy_ok_after_the_baseline_and_no_false_alarm(pair, probe):
    """Measurement noise 20 m/s^2 (the gear's RMS is 2.4e3 m/s^2), 4x real time."""
    v = View(probe, pair.NS)
    v.until(v.learned, 60, 'every baseline learned')
    v.until(lambda: v.frames, 10, 'indicator frames')
    rev0 = v.frame()['revolutions']
    v.until(lambda: v.frame()['revolutions'] >= rev0 + 100, 60, '100 more revolutions')
    n = len(v.diag)
    v.until(lambda: len(v.diag) > n, 5, 'a fresh /diagnostics')
    st = v.statuses()
    checks = [c for c in st if c != 'input']
    assert len(checks) == 14, st
    # best-effort delivery may drop a message now and then (a loaded machine): counted as
    # lost samples, a loss rate far below max_loss_fraction, so the input stays OK; no
    # other kind of bad input
    inp = v.kv('input')
    bad = {k: int(x) for k, x in inp.items() if k.startswith('bad input') and x != '0'}
    assert set(bad) <= {'bad input: gap in the time channel (messages)'}, bad
    assert int(inp['lost samples (total)']) <= 3 * 1024, inp
    assert st['input'].level == OK, st['input'].message
    assert all(st[c].level == OK for c in checks), {c: st[c].message for c in checks}
    raised = [t for t in v.transitions() if t[2] in ('WARN', 'ERROR')]
    assert not raised, raised
    # the diagnostics conventions: names, hardware_id, values with units
    for c, s in st.items():
        assert s.name == f'{pair.NS}/monitor: {c}' and s.hardware_id == 't_mon/gear_pair'
        assert isinstance(s.level, bytes) and s.message
    rms = v.kv('rms')
    assert float(rms['value (m/s^2)']) == pytest.approx(float(rms['baseline median (m/s^2)']),
                                                        rel=0.01)
    assert float(rms['warn limit (m/s^2)']) == pytest.approx(
        1.25 * float(rms['baseline median (m/s^2)']), rel=1e-5)
    assert rms['mode'] == 'factor' and rms['hold (s)'] == '3'
    assert v.kv('fm4')['value (1)'] and 'error limit (1)' in v.kv('fm4')
    assert float(inp['sample rate (Hz)']) == pytest.approx(51200.0, rel=1e-4)
    assert float(inp['pinion speed (rpm)']) == pytest.approx(2000.0, rel=1e-3)


def test_growing_crack_warn_then_error_and_sidebands_rise(pair, probe):
    """
    The crack is grown by parameter updates on the simulator.

    The residual RMS check (factor 1.3 / 20 of its baseline here) must go WARN after the
    first step and ERROR after the second, each within 120 revolutions of the crack
    reaching the signal (hold 3 s = 100 revolutions, window 10, hop 5).  The band-limited
    TSA's residual (noise 20 m/s^2) is 6.2 m/s^2 healthy, 56 with the first crack (q0 1.5 mm,
    Wc 6 mm) and 470 through the width (bench/bench_tsa.py computes the same TSA).
    """
    v = View(probe, pair.NS)
    faults = probe.listen(f'{pair.NS}/fault_state', LATCHED)
    v.until(v.learned, 60, 'every baseline learned')
    res = probe.set_parameters(f'{pair.NS}/monitor', **{'alarms.residual_rms.warn': 1.3,
                                                        'alarms.residual_rms.error': 20.0})
    assert all(r.successful for r in res), [r.reason for r in res]
    v.until(lambda: len(v.frames) >= 25, 30, 'healthy frames')
    healthy = [v.frame(i) for i in range(-20, 0)]
    sb = ['sideband_h1_mps2', 'sideband_h2_mps2', 'sideband_h3_mps2', 'sideband_h4_mps2']
    bound = 120 / SHAFT_HZ

    def step(values, level):
        k = len(v.alarms)
        res = probe.set_parameters(f'{pair.NS}/simulator', **values)
        assert all(r.successful for r in res), [r.reason for r in res]
        v.until(lambda: faults and all(fault(faults[-1])[n] == x for n, x in values.items()),
                30, f'the simulator applying {values}')
        t_applied = fault(faults[-1])['time_s']
        v.until(lambda: any(t[2] == level for t in v.transitions(k, 'residual_rms')), 60,
                f'residual_rms {level}')
        tr = next(t for t in v.transitions(k, 'residual_rms') if t[2] == level)
        assert 0 < tr[3] - t_applied <= bound, (tr[3] - t_applied) * SHAFT_HZ
        return k, tr

    k1, warn = step({'crack_depth_m': 1.5e-3, 'crack_length_m': 6e-3}, 'WARN')
    assert warn[1] == 'OK'
    k2, err = step({'crack_length_m': 0.02, 'crack_depth_end_m': 1.5e-3}, 'ERROR')
    assert [t[2] for t in v.transitions(k1, 'residual_rms')][:2] == ['WARN', 'ERROR']
    # the sidebands of the cracked tooth: after the last step and a full window
    t_err = err[3]
    v.until(lambda: v.frame()['time_s'] > t_err + 2.0, 30, 'frames at the full crack')
    cracked = [f for f in (v.frame(i) for i in range(-40, 0)) if f['time_s'] > t_err]
    total = [sum(f[k] for k in sb) for f in healthy], [sum(f[k] for k in sb) for f in cracked]
    assert np.median(total[1]) > max(total[0]), total
    assert np.mean(total[1]) > 1.25 * np.mean(total[0]), total
    h4 = [f['sideband_h4_mps2'] for f in healthy], [f['sideband_h4_mps2'] for f in cracked]
    assert np.median(h4[1]) > 1.5 * np.median(h4[0]), h4
    assert pair.monitor.proc.poll() is None


def test_stale_within_the_set_time_then_back_after_a_restart(pair, probe):
    v = View(probe, pair.NS)
    v.until(lambda: len(v.frames) >= 3, 30, 'frames')
    k = len(v.alarms)
    t_stop = time.monotonic()       # SIGINT: the simulator stops publishing
    code, _, err = pair.sim.stop()
    assert code == 0, err
    stale_s, period = 2.0, 1.0

    def all_stale():
        st = v.statuses()
        return len(st) == 15 and all(s.level == STALE for s in st.values())
    v.until(all_stale, 10, 'every check STALE')
    waited = time.monotonic() - t_stop
    assert stale_s - 0.5 <= waited <= stale_s + period + 1.0, waited
    v.until(lambda: len([t for t in v.transitions(k) if t[2] == 'STALE']) >= 15, 5,
            'a STALE transition on the alarm topic for every check')
    stale = [t[0] for t in v.transitions(k) if t[2] == 'STALE']
    assert sorted(stale) == sorted(v.statuses()), stale     # once per check
    assert 'no vibration message' in v.statuses()['input'].message
    pair.start_sim()
    v.until(lambda: all(s.level == OK for s in v.statuses().values()) and len(
        v.statuses()) == 15, 60, 'every check OK again after the restart')
    v.until(lambda: len([t for t in v.transitions(k) if t[1] == 'STALE']) >= 15, 5,
            'a transition out of STALE for every check')
    back = [t[0] for t in v.transitions(k) if t[1] == 'STALE']
    assert sorted(back) == sorted(v.statuses()), back


# -- with a synthetic publisher --------------------------------------------------------------
SYN_NS = '/t_syn'


@pytest.fixture(scope='module')
def syn():
    """
    Start a monitor with a window of one revolution and only the rms alarm on.

    Window of one revolution, every alarm off but rms: absolute, warn 1.0, error 5.0,
    deadband 10 %, hold 0.285 s (9.5 revolutions at 2000 rpm).
    """
    args = ['-r', f'__ns:={SYN_NS}', '-p', 'window_revs:=1', '-p', 'update_revs:=1', '-p',
            'baseline_revs:=10', '-p', 'diagnostics_period_s:=0.2']
    for g in MONITOR_ALARM_GROUPS:
        args += ['-p', f'alarms.{g}.mode:=' + ('off' if g == 'fm4' else 'disabled')]
    args += ['-p', 'alarms.rms.mode:=absolute', '-p', 'alarms.rms.warn:=1.0', '-p',
             'alarms.rms.error:=5.0', '-p', 'alarms.rms.deadband_fraction:=0.1', '-p',
             'alarms.rms.hold_s:=0.285']
    node = NodeProcess('monitor_node', *args)
    yield node
    code, _, err = node.stop()
    assert code == 0 and 'Traceback' not in err, err[-3000:]


_STREAMS = [0]


def _clock_stream(probe, **kw) -> Stream:
    """
    Return a synthetic stream in ROS time, 1000 s after the previous test's.

    A synthetic stream in ROS time, 1000 s after the previous test's (which ran ahead
    of the wall clock): it starts a new segment instead of arriving out of order.
    """
    _STREAMS[0] += 1
    t0 = probe.node.get_clock().now().nanoseconds * 1e-9 + 1000.0 * _STREAMS[0]
    return Stream(tone({30: 1.0, 31: 0.1}, noise=0.01), t0=t0, **kw)


def test_every_kind_of_bad_input_is_counted_and_survived(syn, probe):
    v = View(probe, SYN_NS)
    pub = Publisher(probe, SYN_NS)
    s = _clock_stream(probe)
    pub.send_until(s.next, lambda: len(v.frames) > 3, 20, 'indicators from the stream')
    v.until(lambda: 'input' in v.statuses(), 10, 'the input status')

    def count(kind):
        return int(v.kv('input').get(f'bad input: {kind} (messages)', '-1'))

    def nan_block(value):
        labels, sizes, strides, off, data = s.next()
        data = data.copy()
        data[3 * 10 + 2] = value
        return labels, sizes, strides, off, data

    def angle_back():
        rows = s.next()[4].reshape(-1, 3).copy()
        rows[600:, 1] -= 0.5
        return message(rows)

    junk = np.zeros(3072)
    cases = [   # kind, times counted, messages (a dropped block of the stream leaves a gap)
        ('wrong layout', 2, lambda: [(['samples'], [3072], [3072], 0, junk),
                                     (['samples', LABELS], [1024, 4], [4096, 4], 0, junk)]),
        # bytes that are no Float64MultiArray at all (a raw publisher can send anything)
        ('wrong layout', 2, lambda: [b'\xff' * 40, serialize_message(to_msg(s.next()))[:-5]]),
        ('missing channel', 1, lambda: [(['samples', 'time_s,pinion_angle_rad,gear_x_disp_m'],
                                         *s.next()[1:])]),
        ('NaN or Inf samples', 2, lambda: [nan_block(math.nan), nan_block(math.inf)]),
        ('gap in the time channel', 1, lambda: [s.skip(700) or s.next()]),
        ('duplicated message', 1, lambda: (lambda m: [m, m])(s.next())),
        ('out-of-order message', 1, lambda: (lambda a, b: [b, a])(s.next(), s.next())),
        ('shaft angle not increasing', 1, lambda: [angle_back()]),
    ]
    for kind, n, make in cases:
        frames, before = len(v.frames), count(kind)
        assert before >= 0, v.kv('input')
        pub.send(*make())
        pub.send_until(s.next, lambda: len(v.frames) > frames + 2, 10,
                       f'indicators again after {kind}')
        v.until(lambda: count(kind) == before + n, 10, f'{kind} counted {n}x')
        assert syn.proc.poll() is None
    assert 'shaft angle' in v.kv('input')['last bad input']
    # the reordering also left a gap; the input was WARN meanwhile, as an alarm transition
    assert v.statuses()['input'].level == WARN
    assert any(t[0] == 'input' and t[2] == 'WARN' for t in v.transitions())
    # a changed sample rate: counted once, and the windows come back at the new rate
    s2 = _clock_stream(probe, fs=25600.0, block=512)
    s2.t0 = s.t0 + s.n / s.fs
    s2.theta = s.theta
    frames = len(v.frames)
    pub.send_until(s2.next, lambda: len(v.frames) > frames + 2, 10, 'indicators at 25.6 kHz')
    v.until(lambda: count('changed sample rate') == 1, 10, 'sample rate change counted')
    v.until(lambda: v.kv('input').get('sample rate (Hz)', '').startswith('25600'), 5,
            'the new rate in the input status')
    assert float(v.kv('input')['NaN or Inf samples']) == 2
    assert syn.proc.poll() is None


def test_hold_time_and_hysteresis_at_their_boundaries(syn, probe):
    """
    Hold time and hysteresis at their boundaries, over DDS.

    One message per revolution whose RMS is set exactly: 10 updates above the warn
    limit (0.27 s < hold 0.285 s) raise nothing, 11 (0.30 s) raise WARN at the 11th; inside
    the deadband (0.91..0.99) it stays WARN, at 0.89 it clears.
    """
    v = View(probe, SYN_NS)
    pub = Publisher(probe, SYN_NS, period=0.006)
    s = _clock_stream(probe, block=1536)

    def revs(*levels):
        pub.send(*[s.next(signal=tone({30: math.sqrt(2) * r})) for r in levels])

    pub.send_until(lambda: s.next(signal=tone({30: math.sqrt(2) * 0.5})),
                   lambda: len(v.frames) > 3, 20, 'indicators from the stream')
    revs(*[0.5] * 3)
    v.until(lambda: v.statuses().get('rms') is not None and v.statuses()['rms'].level == OK,
            10, 'rms OK')
    k = len(v.alarms)
    revs(*[1.02] * 10, *[0.5] * 6)
    n = len(v.frames)
    v.until(lambda: len(v.frames) >= n, 5, 'frames')
    v.until(lambda: abs(v.frame()['rms_mps2'] - 0.5) < 1e-6 and v.frame()['time_s'] > s.t0 + (
        s.n / s.fs) - 3 / SHAFT_HZ, 10, 'the last of those revolutions processed')
    assert v.transitions(k, 'rms') == [], 'raised before the hold time'
    first_above = s.t0 + s.n / s.fs          # the revolution that starts now
    revs(*[1.02] * 11, 0.99, 0.95, 0.91, 0.95, 0.91, 0.89, 0.95, 0.95)
    v.until(lambda: len(v.transitions(k, 'rms')) >= 2, 10, 'WARN, then OK')
    (_, f1, t1, w, m1), (_, f2, t2, c, m2) = v.transitions(k, 'rms')
    assert (f1, t1, f2, t2) == ('OK', 'WARN', 'WARN', 'OK')
    assert w - first_above == pytest.approx(11 / SHAFT_HZ, abs=2e-6)    # end of the 11th
    assert float({kv.key: kv.value for kv in m1.values}['limit (m/s^2)']) == 1.0
    # no clear in the deadband (0.99 .. 0.91): the clear is at the 0.89 revolution
    assert c - w == pytest.approx(6 / SHAFT_HZ, abs=2e-6)
    assert float({kv.key: kv.value for kv in m2.values}['limit (m/s^2)']) == \
        pytest.approx(0.9)
    assert len(v.transitions(k, 'rms')) == 2


def test_parameters_rejected_with_the_name_and_applied_at_runtime(syn, probe):
    name = f'{SYN_NS}/monitor'
    cases = {
        'update_revs': (5, 'update_revs'),             # > window_revs (1)
        'n_sidebands': (20, 'n_sidebands'),
        'harmonics': ([1, 40], 'harmonics'),
        'alarms.rms.error': (0.5, 'alarms.rms.error'),  # below warn
        'alarms.fm4.mode': ('loud', 'alarms.fm4.mode'),
        'watched_gear': ('wheel', 'watched_gear'),
        'stale_after_s': (0.0, 'stale_after_s'),
        'window_revs': (2.5, 'window_revs'),
    }
    before = probe.get_parameters(name, *cases)
    for param, (value, word) in cases.items():
        if isinstance(value, list):       # an INTEGER_ARRAY (rosutil sends str lists only)
            req = SetParameters.Request()
            req.parameters = [ParameterMsg(name=param, value=ParameterValue(
                type=ParameterType.PARAMETER_INTEGER_ARRAY, integer_array_value=value))]
            res = probe.call(SetParameters, f'{name}/set_parameters', req).results
        else:
            res = probe.set_parameters(name, **{param: value})
        assert len(res) == 1 and not res[0].successful, param
        assert word in res[0].reason, (param, res[0].reason)
    assert probe.get_parameters(name, *cases) == before
    res = probe.set_parameters(name, **{'alarms.rms.warn': 2})      # an integer: coerced
    assert res[0].successful, res[0].reason
    assert probe.get_parameters(name, 'alarms.rms.warn') == [2.0]
    v = View(probe, SYN_NS)
    v.until(lambda: v.kv('rms').get('warn setting (m/s^2)') == '2', 10, 'the new limit')
    assert probe.set_parameters(name, **{'alarms.rms.warn': 1.0})[0].successful
    req = DescribeParameters.Request()
    req.names = ['stale_after_s', 'window_revs', 'alarms.fm4.hold_s', 'channel']
    d = probe.call(DescribeParameters, f'{name}/describe_parameters', req).descriptors
    assert 'Unit: s' in d[0].description and d[0].floating_point_range[0].from_value == 0.1
    assert d[1].integer_range[0].to_value == 1000 and 'revolutions' in d[1].description
    assert 'Unit: s' in d[2].description and not d[3].read_only
    assert syn.proc.poll() is None


def test_reset_baseline_service_learns_again(syn, probe):
    name = f'{SYN_NS}/monitor'
    assert probe.set_parameters(name, **{'alarms.fm0.mode': 'factor'})[0].successful
    v = View(probe, SYN_NS)
    pub = Publisher(probe, SYN_NS)
    s = _clock_stream(probe)
    pub.send_until(s.next, lambda: v.kv('fm0').get('baseline') == 'learned', 20,
                   'fm0 baseline learned')
    resp = probe.call(Trigger, f'{name}/reset_baseline', Trigger.Request())
    assert resp.success and 'learning' in resp.message
    v.until(lambda: v.kv('fm0').get('baseline', '').startswith('learning'), 5, 'learning')
    pub.send_until(s.next, lambda: v.kv('fm0').get('baseline') == 'learned', 20,
                   'learned again')
    assert probe.set_parameters(name, **{'alarms.fm0.mode': 'disabled'})[0].successful


# -- entry points ---------------------------------------------------------------------------
def test_console_script_and_gear_vib_monitor(probe):
    """
    The console script of ``ros2 run gear_vib_sim monitor`` and ``gear-vib monitor``.

    What `ros2 run gear_vib_sim monitor` executes (the console script installed into
    lib/gear_vib_sim by colcon, here the venv's) and `gear-vib monitor`.
    """
    bindir = Path(sys.executable).parent
    nodes = [NodeProcess('', '-r', '__ns:=/t_run', cmd=[str(bindir / 'monitor')]),
             NodeProcess('', '-r', '__ns:=/t_cli', cmd=[str(bindir / 'gear-vib'), 'monitor'])]
    try:
        views = [View(probe, '/t_run'), View(probe, '/t_cli')]
        for view in views:
            view.until(lambda: 'input' in view.statuses(), 30, f'{view.ns} diagnostics')
            assert view.statuses()['input'].hardware_id == view.ns.strip('/') + '/gear_pair'
    finally:
        for node in nodes:
            code, _, err = node.stop()
            assert code == 0 and 'Traceback' not in err, err[-2000:]


def test_bad_start_parameter_exits_with_a_reason():
    node = NodeProcess('monitor_node', '-p', 'update_revs:=20')
    code = node.proc.wait(timeout=30)
    err = node.err()
    assert code == 2 and 'update_revs' in err and 'Traceback' not in err, err


_FAULTS = """
import ctypes, resource, sys
import numpy as np
from gear_vib_sim.ros.process import keep_freed_memory
libc = ctypes.CDLL('libc.so.6')
assert libc.mallopt(-1, 128 << 10) and libc.mallopt(-3, 128 << 10)  # glibc's defaults,
if sys.argv[1] == 'keep':                 # fixed (not adapted to the process's history)
    assert keep_freed_memory()
def update():        # an update's kind of work: window-sized temporaries, freed at once
    x = np.random.default_rng(0).random(15000)
    for _ in range(20):
        y = np.concatenate([x, x]) * 2.0
        z = np.fft.rfft(y)
        del y, z
update()
f0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(100):
    update()
print(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - f0)
"""


def test_freed_memory_is_kept_for_the_next_update():
    """
    Freed memory is kept for the next update.

    main() calls keep_freed_memory(): without it glibc may return the freed
    temporaries to the system and the next update faults their pages in again (glibc's
    start-up thresholds, 128 kB, here fixed so that the case is reproducible; in the node
    its adaptive thresholds gave 400-900 page faults a second, measured).
    """
    import subprocess
    root = Path(__file__).resolve().parents[1]
    faults = {}
    for mode in ('default', 'keep'):
        out = subprocess.run([sys.executable, '-c', _FAULTS, mode], cwd=root, check=True,
                             capture_output=True, text=True, timeout=60)
        faults[mode] = int(out.stdout.split()[-1])
    assert faults['default'] > 10000 and faults['keep'] < 100, faults


_FROZEN = """
import gc
from gear_vib_sim.ros.process import freeze_startup_objects
import gear_vib_sim.ros.simulator_node
from gear_vib_sim.physics import Simulator
sim = Simulator({}, ['pinion_y_accel'])     # a node's start-up: imports, rclpy, a model
before = len(gc.get_objects())
frozen = freeze_startup_objects()
walked = len(gc.get_objects())               # what a full collection still walks
sim.apply(sim.prepare({'load_torque_nm': 50.0}))
import weakref
old = weakref.ref(sim.model)
sim.apply(sim.prepare({'load_torque_nm': 40.0}))
print(before, frozen, walked, old() is None)
"""


def test_start_up_objects_are_left_out_of_the_collector():
    """
    freeze_startup_objects(): a full collection no longer walks the start-up objects.

    In a process of its own: after it, the collector tracks none of the tens of thousands
    of objects alive at start-up, and a model replaced later is still freed.
    """
    import subprocess
    root = Path(__file__).resolve().parents[1]
    out = subprocess.run([sys.executable, '-c', _FROZEN], cwd=root, check=True,
                         capture_output=True, text=True, timeout=120)
    before, frozen, walked, freed = out.stdout.split()
    assert int(before) > 20000 and int(frozen) >= 0.9 * int(before), out.stdout
    assert int(walked) < 100 and freed == 'True', out.stdout
