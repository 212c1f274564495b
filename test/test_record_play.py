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
gear-vib record and gear-vib play over real DDS, bags read back with rosbags.

The round trip: the live simulator (reliable QoS) and a live monitor in one namespace,
``gear-vib record`` of the stream and of the monitor's output, a crack switched on once
the monitor has learned its baselines (so that it alarms); then ``gear-vib play --clock``
of the recorded vibration to a fresh monitor with ``use_sim_time:=true`` from the very
message the live monitor started with, and a second ``gear-vib record`` of what that
monitor says.  Every process is started as a user starts it; the test session has its own
ROS_DOMAIN_ID (conftest.py).
"""
from __future__ import annotations

from pathlib import Path
import signal
import subprocess
import sys
import time

from gear_vib_sim.signal_processing.stream import decode, Stamp
import numpy as np
import pytest
from rosbags.rosbag2 import Reader
from rosbags.typesys import get_typestore, Stores
from rosutil import node_env, NodeProcess, Probe, ROOT
import yaml

pytestmark = pytest.mark.timeout(300)

STORE = get_typestore(Stores.ROS2_JAZZY)
NS = '/rt'
MONITOR_ARGS = ['-r', f'__ns:={NS}', '-p', 'window_revs:=10', '-p', 'update_revs:=5',
                '-p', 'baseline_revs:=30', '-p', 'diagnostics_period_s:=0.5',
                '-p', 'stale_after_s:=60.0']
SIM_ARGS = ['-r', f'__ns:={NS}', '-p', 'reliable:=true', '-p', 'noise_accel_mps2:=20.0',
            '-p', 'noise_seed:=5', '-p', "channels:=['pinion_y_accel']"]
CRACK = {'crack_depth_m': 1.5e-3, 'crack_length_m': 6e-3}


def gear_vib(*args: str) -> subprocess.Popen:
    """Start ``gear-vib ARGS`` as a user does (its own process)."""
    return subprocess.Popen([sys.executable, '-m', 'gear_vib_sim.apps.cli', *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=node_env(), cwd=ROOT)


def stop(proc: subprocess.Popen, timeout: float = 20.0) -> tuple[int, str]:
    """SIGINT (Ctrl-C) and wait; return the exit code and stderr."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    try:
        _, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        _, err = proc.communicate()
        raise AssertionError(f'{proc.args} did not stop within {timeout} s: {err[-2000:]}')
    return proc.returncode, err


def read_bag(path: Path) -> tuple[dict, dict]:
    """Return {topic: [(log time ns, message)]} and {topic: connection} read by rosbags."""
    out: dict[str, list] = {}
    with Reader(path) as reader:
        conns = {c.topic: c for c in reader.connections}
        for c, t, raw in reader.messages():
            out.setdefault(c.topic, []).append((t, STORE.deserialize_cdr(raw, c.msgtype)))
    return out, conns


def stamp(msg) -> Stamp:
    return Stamp.parse(msg.layout.dim[0].label)


def alarms(bag: dict) -> list[tuple]:
    """Every indicator transition on the alarm topic: all the key-values and the text."""
    out = []
    for _, m in bag.get(f'{NS}/alarm', []):
        kv = tuple((k.key, k.value) for k in m.values)
        if dict(kv)['check'] != 'input':
            out.append((m.name, m.level, m.message, m.hardware_id, kv))
    return out


def frames(bag: dict) -> np.ndarray:
    rows = []
    for _, m in bag.get(f'{NS}/indicators/all', []):
        d = m.layout.dim
        rows.append(decode([x.label for x in d], [x.size for x in d], [x.stride for x in d],
                           m.layout.data_offset, m.data).data[0])
    return np.array(rows)


def last_input(bag: dict, every: bool = False):
    """Key-values of the monitor's last 'input' status on /diagnostics (or all of them)."""
    found = [{k.key: k.value for k in st.values} for _, arr in bag.get('/diagnostics', [])
             for st in arr.status if st.name == f'{NS}/monitor: input']
    if every:
        return found
    assert found, 'no input status of the monitor on /diagnostics'
    return found[-1]


def wait_for(probe: Probe, cond, timeout: float, what: str) -> None:
    assert probe.spin_until(cond, timeout), f'{what} within {timeout} s'


def subscribed(probe: Probe, topic: str, node: str) -> bool:
    return any(i.node_name == node for i in probe.node.get_subscriptions_info_by_topic(topic))


