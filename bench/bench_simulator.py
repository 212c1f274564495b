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
Benchmark: the simulator node against the wall clock, as a consumer sees it.

    python bench/bench_simulator.py [--duration 60] [-p name:=value ...]
    python bench/bench_simulator.py --duration 30 --change-every 2 --trials 2

Starts the node in its own process (real DDS, its own ROS_DOMAIN_ID), subscribes to its
vibration topic and prints: start-up time to the first message, samples received against
elapsed wall time x sample rate, lost/duplicated samples across messages (from the time
channel), lateness at the receiver (receive time minus the time of the message's last
sample: median, 99th percentile, max), lateness at the publisher (the node's own record:
publish instant minus the instant the message fell due, logged at shutdown) and the node's
CPU use (utime + stime from /proc, with its build worker).

With ``--change-every S`` the crack is changed every S seconds (each change a rebuild of
the stiffness and the propagators), and runs without changes are interleaved with the runs
with changes (``--trials`` of each, baseline first), so that the lateness the rebuilds add
can be told from what this machine's scheduler does anyway: on a shared 2-core machine a
process that only sleeps 5 ms at a time is woken 30-70 ms late a few times a minute.
"""
import argparse
import os
from pathlib import Path
import random
import re
import subprocess
import sys
import tempfile
import time

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault('ROS_DOMAIN_ID', str(random.randint(102, 200) % 101 + 1))
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

# E402: these imports need the sys.path entry and the environment set above.
from gear_vib_sim.signal_processing.stream import decode  # noqa: E402
import numpy as np  # noqa: E402
from rcl_interfaces.srv import SetParameters  # noqa: E402
import rclpy  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import qos_profile_sensor_data  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402


def _stat(pid: int) -> list[str]:
    return Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()


def cpu_seconds(pid: int) -> float:
    """Return utime + stime of the node and of its live child processes (the build worker)."""
    total = 0.0
    for entry in Path('/proc').iterdir():
        if not entry.name.isdigit():
            continue
        try:
            f = _stat(int(entry.name))
        except OSError:
            continue
        if int(entry.name) == pid or int(f[1]) == pid:
            total += int(f[11]) + int(f[12])
    return total / os.sysconf('SC_CLK_TCK')


# the machine's own scheduling noise: a process that only sleeps 5 ms at a time
SLEEPER = """
import sys, time
end = time.monotonic() + float(sys.argv[1]); last = time.monotonic(); gaps = []
while last < end:
    time.sleep(0.005); now = time.monotonic(); gaps.append(now - last - 0.005); last = now
