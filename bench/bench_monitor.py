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
Benchmark of the monitor node: CPU per second of a 51.2 kHz stream, and alarm latency.

Starts the monitor node in its own process (``python -m gear_vib_sim.ros.monitor_node``, as a
user runs it; BLAS pinned to one thread by the node itself) and feeds it, over real DDS,
a vibration stream published by this script exactly as the simulator publishes it: 1024
samples of all ten default channels every 20 ms, paced to the wall clock, ``time_s`` in ROS
time.  The signal is the simulator's model (``gear_vib_sim.physics.Simulator``, 2000 rpm,
measurement noise 20 m/s^2), computed in lockstep for a healthy and a cracked pinion
(through the width, q0 = q2 = 1.5 mm) so that the stream can switch from one to the other
at any sample.

1. **CPU**: after the windows filled and the baseline was learned, the monitor process's
   CPU time (user + system, all threads, from /proc) over ``--seconds`` of stream, divided
   by the stream time: the fraction of one core it needs.  Over the same seconds a bare
   rclpy subscriber (takes every message, batched, does nothing) shows the floor any
   Python consumer of the stream pays on this machine at that moment.  Printed first:
   the pure core alone on the same stream (no ROS, hot loop).  The number of
   indicator frames it published meanwhile is checked, so a monitor that stopped keeping
   up cannot pass.
   Limit: 5 %.
2. **Latency**: ``--trials`` times, the stream switches to the cracked gear at a random
   sample; the latency is the time at which this script receives the first alarm
   transition (WARN or ERROR, ``alarm`` topic) minus the ROS time of that first cracked
   sample.  Hold times are set to 0 for this part (a hold time is a deliberate delay that
   adds to it one to one).  Limit: one window (10 revolutions, 0.3 s) plus one publish
   period (20 ms).  Then the stream returns to healthy and waits until every check is OK.

Plain script: ``python bench/bench_monitor.py [--seconds 30] [--trials 8]``; extra
``-p name:=value`` arguments go to the monitor.  Exit code 1 if a limit is exceeded.

Side by side: ``--baseline-tree DIR`` runs a second monitor from another copy of the
package (``git worktree add /tmp/base <commit>``, or ``git archive <commit> gear_vib_sim |
tar -x -C DIR``) on the same stream over the same seconds, and prints its CPU and the
ratio: on a noisy machine the only comparison of two versions that means something.
"""
from __future__ import annotations

import argparse
import array
import os
from pathlib import Path
import random
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('ROS_DOMAIN_ID', str(random.Random().randint(102, 200) % 101 + 1))
for _var in ('OPENBLAS_NUM_THREADS', 'OMP_NUM_THREADS', 'MKL_NUM_THREADS'):
    os.environ.setdefault(_var, '1')

# E402: these imports need the sys.path entry and the environment set above.
from diagnostic_msgs.msg import DiagnosticStatus  # noqa: E402
from gear_vib_sim.physics.equations import CHANNEL_UNITS  # noqa: E402
from gear_vib_sim.physics.params import DEFAULT_CHANNELS  # noqa: E402
from gear_vib_sim.physics.simulator import Simulator  # noqa: E402
from gear_vib_sim.signal_processing import stream as layout  # noqa: E402
from gear_vib_sim.signal_processing.monitor_config import MONITOR_ALARM_GROUPS  # noqa: E402
import numpy as np  # noqa: E402
import rclpy  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.qos import qos_profile_sensor_data, QoSProfile, ReliabilityPolicy  # noqa: E402
from std_msgs.msg import Float64MultiArray, MultiArrayDimension  # noqa: E402

FS = 51200.0
BLOCK = 1024
PERIOD = BLOCK / FS
NS = '/bench_monitor'
WINDOW_REVS = 10
SHAFT_HZ = 2000.0 / 60.0
CPU_LIMIT = 0.05
LATENCY_LIMIT = WINDOW_REVS / SHAFT_HZ + PERIOD
RELIABLE = QoSProfile(depth=200, reliability=ReliabilityPolicy.RELIABLE)


def thread_cpu(pid: int) -> dict[str, float]:
    """CPU seconds per thread name of a process."""
    out: dict[str, float] = {}
    for tid in os.listdir(f'/proc/{pid}/task'):
        try:
            with open(f'/proc/{pid}/task/{tid}/stat', encoding='ascii') as f:
                text = f.read()
        except OSError:
            continue
        name = text[text.find('(') + 1:text.rfind(')')]
        fields = text.rsplit(')', 1)[1].split()
        out[name] = out.get(name, 0.0) + (int(fields[11]) + int(fields[12])) / os.sysconf(
            'SC_CLK_TCK')
    return out


def proc_cpu(pid: int) -> float:
    """CPU seconds (user + system, all threads) of a process."""
    with open(f'/proc/{pid}/stat', encoding='ascii') as f:
        fields = f.read().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def minor_faults(pid: int) -> int:
    """Minor page faults of a process so far."""
    with open(f'/proc/{pid}/stat', encoding='ascii') as f:
        return int(f.read().rsplit(')', 1)[1].split()[7])


# The floor any Python ROS 2 consumer of this stream pays: a node that takes every
# vibration message (batched like the monitor, one wake-up per 0.1 s) and does nothing
# with it.  It runs beside the monitor over the same seconds, so it shares the machine's
# noise: the monitor's CPU minus this one is what the monitor's own work costs.
BARE = """
import sys, time, rclpy
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray
rclpy.init(); node = rclpy.create_node('bare_subscriber')
qos = QoSProfile(depth=200, reliability=ReliabilityPolicy.BEST_EFFORT,
                 history=HistoryPolicy.KEEP_LAST)