def settled(diag: list, n: int) -> bool:
    """Whether the monitor's last ``n`` input statuses count the same messages."""
    counts = last_input({'/diagnostics': [(0, a) for a in diag]}, every=True)
    return len(counts) >= n and len({c['messages received'] for c in counts[-n:]}) == 1


def quiet_for(stamps: list, seconds: float) -> bool:
    """Whether nothing arrived in the last ``seconds`` (monotonic arrival times)."""
    return bool(stamps) and time.monotonic() - stamps[-1] >= seconds


def learned(diag: list) -> bool:
    """Whether the last /diagnostics of the monitor has every indicator's baseline."""
    for arr in reversed(diag):
        checks = [st for st in arr.status if st.name.startswith(f'{NS}/monitor: ')
                  and not st.name.endswith(': input')]
        if checks:
            return all({k.key: k.value for k in st.values}.get('baseline') == 'learned'
                       for st in checks)
    return False


@pytest.fixture(scope='module')
def round_trip(tmp_path_factory):
    """Record a live run, replay it to a monitor on sim time, record that; both bags."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    tmp = tmp_path_factory.mktemp('round_trip')
    live_bag, replay_bag = tmp / 'live', tmp / 'replay'
    probe = Probe('round_trip_probe')
    diag: list = []
    probe.node.create_subscription(DiagnosticArray, '/diagnostics', diag.append,
                                   QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE))
    topics = 'vibration,fault_state,/diagnostics,alarm,indicators/all'
    procs: list = []
    try:
        sim = NodeProcess('simulator_node', *SIM_ARGS)
        procs.append(sim)
        rec = gear_vib('record', '--namespace', NS, '--out', str(live_bag), '--topics', topics)
        procs.append(rec)
        wait_for(probe, lambda: subscribed(probe, f'{NS}/vibration', 'gear_vib_record'), 60,
                 'the recorder subscribed to the live stream')
        monitor = NodeProcess('monitor_node', *MONITOR_ARGS)
        procs.append(monitor)
        wait_for(probe, lambda: subscribed(probe, f'{NS}/indicators/all', 'gear_vib_record')
                 and learned(diag), 60, 'the live monitor learned its baselines')
        live_alarms = probe.listen(f'{NS}/alarm', QoSProfile(
            depth=100, reliability=ReliabilityPolicy.RELIABLE), DiagnosticStatus)
        res = probe.set_parameters(f'{NS}/simulator', **CRACK)
        assert all(r.successful for r in res), [r.reason for r in res]
        wait_for(probe, lambda: any(a.level == DiagnosticStatus.ERROR for a in live_alarms),
                 60, 'an ERROR from the live monitor')
        probe.spin_for(2.0)                       # a few frames more
        _, _, sim_err = sim.stop()
        published = int(sim_err.split('timing: ')[1].split(' messages')[0])
        # the live monitor done with every message: its count stays put for 1.5 s
        wait_for(probe, lambda: settled(diag, 3), 60, "the live monitor's last messages")
        probe.spin_for(0.5)                       # and the recorder has that status
        code, err = stop(rec)
        assert code == 0, err[-2000:]
        monitor.stop()
        live, live_conns = read_bag(live_bag)

        # the live monitor's first message: it used the last M of the N the simulator
        # published; found by its first sample (the recorder may miss the stream's head,
        # before it subscribed, and, on a loaded machine, the tail the simulator published
        # as it stopped)
        used = int(last_input(live)['messages received'])
        vib = live[f'{NS}/vibration']
        firsts = [Stamp.parse(m.layout.dim[0].label).first_index for _, m in vib]
        spm = firsts[1] - firsts[0]
        k = firsts.index((published - used) * spm)
        assert k > 0, (len(vib), used, published)
        bag_start = min(msgs[0][0] for msgs in live.values())    # --start-offset's origin
        offset_s = ((vib[k - 1][0] + vib[k][0]) // 2 - bag_start) * 1e-9

        diag.clear()
        probe.listen(f'{NS}/indicators/all', QoSProfile(
            depth=100, reliability=ReliabilityPolicy.RELIABLE))
        replay_frames = probe.stamps[f'{NS}/indicators/all']
        monitor = NodeProcess('monitor_node', *MONITOR_ARGS, '-p', 'use_sim_time:=true')
        procs.append(monitor)
        rec = gear_vib('record', '--namespace', NS, '--out', str(replay_bag), '--topics',
                       'alarm,indicators/all,/diagnostics')
        procs.append(rec)
        wait_for(probe, lambda: subscribed(probe, f'{NS}/indicators/all', 'gear_vib_record')
                 and subscribed(probe, '/clock', 'monitor'), 60,
                 'the replay monitor and its recorder up')
        # the wall clock well past the recording, so that a diagnostics stamp taken from
        # it instead of /clock cannot fall inside the bag's span
        probe.spin_for(max(0.0, (vib[-1][0] + 6e9 - time.time_ns()) * 1e-9))
        wall_before_play_ns = time.time_ns()
        play = gear_vib('play', str(live_bag), '--clock', '--topics', f'{NS}/vibration',
                        '--start-offset', repr(offset_s), '--wait-for-subscribers',
                        '--delay', '1')
        procs.append(play)
        out, play_err = play.communicate(timeout=120)
        assert play.returncode == 0, play_err[-2000:]
        # the replay monitor done with the last messages: no new frame for 1.5 s
        wait_for(probe, lambda: quiet_for(replay_frames, 1.5), 60, 'the last replay frame')
        code, err = stop(rec)
        assert code == 0, err[-2000:]
        monitor.stop()
        replay, _ = read_bag(replay_bag)
        yield {'live': live, 'live_conns': live_conns, 'replay': replay, 'k': k,
               'used': used, 'play_err': play_err, 'live_bag': live_bag,
               'wall_before_play_ns': wall_before_play_ns}
    finally:
        for p in procs:
            if isinstance(p, NodeProcess):
                if p.proc.poll() is None:
                    p.proc.kill()
                    p.proc.communicate()
            elif p.poll() is None:
                p.kill()
                p.communicate()
        probe.close()


def test_replayed_stream_gives_the_live_alarms_and_indicators(round_trip):
    """
    Replayed on sim time from the same first message, the monitor says what it said live.

    Same samples, same code: the alarms (check, levels, reason, value, limit, sample
    time, text) and every indicator row must be equal exactly, not within a tolerance.
    The input check is left out: its STALE and OK are decided on the wall clock.
    """
    live, replay = round_trip['live'], round_trip['replay']
    live_in, replay_in = last_input(live), last_input(replay)
    for inp in (live_in, replay_in):        # each monitor used every message it received
        restarts = inp['stream restarts (time went back)']
        assert inp['lost samples (total)'] == '0' and restarts == '0', inp
        assert inp['messages used'] == inp['messages received'], inp
    a_live, a_replay = alarms(live), alarms(replay)
    levels = {dict(a[4])['to'] for a in a_live}
    assert levels & {'WARN', 'ERROR'}, a_live          # the crack was seen live
    assert a_replay == a_live
    # indicators/all goes out only while subscribed: the live recorder subscribed once
    # the monitor's publisher was seen, so the live bag may lack its first frames
    f_live, f_replay = frames(live), frames(replay)
    assert len(f_live) > 20
    start = int(np.searchsorted(f_replay[:, 0], f_live[0, 0]))
    assert start + len(f_live) == len(f_replay), (start, len(f_live), len(f_replay))
    assert np.array_equal(f_replay[start:], f_live)
    first_alarm_s = min(float(dict(a[4])['time (s)']) for a in a_live)
    assert f_live[0, 0] < first_alarm_s - 1.0       # the rows compared cover the alarms


def test_replay_monitor_ran_on_the_bag_clock(round_trip):
    """With --clock and use_sim_time the monitor's diagnostics carry the recorded times."""
    live, replay = round_trip['live'], round_trip['replay']
    vib = live[f'{NS}/vibration']
    lo, hi = vib[0][0], vib[-1][0]
    stamps = [arr.header.stamp.sec * 1_000_000_000 + arr.header.stamp.nanosec
              for _, arr in replay['/diagnostics']
              if any(st.name.startswith(f'{NS}/monitor: ') for st in arr.status)]
    assert stamps
    later = [s for s in stamps if s > 0]
    assert later and all(lo - 1e9 <= s <= hi + 1e9 for s in later), (lo, hi, stamps[:5])
    assert round_trip['wall_before_play_ns'] > hi + 5e9     # the wall clock had moved on


