"""Benchmark: the simulator node against the wall clock, as a consumer sees it.

    python bench/bench_simulator.py [--duration 60] [-p name:=value ...]

Starts the node in its own process (real DDS, its own ROS_DOMAIN_ID), subscribes to its
vibration topic and prints: start-up time to the first message, samples received against
elapsed wall time x sample rate, lost/duplicated samples across messages (from the time
channel), publish lateness (receive time minus the time of the message's last sample:
median, 99th percentile, max) and the node's CPU use (utime + stime from /proc).
"""
import argparse
import os
import random
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault('ROS_DOMAIN_ID', str(random.randint(102, 200) % 101 + 1))
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

import numpy as np  # noqa: E402
import rclpy  # noqa: E402
from rclpy.qos import qos_profile_sensor_data  # noqa: E402
from rcl_interfaces.srv import SetParameters  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402

from gear_vib_sim.channel_layout import decode  # noqa: E402


def _stat(pid: int) -> list[str]:
    return Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()


def cpu_seconds(pid: int) -> float:
    """utime + stime of the node and of its live child processes (the build worker)."""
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


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument('--duration', type=float, default=60.0)
    ap.add_argument('-p', action='append', default=[], dest='params')
    ap.add_argument('--change-every', type=float, default=0.0, metavar='S',
                    help='change the crack (alternating two sizes) every S seconds through '
                         'set_parameters, to show that the rebuild never stalls publishing')
    args = ap.parse_args()
    ros_args = ['--ros-args', '-r', '__ns:=/bench']
    for p in args.params:
        ros_args += ['-p', p]
    rclpy.init()
    node = rclpy.create_node('bench_probe')
    rx = []  # (receive time ROS s, receive monotonic, first t, last t, n)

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
    proc = subprocess.Popen([sys.executable, '-m', 'gear_vib_sim.simulator_node', *ros_args],
                            cwd=ROOT, env=dict(os.environ, PYTHONPATH=str(ROOT)),
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    while not rx and time.monotonic() - t_start < 30:
        rclpy.spin_once(node, timeout_sec=0.01)
    startup = time.monotonic() - t_start
    cpu0, wall0 = cpu_seconds(proc.pid), time.monotonic()
    client = node.create_client(SetParameters, '/bench/simulator/set_parameters')
    changes, next_change, futures = 0, wall0 + args.change_every, []
    while time.monotonic() - wall0 < args.duration:
        rclpy.spin_once(node, timeout_sec=0.005)
        if args.change_every > 0 and time.monotonic() >= next_change:
            next_change += args.change_every
            depth = 1.0e-3 if changes % 2 == 0 else 0.5e-3
            req = SetParameters.Request()
            req.parameters = [
                Parameter('crack_depth_m', value=depth).to_parameter_msg(),
                Parameter('crack_length_m', value=0.008 + 0.001 * (changes % 10)
                          ).to_parameter_msg()]
            futures.append(client.call_async(req))
            changes += 1
    cpu1, wall1 = cpu_seconds(proc.pid), time.monotonic()
    proc.send_signal(2)
    code = proc.wait(timeout=15)
    node.destroy_node()
    rclpy.shutdown()

    fs = 51200.0
    rx = rx[1:]  # the first message marks the start
    samples = sum(r[4] for r in rx)
    wall = rx[-1][1] - rx[0][1]
    expected = wall * fs + rx[0][4]
    t_all = np.concatenate([r[5] for r in rx])
    steps = np.round(np.diff(t_all) * fs).astype(int)
    lost = int(np.sum(steps[steps > 1] - 1))
    dup = int(np.sum(steps < 1))
    late = np.array([r[0] - (r[3] + 1 / fs) for r in rx]) * 1e3
    print(f'simulator node, {args.duration:.0f} s at the defaults'
          + (f' with {" ".join(args.params)}' if args.params else ''))
    print(f'  start-up to the first message: {startup:.2f} s (process start, imports, '
          'model build)')
    print(f'  samples received: {samples}, expected from wall time x {fs:g} Hz: '
          f'{expected:.0f}  (ratio {samples / expected:.5f}, '
          f'{abs(samples / expected - 1) * 100:.3f} %)')
    print(f'  lost samples: {lost}, duplicated or out-of-order: {dup}, messages: {len(rx)}')
    print(f'  publish lateness (receive - last sample time): median {np.median(late):.2f} ms, '
          f'99th percentile {np.percentile(late, 99):.2f} ms, max {late.max():.2f} ms')
    print(f'  jitter of the lateness: p99 - median {np.percentile(late, 99) - np.median(late):.2f}'
          f' ms (publish period 20 ms)')
    print(f'  node CPU (with its build worker): {100 * (cpu1 - cpu0) / (wall1 - wall0):.1f} % '
          'of one core')
    if args.change_every > 0:
        ok = sum(1 for f in futures if f.done() and all(r.successful for r in f.result().results))
        print(f'  crack changes sent: {changes} (every {args.change_every:g} s), accepted: {ok}; '
              f'messages later than one period (20 ms): {int(np.sum(late > 20.0))}')
    print(f'  exit code on SIGINT: {code}')


if __name__ == '__main__':
    main()
