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
The nodes under every accepted parameter, over real DDS, each in its own process.

Bounded builds (speeds down to 1 rpm, speed profiles), refusals that name the parameter,
a clean lifecycle (signals during a build, kill -9, a dead worker), use_sim_time, and a
seeded fuzz of parameter updates against a running simulator with a memory cap.
"""
import os
from pathlib import Path
import re
import signal
import statistics
import time

from builtin_interfaces.msg import Time
from busy import busy_machine
from diagnostic_msgs.msg import DiagnosticArray
from gear_vib_sim.ros.build_worker import MOVE_AFTER_S
import numpy as np
import pytest
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from rosutil import (alive, block_of, doubles, LATCHED, NodeProcess, Probe, stitch,
                     tree_rss_bytes)

pytestmark = pytest.mark.timeout(240)
RELIABLE = QoSProfile(depth=500, reliability=ReliabilityPolicy.RELIABLE,
                      history=HistoryPolicy.KEEP_LAST)
# a build of about 10 s: a tabulated revolution at 150 rpm (62 000 grid intervals)
LONG_BUILD = ('-p', 'build_time_s:=60.0', '-p', 'build_memory_mb:=2000.0')


@pytest.fixture
def probe():
    p = Probe()
    yield p
    p.close()


def fields(msg):
    b = block_of(msg)
    return dict(zip(b.labels, b.data[0]))


def cmdline(pid: int) -> str:
    try:
        return Path(f'/proc/{pid}/cmdline').read_bytes().replace(b'\0', b' ').decode()
    except OSError:
        return ''


def contiguous(msgs) -> bool:
    stamps = [block_of(m).stamp for m in msgs]
    return all(b.first_index == a.first_index + 1024 for a, b in zip(stamps, stamps[1:]))


# -- refusals ------------------------------------------------------------------------------
@pytest.mark.parametrize('args, name', [
    (['-p', 'load_torque_nm:=nan'], 'load_torque_nm'),
    (['-p', 'sample_rate_hz:=1000.0'], 'sample_rate_hz'),
    (['-p', "channels:=['time_s', 'pinion_y_accel']"], 'channels'),
    (['-p', "channels:=['pinion_angle']"], 'channels'),
    (['-p', 'crack_depth_m:=1e-3', '-p', 'crack_length_m:=0.01',
      '-p', 'crack_depth_end_m:=2e-3'], 'crack_depth_end_m'),
    (['-p', 'gear_mass_kg:=1e-4'], 'gear_mass_kg'),
    (['-p', 'pinion_inertia_kgm2:=1e-9'], 'pinion_inertia_kgm2'),
], ids=['nan', 'low-rate', 'time_s', 'pinion_angle', 'q2>q0', 'light-gear', 'tiny-inertia'])
def test_bad_start_values_exit_2_with_one_line_naming_the_parameter(args, name):
    node = NodeProcess('simulator_node', *args)
    code = node.proc.wait(timeout=60)
    err = node.err()
    assert code == 2, err[-2000:]
    assert 'Traceback' not in err and 'rclpy' not in err, err[-2000:]
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert lines and f'invalid parameter {name}:' in lines[-1], err


@pytest.mark.parametrize('module, ns, typo, right', [
    ('simulator_node', '/t_typo_s', 'crack_depht_m', 'crack_depth_m'),
    ('monitor_node', '/t_typo_m', 'window_rev', 'window_revs'),
])
def test_a_misspelled_override_is_warned_about_with_the_closest_names(
        probe, module, ns, typo, right):
    with NodeProcess(module, '-r', f'__ns:={ns}', '-p', f'{typo}:=1') as node:
        diags = probe.listen('/diagnostics', RELIABLE, DiagnosticArray)
        vib = probe.listen(f'{ns}/vibration')
        assert probe.spin_until(lambda: vib or diags, 30), 'the node did not come up'
        code, _, err = node.stop()
    assert code == 0
    line = next((ln for ln in err.splitlines() if typo in ln), '')
    assert 'WARN' in line and right in line, err[-2000:]


def test_run_time_refusals_name_the_parameter(probe):
    name = '/t_refuse/simulator'
    with NodeProcess('simulator_node', '-r', '__ns:=/t_refuse', '-p', 'crack_depth_m:=1e-3',
                     '-p', 'crack_length_m:=0.01'):
        vib = probe.listen('/t_refuse/vibration')
        assert probe.spin_until(lambda: len(vib) > 3, 30)
        cases = [({'channels': ['pinion_y_accel', 'time_s']}, 'channels', 'always'),
                 ({'crack_depth_end_m': 2e-3}, 'crack_depth_end_m', 'q0'),
                 ({'face_width_m': 0.005}, 'face_width_m', 'crack_length_m'),
                 ({'gear_mass_kg': 1e-4}, 'gear_mass_kg', 'steps per sample'),
                 ({'pinion_speed_rpm': float('nan')}, 'pinion_speed_rpm', ''),
                 ({'speed_profile': doubles(1.0)}, 'speed_profile', 'pairs')]
        for change, param, word in cases:
            before = probe.get_parameters(name, *change)
            res = probe.set_parameters(name, **change)
            assert not res[0].successful, change
            assert param in res[0].reason and word in res[0].reason, res[0].reason
            assert probe.get_parameters(name, *change) == before


# -- bounded builds: 1 rpm, speed profiles -------------------------------------------------
def test_one_rpm_at_start_and_at_run_time(probe):
    ns = '/t_slow'
    with NodeProcess('simulator_node', '-r', f'__ns:={ns}', '-p', 'pinion_speed_rpm:=1.0',
                     data_limit_bytes=4 << 30) as node:
        vib = probe.listen(f'{ns}/vibration')
        faults = probe.listen(f'{ns}/fault_state', LATCHED)
        assert probe.spin_until(lambda: len(vib) >= 20 and faults, 30), 'no stream at 1 rpm'
        assert fields(faults[-1])['pinion_speed_rpm'] == 1.0
        _, rows = stitch(vib[-10:])
        assert np.all(np.isfinite(rows))
        for rpm in (2000.0, 1.0, 3.0):
            n0 = len(faults)
            res = probe.set_parameters(f'{ns}/simulator', pinion_speed_rpm=rpm)
            assert res[0].successful, res[0].reason
            # within 2 s: the new speed in the signal, or the build reported as pending
            assert probe.spin_until(lambda: any(
                fields(f)['pinion_speed_rpm'] == rpm or fields(f)['build_pending'] == 1.0
                for f in faults[n0:]), 2.0)
            assert probe.spin_until(
                lambda: fields(faults[-1])['pinion_speed_rpm'] == rpm
                and fields(faults[-1])['build_pending'] == 0.0, 15), fields(faults[-1])
        n0 = len(vib)
        assert probe.spin_until(lambda: len(vib) > n0 + 20, 10)
        assert tree_rss_bytes(node.proc.pid) < 1.5e9


def test_a_speed_profile_on_the_node_is_followed_and_ends_in_its_parameters(probe):
    """
    Follow a ramp from 2000 to 1000 rpm over 3 s, set at run time.

    The shaft angle channel's slope follows it within 1 %; at its end the node sets
    pinion_speed_rpm to 1000 and speed_profile to [] itself; not a sample lost or repeated.
    """
    ns = '/t_ramp'
    name = f'{ns}/simulator'
    with NodeProcess('simulator_node', '-r', f'__ns:={ns}', '-p', 'reliable:=true'):
        vib = probe.listen(f'{ns}/vibration', RELIABLE)
        faults = probe.listen(f'{ns}/fault_state', LATCHED)
        assert probe.spin_until(lambda: len(vib) >= 10, 30)
        res = probe.set_parameters(name, speed_profile=doubles(3.0, 1000.0))
        assert res[0].successful, res[0].reason
        assert probe.spin_until(lambda: probe.get_parameters(
            name, 'pinion_speed_rpm', 'speed_profile') == [1000.0, []], 30)
        # the constant speed's model (a tabulated revolution) is built, then in the signal
        assert probe.spin_until(lambda: fields(faults[-1])['build_pending'] == 0.0
                                and fields(faults[-1])['speed_profile_active'] == 0.0, 20)
        n0 = len(vib)
        assert probe.spin_until(lambda: len(vib) > n0 + 50, 10)
    assert contiguous(vib)
    labels, rows = stitch(vib)
    t, angle = rows[:, 0], rows[:, labels.index('pinion_angle_rad')]
    win = 5120
    est = np.array([np.polyfit(t[i:i + win] - t[i], angle[i:i + win], 1)[0] * 30 / np.pi
                    for i in range(0, len(t) - win, win)])
    assert abs(est[0] / 2000.0 - 1) < 0.01 and abs(est[-1] / 1000.0 - 1) < 0.01, est
    ramp = (est > 1100) & (est < 1900)
    assert ramp.sum() >= 15, est                   # ~24 windows of 0.1 s on the ramp
    rate = np.polyfit(np.flatnonzero(ramp) * win / 51200.0, est[ramp], 1)[0]
    assert rate == pytest.approx(-1000.0 / 3.0, rel=0.03)
    active = [fields(f)['speed_profile_active'] for f in faults]
    assert 1.0 in active and active[-1] == 0.0


def test_a_profile_ends_in_its_parameters_after_a_change_with_it_failed(probe):
    """
    A profile that finished while a change was built ends in the parameters all the same.

    A change of profile and crack is accepted while a 2 s profile runs; its build waits
    (the worker is stopped) until the profile has ended, then fails (the worker is killed,
    and its replacement), so both are set back, to the profile that has ended meanwhile.
    The failure was not the profile's end: the node then sets its speed to that end
    itself, as when nothing failed.
    """
    ns = '/t_end_after_failure'
    name = f'{ns}/simulator'
    with NodeProcess('simulator_node', '-r', f'__ns:={ns}') as node:
        _, faults, worker = _streaming_with_its_worker(probe, node, ns)
        res = probe.set_parameters(name, speed_profile=doubles(2.0, 1500.0))
        assert res[0].successful, res[0].reason
        assert probe.spin_until(lambda: 'applied speed_profile' in node.err(), 20)
        os.kill(worker, signal.SIGSTOP)
        res = probe.set_parameters_atomically(name, speed_profile=doubles(0.5, 1700.0),
                                              crack_depth_m=1e-3, crack_length_m=0.01)
        assert res.successful, res.reason
        assert probe.spin_until(lambda: fields(faults[-1])['pinion_speed_rpm'] == 1500.0, 20)
        assert fields(faults[-1])['build_pending'] == 1.0
        stop = time.monotonic() + 30
        while 'could not build' not in node.err() and time.monotonic() < stop:
            for k in node.descendants():             # the worker, and its replacement
                if 'spawn_main' in cmdline(k):
                    os.kill(k, signal.SIGKILL)
            probe.spin_for(0.05)
        assert 'could not build' in node.err(), node.err()[-3000:]
        assert probe.spin_until(lambda: probe.get_parameters(
            name, 'pinion_speed_rpm', 'speed_profile', 'crack_depth_m') == [1500.0, [], 0.0],
            30), (probe.get_parameters(name, 'pinion_speed_rpm', 'speed_profile'),
                  node.err()[-3000:])
        assert probe.spin_until(lambda: fields(faults[-1])['build_pending'] == 0.0, 30)
        last = fields(faults[-1])
        assert last['pinion_speed_rpm'] == 1500.0 and last['speed_profile_active'] == 0.0
        assert last['crack_depth_m'] == 0.0
        code, _, err = node.stop()
    assert code == 0, err[-3000:]


# -- lifecycle -------------------------------------------------------------------------------
def _start_long_build(probe, ns):
    node = NodeProcess('simulator_node', '-r', f'__ns:={ns}', *LONG_BUILD)
    vib = probe.listen(f'{ns}/vibration')
    faults = probe.listen(f'{ns}/fault_state', LATCHED)
    assert probe.spin_until(lambda: len(vib) >= 5, 30)
    res = probe.set_parameters(f'{ns}/simulator', pinion_speed_rpm=150.0)
    assert res[0].successful, res[0].reason
    probe.spin_for(1.5)
    assert fields(faults[-1])['build_pending'] == 1.0, 'the build is not running'
    kids = node.descendants()
    assert any('spawn_main' in cmdline(k) for k in kids), [cmdline(k) for k in kids]
    return node, kids


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_a_signal_during_a_long_build_ends_the_node_within_2_s(probe, sig):
    node, kids = _start_long_build(probe, f'/t_{sig.name.lower()}')
    start = time.monotonic()
    code, _, err = node.stop(sig, timeout=10)
    took = time.monotonic() - start
    assert code == 0 and took < 2.0, (took, err[-2000:])
    assert 'in-process' not in err and 'Traceback' not in err, err[-2000:]
    end = time.monotonic() + 3
    while time.monotonic() < end and any(alive(k) for k in kids):
        time.sleep(0.05)
    assert not any(alive(k) for k in kids), [cmdline(k) for k in kids if alive(k)]


def test_kill_9_of_the_node_leaves_no_process_behind(probe):
    node, kids = _start_long_build(probe, '/t_kill')
    node.proc.kill()
    node.proc.wait(timeout=5)
    end = time.monotonic() + 5
    while time.monotonic() < end and any(alive(k) for k in kids):
        time.sleep(0.05)
    assert not any(alive(k) for k in kids), [cmdline(k) for k in kids if alive(k)]


def _streaming_with_its_worker(probe, node, ns):
    """
    Return the vibration and fault_state messages heard and the pid of the build worker.

    Once the stream runs and its one worker is at the lowest priority: builds are
    background work (set by its initializer, once the spawned interpreter is up).
    """
    vib = probe.listen(f'{ns}/vibration')
    faults = probe.listen(f'{ns}/fault_state', LATCHED)
    assert probe.spin_until(lambda: len(vib) >= 10 and faults, 30)
    workers = [k for k in node.descendants() if 'spawn_main' in cmdline(k)]
    assert len(workers) == 1
    assert probe.spin_until(lambda: os.getpriority(os.PRIO_PROCESS, workers[0]) == 19, 20)
    return vib, faults, workers[0]


def test_a_dead_worker_is_replaced_and_the_stream_goes_on(probe):
    ns = '/t_worker'
    with NodeProcess('simulator_node', '-r', f'__ns:={ns}') as node:
        vib, faults, worker = _streaming_with_its_worker(probe, node, ns)
        os.kill(worker, signal.SIGKILL)
        probe.spin_for(0.3)
        n0 = len(vib)
        res = probe.set_parameters(f'{ns}/simulator', crack_depth_m=1e-3, crack_length_m=0.01)
        assert all(r.successful for r in res)
        assert probe.spin_until(lambda: fields(faults[-1])['crack_depth_m'] == 1e-3
                                and fields(faults[-1])['crack_length_m'] == 0.01, 20)
        arrivals = np.array(probe.stamps[f'{ns}/vibration'][n0:])
        assert np.max(np.diff(arrivals)) < 0.5, 'the stream stalled'
        new = [k for k in node.descendants() if 'spawn_main' in cmdline(k)]
        assert new and all(os.getpriority(os.PRIO_PROCESS, k) == 19 for k in new)  # built
        code, _, err = node.stop()
    assert code == 0
    assert 'starting a new one' in err and 'in-process' not in err, err[-3000:]


def test_a_build_starved_by_a_busy_machine_moves_to_the_nodes_priority(probe):
    """
    Every core busy at the node's priority: the change is built within a minute all the same.

    At nice 19 the worker would get about 1.5 % of a core per busy loop sharing it, and the
    model (0.4 CPU s) over a minute; the build moves to a worker at the node's priority,
    which goes back to nice 19 once it is done.
    """
    ns = '/t_starved'
    with NodeProcess('simulator_node', '-r', f'__ns:={ns}') as node:
        _, faults, first = _streaming_with_its_worker(probe, node, ns)
        with busy_machine():
            t0 = time.monotonic()
            res = probe.set_parameters(f'{ns}/simulator', crack_depth_m=1e-3,
                                       crack_length_m=0.01)
            assert all(r.successful for r in res)
            assert probe.spin_until(lambda: fields(faults[-1])['crack_depth_m'] == 1e-3
                                    and fields(faults[-1])['crack_length_m'] == 0.01
                                    and fields(faults[-1])['build_pending'] == 0.0, 60), \
                node.err()[-3000:]
            took = time.monotonic() - t0
        workers = [k for k in node.descendants() if 'spawn_main' in cmdline(k)]
        assert first not in workers
        assert probe.spin_until(
            lambda: all(os.getpriority(os.PRIO_PROCESS, k) == 19 for k in workers), 10)
        code, _, err = node.stop()
    assert code == 0, err[-3000:]
    assert 'it starts again in a new worker at the priority of the node' in err, \
        err[-3000:]
    assert 'the build worker failed' not in err and 'applied crack_depth_m' in err
    # the applied line tells the build's wall time from its submission (the MOVE_AFTER_S
    # it waited before the move included) and the worker CPU it took (a crack's model:
    # tenths of a second)
    line = next(x for x in err.splitlines() if 'applied crack_depth_m' in x)
    wall, cpu = map(float, re.search(r'built in ([0-9.]+) s, ([0-9.]+) CPU s', line).groups())
    assert MOVE_AFTER_S <= wall <= took + 1.0 and 0.05 < cpu < wall, line
    print(f'built under a busy machine in {took:.1f} s')


# -- use_sim_time, monitor answers ---------------------------------------------------------
def test_use_sim_time_on_both_nodes_and_the_monitor_on_clock(probe):
    """
    Take /clock on both nodes with use_sim_time.

    The monitor's diagnostics are stamped in the replayed time base (here from 1000 s),
    the simulator's stream origin too.
    """
    ns = '/t_clock'
    clock = probe.node.create_publisher(Clock, '/clock', 10)
    sim_time = [1000.0]

    def tick():
        sim_time[0] += 0.05
        s = int(sim_time[0])
        clock.publish(Clock(clock=Time(sec=s, nanosec=int((sim_time[0] - s) * 1e9))))
    probe.node.create_timer(0.05, tick)
    diags = probe.listen('/diagnostics', RELIABLE, DiagnosticArray)
    with NodeProcess('simulator_node', '-r', f'__ns:={ns}', '-p', 'use_sim_time:=true'), \
            NodeProcess('monitor_node', '-r', f'__ns:={ns}', '-p', 'use_sim_time:=true'):
        vib = probe.listen(f'{ns}/vibration')
        assert probe.spin_until(lambda: len(vib) > 5 and len(
            [d for d in diags if any('t_clock' in s.hardware_id for s in d.status)]) > 3, 40)
        ours = [d for d in diags if any('t_clock' in s.hardware_id for s in d.status)]
        stamps = [d.header.stamp.sec + d.header.stamp.nanosec * 1e-9 for d in ours[2:]]
        assert all(1000.0 <= s <= sim_time[0] + 1.0 for s in stamps), stamps
        assert block_of(vib[-1]).stamp.t0_ns < 2000 * 10 ** 9
        for node in ('simulator', 'monitor'):
            assert probe.get_parameters(f'{ns}/{node}', 'use_sim_time') == [True]
            res = probe.set_parameters(f'{ns}/{node}', use_sim_time=False)
            assert res[0].successful, res[0].reason


def test_the_monitor_answers_set_parameters_within_half_a_second(probe):
    ns = '/t_answer'
    with NodeProcess('simulator_node', '-r', f'__ns:={ns}'), \
            NodeProcess('monitor_node', '-r', f'__ns:={ns}'):
        vib = probe.listen(f'{ns}/vibration')
        diags = probe.listen('/diagnostics', RELIABLE, DiagnosticArray)
        assert probe.spin_until(lambda: len(vib) > 50 and len(
            [d for d in diags if any('t_answer' in s.hardware_id for s in d.status)]) > 2, 40)
        took = []
        for i in range(12):
            start = time.monotonic()
            res = probe.set_parameters(f'{ns}/monitor', **{'alarms.rms.hold_s': 1.0 + 0.1 * i})
            took.append(time.monotonic() - start)
            assert res[0].successful, res[0].reason
            probe.spin_for(0.1)
    assert statistics.median(took) < 0.5 and max(took) < 1.0, took