def test_recorded_stream_is_continuous_and_counted(round_trip):
    """The recorder's bag: counts in metadata.yaml, first_index without gap, labels."""
    live = round_trip['live']
    meta = yaml.safe_load((round_trip['live_bag'] / 'metadata.yaml').read_text())
    info = meta['rosbag2_bagfile_information']
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in info['topics_with_message_count']}
    assert counts == {t: len(live.get(t, [])) for t in counts} and set(live) <= set(counts)
    assert info['message_count'] == sum(counts.values())
    vib = [m for _, m in live[f'{NS}/vibration']]
    stamps = [stamp(m) for m in vib]
    n = [m.layout.dim[0].size for m in vib]
    assert len(vib) > 300                                    # more than 6 s of stream
    for a, b, size in zip(stamps, stamps[1:], n):
        assert (b.t0_ns, b.rate_hz) == (a.t0_ns, a.rate_hz)
        assert b.first_index == a.first_index + size         # no gap, no repeat
    times = np.array([t for t, _ in live[f'{NS}/vibration']])
    assert np.all(np.diff(times) >= 0)
    faults = live[f'{NS}/fault_state']
    assert faults and any(np.isclose(m.data[list(m.layout.dim[1].label.split(',')).index(
        'crack_length_m')], CRACK['crack_length_m']) for _, m in faults)


