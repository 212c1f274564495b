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

"""The simulator node over real DDS, in its own process, as a user runs it."""
from fractions import Fraction
import math
from pathlib import Path
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time

from gear_vib_sim.physics.params import DEFAULT_CHANNELS
from gear_vib_sim.signal_processing.stream import to_arrays
import numpy as np
import pytest
from rcl_interfaces.srv import DescribeParameters
from rclpy.qos import QoSProfile, ReliabilityPolicy

from rosutil import block_of, LATCHED, NodeProcess, Probe, ROOT, stitch

FS = 51200.0
pytestmark = pytest.mark.timeout(180)


@pytest.fixture(scope='module')
def sim():
    with NodeProcess('simulator_node', '-r', '__ns:=/t_default') as node:
        yield node


@pytest.fixture
def probe():
    p = Probe()
    yield p
    p.close()


def fault_fields(msg):
    b = block_of(msg)
    return dict(zip(b.labels, b.data[0]))


def test_layout_channels_and_continuity(sim, probe):
    msgs = probe.listen('/t_default/vibration')
    assert probe.spin_until(lambda: len(msgs) >= 40, 30), 'no vibration messages'
    first = block_of(msgs[0])
    dims = msgs[0].layout.dim
    assert dims[0].label.startswith('samples;t0_ns=') and dims[0].size == 1024
    assert dims[1].size == len(first.labels) and dims[0].stride == 1024 * dims[1].size
    expected = ['time_s', 'pinion_angle_rad'] + [
        c + ('_mps2' if c.endswith('accel') else '_m') for c in DEFAULT_CHANNELS]
    assert list(first.labels) == expected
    # the stamp: one t0 and rate for the stream, first_index continuing message by message
    stamps = [block_of(m).stamp for m in msgs]
    assert {(s.t0_ns, s.rate_hz) for s in stamps} == {(stamps[0].t0_ns, FS)}
    # best effort (sensor data QoS): a loaded machine may drop a message, never a part of
    # one; first_index advances by whole messages
    steps = [b.first_index - a.first_index for a, b in zip(stamps, stamps[1:])]
    assert all(d > 0 and d % 1024 == 0 for d in steps), steps
    assert steps.count(1024) >= 0.9 * len(steps), steps
    # every sample at t0 + k / fs to the nanosecond (exact rationals here), and the float
    # time column the nearest float64 seconds to it
    times = np.concatenate([to_arrays(m)[0] for m in msgs[-30:]])
    t0 = stamps[0].t0_ns
    want = [t0 + int((Fraction(st.first_index + k) * 10 ** 9 / 51200 + Fraction(1, 2)) // 1)
            for st in stamps[-30:] for k in range(1024)]
    assert times.tolist() == want
    labels, rows = stitch(msgs[-30:])
    t = rows[:, 0]
    assert np.array_equal(t, times * 1e-9)
    angle = rows[:, 1]
    speed = np.polyfit((times - times[0]) * 1e-9, angle, 1)[0]
    assert speed == pytest.approx(2000 * 2 * math.pi / 60, rel=1e-4)
    for i, lbl in enumerate(labels[2:], start=2):
        assert np.all(np.isfinite(rows[:, i])) and np.std(rows[:, i]) > 0, lbl
    # ROS time: within a second of the probe's clock
    now = probe.node.get_clock().now().nanoseconds * 1e-9
    assert abs(t[-1] - now) < 1.0


def test_sample_count_follows_the_wall_clock(sim, probe):
    msgs = probe.listen('/t_default/vibration')
    assert probe.spin_until(lambda: len(msgs) >= 5, 20)
    probe.spin_for(6.0)
    stamps = np.asarray(probe.stamps['/t_default/vibration'])
    first = np.asarray([block_of(m).stamp.first_index for m in msgs], dtype=float)
    # receive time minus stream time of each message: constant if the stream follows the
    # wall clock; medians over the first and the last second ride over late messages and
    # best-effort losses of a loaded machine
    offset = stamps - first / FS
    head = np.median(offset[stamps < stamps[0] + 1.0])
    tail = np.median(offset[stamps > stamps[-1] - 1.0])
    span = stamps[-1] - stamps[0]
    assert span > 5.0
    assert abs(tail - head) < 0.03 * span, (head, tail, span)


def test_the_stream_starts_on_time_not_with_a_burst(probe):
    """
    Each of the first messages goes out when its last sample is due, message 0 included.

    The clock starts when the node starts publishing (its first timer tick), not when its
    construction ends: the executor's set-up comes between (0.15-0.2 s), and a clock that
    ran meanwhile would make the first tick publish everything due by then in one burst,
    which a best-effort reader's transport can drop.

    Two views.  The node's own ``timing:`` line at its stop: no message, message 0
    included, later than 50 ms.  The probe's: each of the first 10 messages it received
    arrived 0 to 50 ms after its due time, from the stamp's ``t0_ns`` (ROS time, the system
    clock) plus the message's end over the sample rate.  Discovery of a new publisher can
    take over a second (1 in 3 starts measured), so up to 3 nodes are started until the
    probe hears one from message 0; otherwise its view covers the messages after it.
    """
    for attempt in range(3):
        topic = f'/t_start{attempt}/vibration'
        msgs = probe.listen(topic, QoSProfile(depth=100,
                                              reliability=ReliabilityPolicy.BEST_EFFORT))
        node = NodeProcess('simulator_node', '-r', f'__ns:=/t_start{attempt}')
        try:
            assert probe.spin_until(lambda: len(msgs) >= 10, 30), 'no vibration messages'
        finally:
            node.stop()
        timing = re.search(r'timing: (\d+) messages;.* max ([0-9.]+) ms;', node.err())
        assert timing and int(timing.group(1)) >= 1, node.err()[-2000:]   # from message 0
        # 2-10 ms measured; message 0 120-200 ms late with the clock started at construction
        assert float(timing.group(2)) < 50.0, timing.group(0)
        stamps = [block_of(m).stamp for m in msgs[:10]]
        if stamps[0].first_index == 0:
            break
    # the probe's receive times (monotonic) on the system clock
    to_system = time.time() - time.monotonic()
    received = [to_system + t for t in probe.stamps[topic][:10]]
    late = [r - (st.t0_ns * 1e-9 + (st.first_index + 1024) / FS)
            for r, st in zip(received, stamps)]
    # none before it is due: a t0_ns later than the stream's real start would show here
    assert -0.002 < min(late) and max(late) < 0.05, [f'{x * 1e3:.0f} ms' for x in late]


def test_rejected_updates_say_why_and_change_nothing(sim, probe):
    name = '/t_default/simulator'
    cases = {
        'load_torque_nm': (-5.0, 'load_torque_nm'),
        'crack_depth_m': (4e-3, 'crack_depth_m'),
        'crack_length_m': (0.03, 'crack_length_m'),
        'module_m': (float('nan'), 'module_m'),
        'pinion_speed_rpm': (19000.0, 'pinion_speed_rpm'),
        'sample_rate_hz': (10000.0, 'sample_rate_hz'),
        'channels': (['pinion_y_accel', 'bogus'], 'bogus'),
        'pinion_bore_radius_m': (0.05, 'pinion_bore_radius_m'),
        'pinion_teeth': (30.5, 'pinion_teeth'),
    }
    before = probe.get_parameters(name, *cases)
    for param, (value, word) in cases.items():
        res = probe.set_parameters(name, **{param: value})
        assert len(res) == 1 and not res[0].successful, param
        assert word in res[0].reason, (param, res[0].reason)
    assert probe.get_parameters(name, *cases) == before
    # an atomic pair where one is bad: neither applies
    res = probe.set_parameters(name, load_torque_nm=30.0)
    assert res[0].successful
    msgs = probe.listen('/t_default/vibration')
    assert probe.spin_until(lambda: len(msgs) >= 10, 20), 'node stopped publishing'
    assert sim.proc.poll() is None
    probe.set_parameters(name, load_torque_nm=60.0)


def test_parameters_are_described_with_unit_and_range(sim, probe):
    req = DescribeParameters.Request()
    req.names = ['crack_depth_m', 'pinion_teeth', 'sample_rate_hz']
    d = probe.call(DescribeParameters, '/t_default/simulator/describe_parameters',
                   req).descriptors
    assert 'Unit: m' in d[0].description and d[0].floating_point_range[0].to_value == 0.05
    assert d[1].integer_range[0].from_value == 6
    assert d[2].read_only and 'Read-only' in d[2].description


def _shaft_order_amplitudes(rows, col, per_rev=1536):
    """Amplitude spectrum of whole revolutions (2000 rpm, 51.2 kHz: 1536 samples each)."""
    n = (len(rows) // per_rev) * per_rev
    x = rows[-n:, col].reshape(-1, per_rev).mean(axis=0)  # time-synchronous average
    return np.abs(np.fft.rfft(x)) / per_rev * 2


def test_crack_change_shows_in_signal_and_fault_state(probe):
    with NodeProcess('simulator_node', '-r', '__ns:=/t_crack') as node:
        vib = probe.listen('/t_crack/vibration')
        faults = probe.listen('/t_crack/fault_state', LATCHED)
        assert probe.spin_until(lambda: len(vib) >= 50 and faults, 30)
        labels, rows = stitch(vib[-48:])
        col = labels.index('pinion_y_accel_mps2')
        healthy = _shaft_order_amplitudes(rows, col)
        assert fault_fields(faults[-1])['crack_depth_m'] == 0.0
        res = probe.set_parameters('/t_crack/simulator', crack_depth_m=1.2e-3,
                                   crack_depth_end_m=1.2e-3, crack_length_m=0.02)
        assert all(r.successful for r in res)
        target = {'crack_depth_m': 1.2e-3, 'crack_depth_end_m': 1.2e-3, 'crack_length_m': 0.02,
                  'crack_through_width': 1.0}
        assert probe.spin_until(lambda: all(
            fault_fields(faults[-1])[k] == v for k, v in target.items()), 10), \
            fault_fields(faults[-1])
        n0 = len(vib)
        assert probe.spin_until(lambda: len(vib) >= n0 + 60, 30)
        labels, rows = stitch(vib[-48:])
        cracked = _shaft_order_amplitudes(rows, col)
        # sidebands of the mesh (order 30) at orders 29 and 31: absent when healthy
        side_h = healthy[29] + healthy[31]
        side_c = cracked[29] + cracked[31]
        assert side_c > 20 * side_h
        assert side_c > 1e-3 * cracked[30]
        node_code, _, err = node.stop()
        assert node_code == 0, err


def test_two_namespaced_instances_side_by_side(probe):
    a = NodeProcess('simulator_node', '-r', '__ns:=/gearbox_1')
    b = NodeProcess('simulator_node', '-r', '__ns:=/gearbox_2', '-p', 'crack_depth_m:=0.001',
                    '-p', 'crack_length_m:=0.01', '-p', 'pinion_speed_rpm:=1500.0')
    try:
        va, vb = probe.listen('/gearbox_1/vibration'), probe.listen('/gearbox_2/vibration')
        fa = probe.listen('/gearbox_1/fault_state', LATCHED)
        fb = probe.listen('/gearbox_2/fault_state', LATCHED)
        assert probe.spin_until(lambda: len(va) > 10 and len(vb) > 10 and fa and fb, 30)
        assert fault_fields(fa[-1])['crack_length_m'] == 0.0
        assert fault_fields(fb[-1])['crack_length_m'] == 0.01
        assert fault_fields(fb[-1])['pinion_speed_rpm'] == 1500.0
    finally:
        for node, got in ((a, va), (b, vb)):
            code, _, err = node.stop(signal.SIGINT)
            assert code == 0 and 'Traceback' not in err, err
            # the shutdown log reports the publisher's own timing record; its figures
            # are measured in bench/, two simulators on two loaded cores prove nothing
            m = re.search(r'timing: (\d+) messages; publish lateness median ([\d.]+) ms', err)
            assert m, err
            assert int(m[1]) >= len(got) and float(m[2]) >= 0.0


def test_reliable_qos_on_request(probe):
    with NodeProcess('simulator_node', '-r', '__ns:=/t_rel', '-p', 'reliable:=true'):
        reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        msgs = probe.listen('/t_rel/vibration', reliable)
        assert probe.spin_until(lambda: len(msgs) >= 5, 30)


def test_crack_growth_scenario_runs_a_whole_life(probe):
    # 5 s (simulated) along the width, then 2 s in depth; at twice real time ~3.5 s
    args = ['-r', '__ns:=/t_grow', '-p', 'real_time_factor:=2.0', '-p', 'crack_depth_m:=1e-3',
            '-p', 'crack_growth_rate_mps:=0.004', '-p', 'crack_depth_growth_rate_mps:=0.0005',
            '-p', 'crack_growth_step_s:=0.25', '-p', 'fault_state_period_s:=0.2']
    with NodeProcess('simulator_node', *args):
        faults = probe.listen('/t_grow/fault_state', LATCHED)
        done = probe.spin_until(
            lambda: faults and fault_fields(faults[-1])['crack_depth_end_m'] >= 1e-3, 40)
        assert done, [fault_fields(f) for f in faults][-3:]
        seen = [fault_fields(f) for f in faults]
        lengths = [s['crack_length_m'] for s in seen]
        q2 = [s['crack_depth_end_m'] for s in seen]
        assert lengths == sorted(lengths) and q2 == sorted(q2)
        assert any(0 < wc < 0.02 for wc in lengths)      # grew along the width first
        first_q2 = next(i for i, v in enumerate(q2) if v > 0)
        assert lengths[first_q2] == 0.02                 # depth only once through


def test_bad_start_parameter_exits_with_a_reason():
    node = NodeProcess('simulator_node', '-p', 'crack_depth_m:=0.01', '-p',
                       'crack_length_m:=0.01')
    code = node.proc.wait(timeout=30)
    err = node.err()
    assert code == 2 and 'crack_depth_m' in err and 'Traceback' not in err


def test_colcon_build_and_ros2_run_lookup(probe):
    """
    Build with colcon, then find the executable the way `ros2 run` does.

    The package in the ament index under AMENT_PREFIX_PATH, the file in
    <prefix>/lib/<package>/.
    """
    colcon = shutil.which('colcon') or str(Path(sys.executable).parent / 'colcon')
    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run([colcon, '--log-base', f'{tmp}/log', 'build', '--base-paths', str(ROOT),
                        '--build-base', f'{tmp}/build', '--install-base', f'{tmp}/install'],
                       check=True, capture_output=True, timeout=300, cwd=tmp)
        prefix_path = f'{tmp}/install/gear_vib_sim'
        lookup = subprocess.run(
            [sys.executable, '-c', 'from ament_index_python.packages import get_package_prefix;'
             'print(get_package_prefix("gear_vib_sim"))'],
            env={'AMENT_PREFIX_PATH': prefix_path, 'PATH': '/usr/bin:/bin'},
            capture_output=True, text=True, check=True)
        prefix = Path(lookup.stdout.strip())
        exe = prefix / 'lib' / 'gear_vib_sim' / 'simulator'
        assert exe.is_file() and exe.stat().st_mode & 0o111
        assert (prefix / 'share' / 'gear_vib_sim' / 'config' / 'gear_pair.yaml').is_file()
        site = next((prefix / 'lib').glob('python3*/site-packages'))
        config = prefix / 'share' / 'gear_vib_sim' / 'config'
        node = NodeProcess('', '-r', '__ns:=/t_colcon', '--params-file',
                           str(config / 'gear_pair.yaml'), '--params-file',
                           str(config / 'simulator.yaml'),
                           cmd=[str(exe)], env={'PYTHONPATH': str(site),
                                                'AMENT_PREFIX_PATH': prefix_path})
        try:
            msgs = probe.listen('/t_colcon/vibration')
            assert probe.spin_until(lambda: len(msgs) >= 3, 30), node.err()
        finally:
            code, _, err = node.stop()
        assert code == 0, err
        # colcon test runs the package's pytest suite (here the copyright check and the
        # package rules only: the whole suite, linters included, is what this run is part
        # of) and records the result
        base = [colcon, '--log-base', f'{tmp}/log']
        test = subprocess.run(
            [*base, 'test', '--base-paths', str(ROOT), '--build-base', f'{tmp}/build',
             '--install-base', f'{tmp}/install', '--pytest-args', 'test/test_copyright.py',
             'test/test_package.py'],
            capture_output=True, text=True, timeout=300, cwd=tmp)
        assert test.returncode == 0, test.stdout[-3000:] + test.stderr[-3000:]
        result = subprocess.run([*base, 'test-result', '--test-result-base', f'{tmp}/build',
                                 '--verbose'], capture_output=True, text=True, cwd=tmp)
        assert result.returncode == 0, result.stdout[-3000:]
        summary = re.search(r'(\d+) tests, (\d+) errors, (\d+) failures, (\d+) skipped',
                            result.stdout)
        assert summary, result.stdout[-2000:]
        tests, errors, failures, skipped = map(int, summary.groups())
        assert tests >= 40 and errors == failures == 0 and skipped <= 1, summary[0]


def test_integer_for_a_float_parameter_is_accepted_as_float(sim, probe):
    name = '/t_default/simulator'
    res = probe.set_parameters(name, load_torque_nm=55)
    assert res[0].successful, res[0].reason
    value = probe.get_parameters(name, 'load_torque_nm')[0]
    assert value == 55.0 and isinstance(value, float)
    probe.set_parameters(name, load_torque_nm=60.0)


def test_integer_parameters_stay_integers(sim, probe):
    """
    Integer parameters stay integers.

    A whole DOUBLE for an integer parameter is taken as that integer (the stored type
    stays INTEGER); a fractional one is refused with the parameter's name.
    """
    name = '/t_default/simulator'
    res = probe.set_parameters(name, required_mesh_harmonics=5.0)
    assert res[0].successful, res[0].reason
    value = probe.get_parameters(name, 'required_mesh_harmonics')[0]
    assert value == 5 and type(value) is int
    res = probe.set_parameters(name, required_mesh_harmonics=4.5)
    assert not res[0].successful and res[0].reason.startswith('required_mesh_harmonics:')
    assert 'integer' in res[0].reason
    value = probe.get_parameters(name, 'required_mesh_harmonics')[0]
    assert value == 5 and type(value) is int
    assert probe.set_parameters(name, required_mesh_harmonics=4)[0].successful


def test_every_sample_time_is_exact_over_an_hour_of_stream(probe):
    """
    Check an hour of stream, as fast as the node goes: every sample time exact to the ns.

    real_time_factor 1e4, 1 s messages, reliable QoS: 184 320 000 samples, each at
    t0 + k / fs to the nanosecond, the time_s column the nearest float64 to it.  The
    reference is integer arithmetic written out here for 51.2 kHz (k 1e9 / 51200 =
    k 78125 / 4 ns, rounded half up), not the package's Stamp.  None is lost: with
    reliable QoS the node waits for the reader's acknowledgements (back-pressure); a lost
    message would show as a jump of first_index.
    """
    from std_msgs.msg import Float64MultiArray
    from rclpy.qos import HistoryPolicy
    from gear_vib_sim.signal_processing.stream import fields_of
    from gear_vib_sim.signal_processing.stream import decode as decode_block
    total = 3600 * 51200
    seen = {'next': None, 'got': 0, 'lost': 0, 'messages': 0, 't0': None, 'bad': []}

    def check(msg):
        block = decode_block(*fields_of(msg))
        st = block.stamp
        if seen['t0'] is None:
            seen['t0'], seen['first'], seen['next'] = st.t0_ns, st.first_index, st.first_index
        k = st.first_index + np.arange(block.n, dtype=np.int64)
        want = seen['t0'] + (2 * k * 78125 + 4) // 8
        if st.t0_ns != seen['t0'] or st.first_index < seen['next'] or (
                st.first_index - seen['next']) % block.n:
            seen['bad'].append(('continuity', st.first_index, seen['next']))
        elif not np.array_equal(to_arrays(msg)[0], want):
            seen['bad'].append(('times', st.first_index))
        elif not np.array_equal(block.column('time_s'), want * 1e-9):
            seen['bad'].append(('time_s column', st.first_index))
        seen['lost'] += st.first_index - seen['next']
        seen['next'] = st.first_index + block.n
        seen['got'] += block.n
        seen['messages'] += 1

    # a reader that wants every message: reliable, keep all (a keep-last reader drops its
    # own oldest samples when it takes them slower than they come)
    qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     history=HistoryPolicy.KEEP_ALL)
    probe.node.create_subscription(Float64MultiArray, '/t_hour/vibration', check, qos)
    # real time until the probe is matched and has the first message, then 1e4
    args = ['-r', '__ns:=/t_hour', '-p', 'publish_period_s:=1.0', '-p', 'reliable:=true',
            '-p', "channels:=['mesh_stiffness']"]
    with NodeProcess('simulator_node', *args):
        assert probe.spin_until(lambda: seen['messages'] >= 1, 30), 'no first message'
        res = probe.set_parameters('/t_hour/simulator', real_time_factor=10000.0)
        assert res[0].successful, res[0].reason

        def done():
            return (seen['next'] - seen['first'] >= total) or bool(seen['bad'])
        assert probe.spin_until(done, 240), seen
    assert not seen['bad'], seen['bad'][:5]
    assert seen['got'] + seen['lost'] == seen['next'] - seen['first'] >= total
    # reliable QoS: a reader that falls behind slows the stream down, it loses nothing
    assert seen['lost'] == 0, seen