sub = node.create_subscription(Float64MultiArray, sys.argv[1], lambda m: None, qos)
while rclpy.ok():
    time.sleep(0.1)
    while True:
        with sub.handle:
            if sub.handle.take_message(sub.msg_type, sub.raw) is None:
                break
"""


class Stream:
    """Healthy and cracked simulations in lockstep, published as vibration messages."""

    def __init__(self, node, noise: float):
        names = ['pinion_angle', *DEFAULT_CHANNELS]
        base = {'noise_accel_mps2': noise, 'noise_disp_m': 1e-9}
        self.healthy = Simulator(base, channels=names)
        self.cracked = Simulator({**base, 'crack_depth_m': 1.5e-3, 'crack_length_m': 0.02,
                                  'crack_depth_end_m': 1.5e-3}, channels=names)
        self.names = ['time_s', *names]
        self.pub = node.create_publisher(Float64MultiArray, f'{NS}/vibration',
                                         qos_profile_sensor_data)
        self.node = node
        self.t0 = node.get_clock().now().nanoseconds * 1e-9
        self.wall0 = time.monotonic()
        self.n = 0
        self.fault_from: int | None = None     # sample index where the crack starts

    def restart_clock(self) -> None:
        """Sample n is at ROS time t0 + n / fs, published once it is in the past."""
        self.t0 = self.node.get_clock().now().nanoseconds * 1e-9 - self.n / FS
        self.wall0 = time.monotonic() - self.n / FS

    def due(self) -> bool:
        return (time.monotonic() - self.wall0) * FS >= self.n + BLOCK

    def publish(self) -> None:
        h = self.healthy.step(BLOCK)
        c = self.cracked.step(BLOCK)
        labels, rows = layout.encode(h, CHANNEL_UNITS, self.names)
        if self.fault_from is not None and self.fault_from < self.n + BLOCK:
            _, rc = layout.encode(c, CHANNEL_UNITS, self.names)
            k = max(self.fault_from - self.n, 0)
            rows[k:] = rc[k:]
        rows[:, 0] += self.t0
        msg = Float64MultiArray()
        n, m = rows.shape
        msg.layout.dim = [MultiArrayDimension(label='samples', size=n, stride=n * m),
                          MultiArrayDimension(label=','.join(labels), size=m, stride=m)]
        msg.data = array.array('d', rows.tobytes())
        self.pub.publish(msg)
        self.n += BLOCK

    def time_of(self, index: int) -> float:
        return self.t0 + index / FS


def core_cost(noise: float, n_messages: int = 1500) -> float:
    """
    Return the CPU ms per message of the pure core on the same stream.

    CPU ms per message of the pure core (Monitor.on_message, no ROS) on the same
    stream, in a hot loop after the windows filled and the baseline was learned.
    """
    from gear_vib_sim.signal_processing.monitor import Monitor
    from gear_vib_sim.signal_processing.monitor_config import MonitorConfig
    names = ['pinion_angle', *DEFAULT_CHANNELS]
    sim = Simulator({'noise_accel_mps2': noise, 'noise_disp_m': 1e-9}, channels=names)
    msgs = []
    for _ in range(n_messages):
        labels, rows = layout.encode(sim.step(BLOCK), CHANNEL_UNITS, ['time_s', *names])
        msgs.append(([layout.SAMPLES_LABEL, ','.join(labels)], list(rows.shape),
                     [rows.size, rows.shape[1]], array.array('d', rows.tobytes())))
    mon = Monitor(MonitorConfig.from_params(), 0.0)
    warm = n_messages // 3
    t0 = 0.0
    for k, (lbl, (n, c), strides, data) in enumerate(msgs):
        if k == warm:
            t0 = time.thread_time()
        mon.on_message(lbl, [n, c], strides, 0, data, k * PERIOD, k * PERIOD)
    return (time.thread_time() - t0) / (n_messages - warm) * 1e3


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().split('\n')[0])
    parser.add_argument('--seconds', type=float, default=30.0, help='CPU measurement (s)')
    parser.add_argument('--trials', type=int, default=8, help='latency trials')
    parser.add_argument('--noise', type=float, default=20.0, help='noise_accel_mps2')
    parser.add_argument('-p', dest='params', action='append', default=[],
                        help='monitor parameter name:=value')
    parser.add_argument('--baseline-tree', type=Path, default=None,
                        help='a second copy of the package to run side by side')
    args = parser.parse_args()
    ms = core_cost(args.noise)
    print(f'core alone (Monitor.on_message, no ROS, hot loop): {ms:.3f} ms per message = '
          f'{100 * ms / 1e3 / PERIOD:.2f} % of one core')

    holds = [f'alarms.{g}.hold_s:=0.0' for g in MONITOR_ALARM_GROUPS]
    ros_args = ['--ros-args', '-r', f'__ns:={NS}']
    for p in holds + args.params:
        ros_args += ['-p', p]
    log = tempfile.TemporaryFile('w+')    # a file, not a pipe: a full pipe stalls the node
    mon = subprocess.Popen([sys.executable, '-m', 'gear_vib_sim.ros.monitor_node', *ros_args],
                           cwd=ROOT, stdout=subprocess.DEVNULL, stderr=log, text=True)
    bare = subprocess.Popen([sys.executable, '-c', BARE, f'{NS}/vibration'], cwd=ROOT,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    base = None
    if args.baseline_tree is not None:
        tree = args.baseline_tree.resolve()
        base_args = ['--ros-args', '-r', f'__ns:={NS}_baseline', '-r',
                     f'vibration:={NS}/vibration']
        for p in holds + args.params:
            base_args += ['-p', p]
        # the node's module in that tree (older trees have no subpackages)
        module = ('gear_vib_sim.ros.monitor_node'
                  if (tree / 'gear_vib_sim' / 'ros' / 'monitor_node.py').is_file()
                  else 'gear_vib_sim.monitor_node')
        base = subprocess.Popen([sys.executable, '-m', module, *base_args], cwd=tree,
                                env={**os.environ, 'PYTHONPATH': str(tree)},
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    rclpy.init()
    node = rclpy.create_node('bench_monitor')
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    frames: list[float] = []
    alarms: list[tuple[float, DiagnosticStatus]] = []
    node.create_subscription(Float64MultiArray, f'{NS}/indicators/all',
                             lambda m: frames.append(time.monotonic()), RELIABLE)
    base_frames: list[float] = []
    node.create_subscription(Float64MultiArray, f'{NS}_baseline/indicators/all',
                             lambda m: base_frames.append(time.monotonic()), RELIABLE)
    node.create_subscription(
        DiagnosticStatus, f'{NS}/alarm',
        lambda m: alarms.append((node.get_clock().now().nanoseconds * 1e-9, m)), RELIABLE)
    base_alarms: list[tuple[float, DiagnosticStatus]] = []
    node.create_subscription(
        DiagnosticStatus, f'{NS}_baseline/alarm',
        lambda m: base_alarms.append((node.get_clock().now().nanoseconds * 1e-9, m)),
        RELIABLE)
    stream = Stream(node, args.noise)

    def run_for(seconds: float, until=None) -> bool:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            while stream.due():
                stream.publish()
            if until is not None and until():
                return True
            wait = stream.wall0 + (stream.n + BLOCK) / FS - time.monotonic()
            ex.spin_once(timeout_sec=max(0.0, min(wait, 0.005)))
        return until is not None and until()

    code = 0
    try:
        start = time.monotonic()
        while stream.pub.get_subscription_count() < 2 + (base is not None):
            ex.spin_once(timeout_sec=0.05)
            if time.monotonic() - start > 30:
                raise RuntimeError('the monitor did not subscribe within 30 s')
        stream.restart_clock()
        # windows full, baseline learned (100 revolutions by default), then 2 s more
        if not run_for(60.0, lambda: len(frames) >= (WINDOW_REVS + 100) / 5 + 10):
            raise RuntimeError('the monitor published no indicators')
        run_for(2.0)
        n0, cpu0, s0, th0 = len(frames), proc_cpu(mon.pid), stream.n, thread_cpu(mon.pid)
        flt0 = minor_faults(mon.pid)
        bare0 = proc_cpu(bare.pid)
        base0 = (proc_cpu(base.pid), len(base_frames)) if base is not None else None
        run_for(args.seconds)
        cpu1, s1, n1, th1 = proc_cpu(mon.pid), stream.n, len(frames), thread_cpu(mon.pid)
        flt1 = minor_faults(mon.pid)
        bare1 = proc_cpu(bare.pid)
        base1 = (proc_cpu(base.pid), len(base_frames)) if base is not None else None
        stream_s = (s1 - s0) / FS
        revs = stream_s * SHAFT_HZ
        cpu = (cpu1 - cpu0) / stream_s
        got = n1 - n0
        print(f'stream: {stream_s:.1f} s at {FS:g} Hz ({revs:.0f} revolutions, 10 channels, '
              f'{BLOCK} samples per message)')
        print(f'monitor CPU: {cpu1 - cpu0:.2f} s for {stream_s:.1f} s of stream = '
              f'{100 * cpu:.2f} % of one core (limit {100 * CPU_LIMIT:g} %)')
        bare_cpu = (bare1 - bare0) / stream_s
        print(f'  beside it, a bare rclpy subscriber taking the same messages: '
              f'{100 * bare_cpu:.2f} %; what the monitor adds to it: '
              f'{100 * (cpu - bare_cpu):.2f} %')
        if base is not None:
            base_cpu = (base1[0] - base0[0]) / stream_s
            print(f'  beside it, the baseline tree {args.baseline_tree}: {100 * base_cpu:.2f} % '
                  f'({base1[1] - base0[1]} frames); this code / baseline = '
                  f'{cpu / base_cpu:.2f}')
        busy = sorted(((v - th0.get(k, 0.0), k) for k, v in th1.items()), reverse=True)
        print(f'  page faults of the monitor: {(flt1 - flt0) / stream_s:.0f} per s')
        print('  by thread: ' + ', '.join(f'{k} {100 * v / stream_s:.2f} %'
                                          for v, k in busy if v > 0))
        print(f'indicator frames published meanwhile: {got} (about {revs / 5:.0f} expected '
              'at update_revs 5)')
        if cpu >= CPU_LIMIT or got < 0.9 * revs / 5:
            code = 1

        rng = random.Random(1)
        lat: list[float] = []
        split: dict[str, list[tuple[float, float]]] = {'this code': [], 'baseline': []}
        first_check: dict[str, int] = {}

        def first_raised(record, k):
            return next(((t, m) for t, m in record[k:]
                         if m.level in (DiagnosticStatus.WARN, DiagnosticStatus.ERROR)), None)
        for trial in range(args.trials):
            run_for(rng.uniform(0.5, 1.0))
            start = stream.n + BLOCK + rng.randrange(BLOCK)
            stream.fault_from = start
            t_f = stream.time_of(start)
            k0, b0 = len(alarms), len(base_alarms)

            def raised():
                return first_raised(alarms, k0) is not None and (
                    base is None or first_raised(base_alarms, b0) is not None)
            if not run_for(5.0, raised):
                print(f'trial {trial}: no alarm within 5 s')
                code = 1
                continue
            t, m = first_raised(alarms, k0)
            lat.append(t - t_f)
            name = m.name.split(': ', 1)[1]
            first_check[name] = first_check.get(name, 0) + 1
            # latency = window (sample time of the frame's end - first cracked sample)
            #           + processing (receipt of the alarm - that sample time)
            for who, rec, k in (('this code', alarms, k0), ('baseline', base_alarms, b0)):
                hit = first_raised(rec, k)          # None for the baseline when there is none
                if hit is not None:
                    t_end = float({kv.key: kv.value for kv in hit[1].values}['time (s)'])
                    split[who].append((t_end - t_f, hit[0] - t_end))
            run_for(1.0)
            stream.fault_from = None
            k1 = len(alarms)

            def cleared():
                levels = {}
                for _, a in alarms[k0:]:
                    levels[a.name] = a.level
                return len(alarms) > k1 and all(v == DiagnosticStatus.OK
                                                for v in levels.values())
            run_for(10.0, cleared)
        if lat:
            print(f'alarm latency over {len(lat)} trials (sample time of the first cracked '
                  f'sample -> alarm received): median {1e3 * statistics.median(lat):.0f} ms, '
                  f'max {1e3 * max(lat):.0f} ms (limit {1e3 * LATENCY_LIMIT:.0f} ms = one '
                  'window + one publish period)')
            print('first check to raise: ' + ', '.join(f'{k} ({v}x)'
                                                       for k, v in first_check.items()))
            for who, pairs in split.items():
                if pairs:
                    w, p = zip(*pairs)
                    print(f'  {who}: window part (end of the alarming frame - first cracked '
                          f'sample) median {1e3 * statistics.median(w):.0f} ms, max '
                          f'{1e3 * max(w):.0f} ms; processing part (alarm received - end of '
                          f'that frame) median {1e3 * statistics.median(p):.0f} ms, max '
                          f'{1e3 * max(p):.0f} ms')
            if max(lat) >= LATENCY_LIMIT:
                code = 1
    finally:
        bare.kill()
        bare.wait()
        if base is not None:
            base.kill()
            base.wait()
        mon.send_signal(2)
        try:
            mon.wait(timeout=10)
        except subprocess.TimeoutExpired:
            mon.kill()
            mon.wait()
        log.seek(0)
        err = log.read()
        if mon.returncode not in (0, None):
            print(f'monitor exited with {mon.returncode}: {err[-2000:]}')
            code = 1
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    print('PASS' if code == 0 else 'FAIL')
    return code


if __name__ == '__main__':
    np.seterr(all='ignore')
    sys.exit(main())