def test_recorded_qos_is_the_publishers_offer(round_trip):
    """metadata.yaml: each topic's offered_qos_profiles as its publisher offered them."""
    meta = yaml.safe_load((round_trip['live_bag'] / 'metadata.yaml').read_text())
    topics = {t['topic_metadata']['name']: t['topic_metadata']
              for t in meta['rosbag2_bagfile_information']['topics_with_message_count']}
    expect = {  # (reliability, durability): 1 reliable / 1 transient local, 2 the others
        f'{NS}/vibration': (1, 2),          # reliable:=true, volatile
        f'{NS}/fault_state': (1, 1),        # reliable, transient local
        f'{NS}/alarm': (1, 2), f'{NS}/indicators/all': (1, 2), '/diagnostics': (1, 2)}
    for name, (rel, dur) in expect.items():
        text = topics[name]['offered_qos_profiles']
        assert isinstance(text, str)                   # a YAML string, as rosbag2 writes
        profiles = yaml.safe_load(text)
        assert profiles and all((p['reliability'], p['durability']) == (rel, dur)
                                for p in profiles), (name, profiles)


def raw_messages(path: Path) -> dict[str, list[tuple[int, bytes]]]:
    out: dict[str, list] = {}
    with Reader(path) as reader:
        for c, t, raw in reader.messages():
            out.setdefault(c.topic, []).append((t, bytes(raw)))
    return out


def offered(path: Path) -> dict[str, list[tuple[int, int]]]:
    """{topic: [(reliability, durability)]} of metadata.yaml."""
    meta = yaml.safe_load((path / 'metadata.yaml').read_text())
    return {t['topic_metadata']['name']: [(p['reliability'], p['durability']) for p in
                                          yaml.safe_load(t['topic_metadata']
                                                         ['offered_qos_profiles'])]
            for t in meta['rosbag2_bagfile_information']['topics_with_message_count']}