print(len(gaps), sum(g > 0.020 for g in gaps), max(gaps) * 1e3)
"""


def run(duration: float, params: list[str], change_every: float,
        kind: str = 'crack') -> dict:
    """One run of the node; returns the figures (see the module docstring)."""
    ros_args = ['--ros-args', '-r', '__ns:=/bench']
    for p in params:
        ros_args += ['-p', p]
    node = rclpy.create_node('bench_probe')
    rx = []  # (receive time ROS s, receive monotonic, first t, last t, n, times)

    def cb(msg):
        now = node.get_clock().now().nanoseconds * 1e-9
        mono = time.monotonic()
        d = msg.layout.dim
        b = decode([x.label for x in d], [x.size for x in d], [x.stride for x in d],
                   msg.layout.data_offset, msg.data)
        t = b.column('time_s')
        rx.append((now, mono, t[0], t[-1], b.n, t))

    node.create_subscription(Float64MultiArray, '/bench/vibration', cb, qos_profile_sensor_data)
    t_start = time.monotonic()
    log = tempfile.TemporaryFile('w+')    # a file, not a pipe: a full pipe stalls the node
    proc = subprocess.Popen([sys.executable, '-m', 'gear_vib_sim.ros.simulator_node', *ros_args],
                            cwd=ROOT, env=dict(os.environ, PYTHONPATH=str(ROOT)),
                            stdout=subprocess.DEVNULL, stderr=log, text=True)
    while not rx and time.monotonic() - t_start < 30:
        rclpy.spin_once(node, timeout_sec=0.01)
    startup = time.monotonic() - t_start
    cpu0, wall0 = cpu_seconds(proc.pid), time.monotonic()
    sleeper = subprocess.Popen([sys.executable, '-c', SLEEPER, str(duration)],
                               stdout=subprocess.PIPE, text=True)
    client = node.create_client(SetParameters, '/bench/simulator/set_parameters')
    changes, next_change, futures = 0, wall0 + change_every, []
    while time.monotonic() - wall0 < duration:
        rclpy.spin_once(node, timeout_sec=0.005)
        if change_every > 0 and time.monotonic() >= next_change:
            next_change += change_every
            req = SetParameters.Request()
            if kind == 'load':      # 60 -> 5 N m lifts the teeth apart for a while
                req.parameters = [Parameter('load_torque_nm', value=5.0 if changes % 2 == 0
                                            else 60.0).to_parameter_msg()]
            else:
                depth = 1.0e-3 if changes % 2 == 0 else 0.5e-3
                req.parameters = [
                    Parameter('crack_depth_m', value=depth).to_parameter_msg(),
                    Parameter('crack_length_m', value=0.008 + 0.001 * (changes % 10)
                              ).to_parameter_msg()]
            futures.append(client.call_async(req))
            changes += 1
    cpu1, wall1 = cpu_seconds(proc.pid), time.monotonic()
    proc.send_signal(2)
    proc.wait(timeout=15)
    log.seek(0)
    err = log.read()
    node.destroy_node()

    fs = 51200.0
    rx = rx[1:]  # the first message marks the start
    samples = sum(r[4] for r in rx)
    # elapsed wall time between the first and the last message, robust to either of them
    # being received late: the stream time between them plus the change in the typical
    # (median of 50) receive offset from the start to the end of the run
    off = np.array([r[1] - r[3] for r in rx])
    wall = (rx[-1][3] - rx[0][3]) + (np.median(off[-50:]) - np.median(off[:50]))
    t_all = np.concatenate([r[5] for r in rx])
    steps = np.round(np.diff(t_all) * fs).astype(int)
    late = np.array([r[0] - (r[3] + 1 / fs) for r in rx]) * 1e3
    m = re.search(r'timing: (\d+) messages; publish lateness median ([\d.]+) ms, p99 '
                  r'([\d.]+) ms, max ([\d.]+) ms; later than one period \(([\d.]+) ms\): '
                  r'(\d+)', err)
    wakes, wakes_late, wake_max = sleeper.communicate(timeout=30)[0].split()
    return {
        'sleeper': (int(wakes), int(wakes_late), float(wake_max)),
        'startup': startup, 'samples': samples, 'expected': wall * fs + rx[0][4],
        'lost': int(np.sum(steps[steps > 1] - 1)), 'dup': int(np.sum(steps < 1)),
        'messages': len(rx), 'late': late, 'cpu': 100 * (cpu1 - cpu0) / (wall1 - wall0),
        'changes': changes, 'code': proc.returncode,
        'accepted': sum(1 for f in futures
                        if f.done() and all(r.successful for r in f.result().results)),
        'pub': None if m is None else {
            'messages': int(m[1]), 'median': float(m[2]), 'p99': float(m[3]),
            'max': float(m[4]), 'period': float(m[5]), 'over': int(m[6])},
    }


def timer_thread_work() -> None:
    """
    Print what a change costs the node's publishing thread, without ROS.

    CPU time of Simulator.apply() and of each 20 ms message in the 1.5 s after it, at the
    node's default channels (the build itself runs in the node's worker process).
    """
    from gear_vib_sim.physics.simulator import Simulator
    from gear_vib_sim.physics.params import SIMULATOR_SPECS
    sim = Simulator(None, list(SIMULATOR_SPECS['channels'].default))
    steady = []
    for _ in range(150):
        t = time.thread_time()
        sim.step(1024)
        steady.append(time.thread_time() - t)
    changes = ([{'crack_depth_m': d, 'crack_length_m': 0.008 + 0.001 * k}
                for k, d in enumerate([1e-3, 0.5e-3] * 4)]
               + [{'load_torque_nm': 80.0}, {'load_torque_nm': 60.0},
                  {'pinion_speed_rpm': 2137.0}, {'crack_depth_m': 1e-3},
                  {'pinion_speed_rpm': 2000.0}, 'realign', {'crack_depth_m': 0.5e-3},
                  {'face_width_m': 0.016}, {'face_width_m': 0.02},
                  {'youngs_modulus_pa': 1.8e11}, {'youngs_modulus_pa': 2.068e11},
                  {'pinion_teeth': 20}, 'realign', {'pinion_teeth': 19}, 'realign',
                  {'load_torque_nm': 10.0}, {'load_torque_nm': 60.0}])
    print("publishing-thread work per change (no ROS; CPU ms, the node's 8 channels, "
          '20 ms messages)')
    print(f'  steady state: {1e3 * np.median(steady):.2f} ms per message (median)')
    for c in changes:
        prep = sim.prepare_realign() if c == 'realign' else sim.prepare(c)
        t = time.thread_time()
        sim.apply(prep)
        applied = time.thread_time() - t
        msgs = []
        for _ in range(75):
            t = time.thread_time()
            sim.step(1024)
            msgs.append(time.thread_time() - t)
        msgs = np.array(msgs) * 1e3
        print(f'  {str(c)[:40]:40s} apply {1e3 * applied:5.2f} ms, next 1.5 s: median '
              f'{np.median(msgs):5.2f} ms, max {msgs.max():5.2f} ms per message')


def report(r: dict, label: str) -> None:
    late = r['late']
    print(f'{label}')
    print(f'  start-up to the first message: {r["startup"]:.2f} s (process start, imports, '
          'model build)')
    print(f'  samples received: {r["samples"]}, expected from wall time x 51200 Hz: '
          f'{r["expected"]:.0f}  (ratio {r["samples"] / r["expected"]:.5f}, '
          f'{abs(r["samples"] / r["expected"] - 1) * 100:.3f} %)')
    print(f'  lost samples: {r["lost"]}, duplicated or out-of-order: {r["dup"]}, '
          f'messages: {r["messages"]}')
    print(f'  lateness at the receiver (receive - last sample time): median '
          f'{np.median(late):.2f} ms, p99 {np.percentile(late, 99):.2f} ms, max '
          f'{late.max():.2f} ms; later than one period (20 ms): {int(np.sum(late > 20.0))}')
    pub = r['pub']
    if pub:
        print(f'  lateness at the publisher (publish - due): median {pub["median"]:.2f} ms, '
              f'p99 {pub["p99"]:.2f} ms, max {pub["max"]:.2f} ms; later than one period '
              f'({pub["period"]:g} ms): {pub["over"]} of {pub["messages"]}')
    print(f'  node CPU (with its build worker): {r["cpu"]:.1f} % of one core')
    w = r['sleeper']
    print(f'  the machine meanwhile: a process sleeping 5 ms at a time woke more than 20 ms '
          f'late {w[1]} times of {w[0]} (max {w[2]:.1f} ms late)')
    if r['changes']:
        print(f'  changes sent: {r["changes"]}, accepted: {r["accepted"]}')
    print(f'  exit code on SIGINT: {r["code"]}')


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument('--duration', type=float, default=60.0)
    ap.add_argument('-p', action='append', default=[], dest='params')
    ap.add_argument('--change-every', type=float, default=0.0, metavar='S',
                    help='change the crack (alternating two sizes) every S seconds through '
                         'set_parameters, to show that the rebuild never stalls publishing; '
                         'baseline runs without changes are interleaved')
    ap.add_argument('--change', choices=['crack', 'load'], default='crack',
                    help='what --change-every changes: the crack (a stiffness rebuild) or '
                         'the load between 60 and 5 N m (a transient with contact loss)')
    ap.add_argument('--trials', type=int, default=1,
                    help='runs of each kind (with --change-every: baseline, changes, ...)')
    args = ap.parse_args()
    if args.change_every > 0 and args.trials > 0:
        timer_thread_work()
    rclpy.init()
    extra = f' with {" ".join(args.params)}' if args.params else ''
    kinds = [0.0, args.change_every] if args.change_every > 0 else [0.0]
    results = {k: [] for k in kinds}
    for trial in range(args.trials):
        for every in kinds:
            r = run(args.duration, args.params, every, args.change)
            results[every].append(r)
            what = (f'{args.change} change every {every:g} s' if every
                    else 'no parameter changes')
            report(r, f'simulator node, {args.duration:.0f} s at the defaults{extra}, '
                      f'{what} (trial {trial + 1})')
    rclpy.shutdown()
    if len(kinds) == 2:
        print('side by side (sums over the trials): messages later than one period')
        for every in kinds:
            rs = results[every]
            pub = sum(r['pub']['over'] for r in rs if r['pub'])
            npub = sum(r['pub']['messages'] for r in rs if r['pub'])
            rec = sum(int(np.sum(r['late'] > 20.0)) for r in rs)
            nrec = sum(r['messages'] for r in rs)
            mx = max(r['pub']['max'] for r in rs if r['pub'])
            what = f'changes every {every:g} s' if every else 'baseline       '
            slp = sum(r['sleeper'][1] for r in rs)
            print(f'  {what}: at the publisher {pub} of {npub} (max {mx:.1f} ms), '
                  f'at the receiver {rec} of {nrec}; sleeper woken > 20 ms late: {slp}')


if __name__ == '__main__':
    main()