def test_play_rate_and_qos_recorded_back_byte_for_byte(tmp_path):
    """
    A simulate bag played at --rate 2 and recorded: same bytes, half the span, its QoS.

    The span's tolerance (10 % of the halved span) is the wall-clock scheduling of two
    Python processes on a shared machine; the bytes and the QoS are exact.  A second
    recorder with ``--duration 0.5`` ends by itself with a complete bag.
    """
    src, rec_all, rec_short = tmp_path / 'src', tmp_path / 'all', tmp_path / 'short'
    done = subprocess.run([sys.executable, '-m', 'gear_vib_sim.apps.cli', 'simulate',
                           '--duration', '2', '--out', str(src), '--channels',
                           'pinion_y_accel', '--quiet'], env=node_env(), cwd=ROOT,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    probe = Probe('rate_probe')
    try:
        rec = gear_vib('record', '--topics', '/vibration,/fault_state', '--out', str(rec_all))
        short = gear_vib('record', '--topics', '/vibration', '--out', str(rec_short),
                         '--duration', '0.5')
        wait_for(probe, lambda: sum(n == 'gear_vib_record' for n, _ in
                                    probe.node.get_node_names_and_namespaces()) == 2,
                 60, 'both recorders up')
        play = gear_vib('play', str(src), '--rate', '2', '--delay', '4')
        wait_for(probe, lambda: sum(i.node_name == 'gear_vib_record' for i in
                                    probe.node.get_subscriptions_info_by_topic('/vibration'))
                 == 2, 4, 'both recorders subscribed during the delay')
        _, err = play.communicate(timeout=60)
        assert play.returncode == 0, err
        probe.spin_for(1.0)
        code, err = stop(rec)
        assert code == 0, err
        _, err = short.communicate(timeout=30)          # ended by --duration
        assert short.returncode == 0, err
    finally:
        for p in ('rec', 'short', 'play'):
            proc = locals().get(p)
            if proc is not None and proc.poll() is None:
                proc.kill()
                proc.communicate()
        probe.close()
    a, b = raw_messages(src), raw_messages(rec_all)
    for topic in ('/vibration', '/fault_state'):
        assert [m for _, m in b[topic]] == [m for _, m in a[topic]], topic
    span_src = a['/vibration'][-1][0] - a['/vibration'][0][0]
    span_rec = b['/vibration'][-1][0] - b['/vibration'][0][0]
    assert span_rec == pytest.approx(span_src / 2, rel=0.1)
    assert offered(rec_all) == {'/vibration': [(2, 2)], '/fault_state': [(1, 1)]}
    c = raw_messages(rec_short)['/vibration']
    assert (rec_short / 'metadata.yaml').is_file()
    assert 0 < c[-1][0] - c[0][0] <= 0.5e9 + 0.2e9 and len(c) < len(a['/vibration'])


def test_play_loop_starts_again_and_ctrl_c_ends_it(tmp_path):
    """--loop: the first message comes again after the last; Ctrl-C ends it, exit 0."""
    from std_msgs.msg import Float64MultiArray
    src = tmp_path / 'src'
    done = subprocess.run([sys.executable, '-m', 'gear_vib_sim.apps.cli', 'simulate',
                           '--duration', '0.2', '--out', str(src), '--channels',
                           'pinion_y_accel', '--quiet'], env=node_env(), cwd=ROOT,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    probe = Probe('loop_probe')
    play = None
    try:
        got = probe.listen('/vibration', msg_type=Float64MultiArray)
        play = gear_vib('play', str(src), '--loop', '--delay', '2')
        wait_for(probe, lambda: len(got) >= 35, 60, 'three passes and more')
        firsts = [Stamp.parse(m.layout.dim[0].label).first_index for m in got]
        code, err = stop(play)
        assert code == 0, err
    finally:
        if play is not None and play.poll() is None:
            play.kill()
            play.communicate()
        probe.close()
    n = 10                                                 # 0.2 s of 20 ms messages
    one_pass = [i * 1024 for i in range(n)]
    # the first messages may go before the best-effort subscription has matched
    wrap = next(i for i in range(1, len(firsts)) if firsts[i] == 0)
    assert firsts[wrap - 1] == one_pass[-1]
    assert firsts[wrap:wrap + 2 * n] == one_pass * 2


@pytest.mark.parametrize('args, name', [
    (['play', 'NOBAG'], 'BAG'),
    (['play', 'BROKEN'], 'BAG'),
    (['play', 'SRC', '--rate', '0'], '--rate'),
    (['play', 'SRC', '--topics', '/nothing'], '--topics'),
    (['play', 'SRC', '--clock', '-1'], '--clock'),
    (['record', '--out', 'SRC'], '--out'),
    (['record', '--out', 'NEW', '--duration', 'nan'], '--duration'),
])
def test_bad_arguments_name_the_parameter(tmp_path, args, name):
    """Exit 2 with the parameter named, nothing written, nothing published."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    src, broken = tmp_path / 'src', tmp_path / 'broken'
    with Writer(src, version=8, storage_plugin=StoragePlugin.MCAP) as w:
        c = w.add_connection('/x', 'std_msgs/msg/Float64', typestore=STORE)
        w.write(c, 1, STORE.serialize_cdr(STORE.types['std_msgs/msg/Float64'](data=1.0),
                                          'std_msgs/msg/Float64'))
    broken.mkdir()
    (broken / 'metadata.yaml').write_text('rosbag2_bagfile_information: {}\n')
    sub = {'NOBAG': str(tmp_path / 'nobag'), 'SRC': str(src), 'NEW': str(tmp_path / 'new'),
           'BROKEN': str(broken)}
    done = subprocess.run([sys.executable, '-m', 'gear_vib_sim.apps.cli',
                           *[sub.get(a, a) for a in args]], env=node_env(), cwd=ROOT,
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and f'invalid parameter {name}' in done.stderr, done.stderr
    assert 'Traceback' not in done.stderr
    assert not (tmp_path / 'new').exists()
