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
Benchmark of a fleet: N gearboxes packed into a few processes against one process per node.

    python bench/bench_fleet.py --gearboxes 8,16,32,50 --separate 8,12 --seconds 60

Each gearbox is a simulator (4 accelerometer channels at 51.2 kHz, 20 ms messages,
measurement noise 20 m/s^2, its own noise seed) and a monitor on ``pinion_y_accel`` with
every indicator, over real DDS on this machine's own ROS_DOMAIN_ID.  Two ways to run the
same fleet, in the same run of this script, one after the other for each N:

* **packed**: ``python -m gear_vib_sim.ros.fleet FLEET.yaml --part I/K`` for I < K
  (``--processes``, default one per core): what ``gear-vib fleet`` starts;
* **separate**: one simulator process and one monitor process per gearbox, as
  ``gear-vib simulator`` / ``gear-vib monitor`` run them (each simulator with its own build
  worker).

For each run:

1. **start-up**: from starting the processes until every monitor reports on
   ``/diagnostics`` that it received messages;
2. after a warm-up (baselines learned), over ``--seconds``: **CPU** of every process of
   the run (build workers included, from /proc) per gearbox, and **lost samples** as the
   monitors count them (``lost samples (total)`` of each ``input`` status, difference over
   the window) with the messages they received against those the wall time gives;
3. **memory**: resident memory of every process of the run at the end, per gearbox;
4. **alarm latency**: a crack (q0 = 1.5 mm, 12 mm long) is set on ``--cracked`` gearboxes
   through their simulators' set_parameters_atomically (one build); the latency runs
   from the stamp of the first cracked sample (the ``time_s`` of the simulator's
   ``fault_state`` that announces it) to the receipt of the monitor's FM4 alarm (FM4 with
   absolute limits, no hold time).  Limit as the monitor bench's: one window (10
   revolutions at 2000 rpm) plus one message.  Split as the monitor bench splits it: the
   window part (first cracked sample to the end of the window whose update raised the
   alarm, the alarm's ``time (s)``; the indicator's own, whatever the load) and the
   processing part (from that end to the receipt: what the fleet adds);
5. **lateness**: each simulator's own record, logged when it stops (``timing: ...``):
   median of the medians, largest 99th percentile and maximum, messages later than one
   period;
6. **stop**: SIGINT to every process; the time until all ended.

Real time holds for a run when no sample is lost, the monitors received at least 98 % of
the messages the wall time between two of their statuses gives (no stream slowed down),
and every alarm came within its limit.  The last
lines give the largest N that held for each way.
"""
from __future__ import annotations

import argparse
import os
from pathlib import Path
import random
import re
import signal
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('ROS_DOMAIN_ID', str(random.Random().randint(1, 101)))
for _var in ('OPENBLAS_NUM_THREADS', 'OMP_NUM_THREADS', 'MKL_NUM_THREADS'):
    os.environ.setdefault(_var, '1')

# E402: these imports need the sys.path entry and the environment set above.
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue  # noqa: E402
from rcl_interfaces.srv import SetParametersAtomically  # noqa: E402
import rclpy  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402
import yaml  # noqa: E402

FS = 51200.0
PERIOD_S = 0.02
CHANNELS = ['pinion_x_accel', 'pinion_y_accel', 'gear_x_accel', 'gear_y_accel']
LATENCY_LIMIT_S = 10 / (2000.0 / 60.0) + PERIOD_S
CRACK = {'crack_depth_m': 1.5e-3, 'crack_length_m': 0.012}
FM4 = {'mode': 'absolute', 'warn': 8.0, 'error': 15.0, 'hold_s': 0.0}
RELIABLE = QoSProfile(depth=500, reliability=ReliabilityPolicy.RELIABLE)
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
TIMING = re.compile(r'\[([\w.]+)\.simulator\]: timing: (\d+) messages; publish lateness median '
                    r'([\d.]+) ms, p99 ([\d.]+) ms, max ([\d.]+) ms; later than one period '
                    r'\(([\d.]+) ms\): (\d+)')


def fleet_description(n: int) -> dict:
    """Return the fleet of ``n`` healthy gearboxes, /bench_fleet/gb_<i>."""
    return {
        'defaults': {
            'simulator': {'channels': CHANNELS, 'noise_accel_mps2': 20.0},
            'monitor': {'channel': 'pinion_y_accel', 'alarms': {'fm4': dict(FM4)}},
        },
        'gearboxes': [{'name': f'gb_{i}', 'namespace': f'/bench_fleet/gb_{i}',
                       'simulator': {'noise_seed': i + 1}} for i in range(n)],
    }


def _nest(flat: dict) -> dict:
    out: dict = {}
    for key, value in flat.items():
        *head, last = key.split('.')
        d = out
        for h in head:
            d = d.setdefault(h, {})
        d[last] = value
    return out


def stat(pid: int) -> tuple[float, int] | None:
    """Return (CPU seconds, resident bytes) of a process, None if it is gone."""
    try:
        with open(f'/proc/{pid}/stat', encoding='ascii') as f:
            fields = f.read().rsplit(')', 1)[1].split()
    except OSError:
        return None
    tck = os.sysconf('SC_CLK_TCK')
    return (int(fields[11]) + int(fields[12])) / tck, int(fields[21]) * os.sysconf('SC_PAGE_SIZE')


def tree(pids: list[int]) -> list[int]:
    """Return ``pids`` and all their live descendants."""
    parent = {}
    for d in os.listdir('/proc'):
        if d.isdigit():
            try:
                with open(f'/proc/{d}/stat', encoding='ascii') as f:
                    parent[int(d)] = int(f.read().rsplit(')', 1)[1].split()[1])
            except OSError:
                pass
    out, frontier = list(pids), list(pids)
    while frontier:
        p = frontier.pop()
        kids = [c for c, pp in parent.items() if pp == p]
        out += kids
        frontier += kids
    return out


class Run:
    """One way of running the fleet: its processes, their logs."""

    def __init__(self, mode: str, fleet_file: Path, fleet, processes: int, log_dir: Path):
        self.mode, self.procs, self.logs = mode, [], []
        env = dict(os.environ, PYTHONUNBUFFERED='1',
                   PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get('PYTHONPATH', ''))
        if mode == 'packed':
            start = tempfile.mkdtemp(prefix='start_', dir=log_dir)
            argvs = [[sys.executable, '-m', 'gear_vib_sim.ros.fleet', str(fleet_file),
                      '--part', f'{i}/{processes}', '--start-together', start]
                     for i in range(processes)]
        else:
            argvs = []
            for gb in fleet.gearboxes:
                pf = log_dir / f'{gb.name}.params.yaml'
                pf.write_text(yaml.safe_dump({
                    f'{gb.namespace}/simulator': {'ros__parameters': gb.simulator},
                    f'{gb.namespace}/monitor': {'ros__parameters': _nest(gb.monitor)}}))
                for node in ('simulator', 'monitor'):
                    argvs.append([sys.executable, '-m', f'gear_vib_sim.ros.{node}_node',
                                  '--ros-args', '-r', f'__ns:={gb.namespace}',
                                  '--params-file', str(pf)])
        for i, argv in enumerate(argvs):
            log = open(log_dir / f'{mode}_{i}.log', 'w', encoding='utf-8')
            self.logs.append(log)
            self.procs.append(subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT,
                                               stdin=subprocess.DEVNULL, env=env, cwd=ROOT))

    def pids(self) -> list[int]:
        return tree([p.pid for p in self.procs])

    def usage(self) -> tuple[float, int, int]:
        """Return CPU seconds, resident bytes and the number of processes of the run."""
        cpu = rss = n = 0
        for pid in self.pids():
            s = stat(pid)
            if s is not None:
                cpu += s[0]
                rss += s[1]
                n += 1
        return cpu, rss, n

    def alive(self) -> bool:
        return all(p.poll() is None for p in self.procs)

    def stop(self, timeout_s: float = 20.0) -> float:
        everyone = self.pids()
        start = time.monotonic()
        for p in self.procs:
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        for p in self.procs:
            try:
                p.wait(max(start + timeout_s - time.monotonic(), 0.01))
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        while time.monotonic() - start < timeout_s and any(stat(q) for q in everyone):
            time.sleep(0.02)
        took = time.monotonic() - start
        for log in self.logs:
            log.close()
        return took

    def text(self) -> str:
        return '\n'.join(Path(log.name).read_text(encoding='utf-8', errors='replace')
                         for log in self.logs)


class Listener:
    """The bench's node: monitors' input statuses, FM4 alarms and fault states."""

    def __init__(self, node, namespaces: list[str]):
        self.node = node
        self.input: dict[str, dict[str, str]] = {}
        self.input_at: dict[str, float] = {}
        self.alarm_at: dict[str, float] = {}
        self.alarm_end: dict[str, float] = {}     # sample time of the raising window's end
        self.crack_at: dict[str, float] = {}
        prefixes = {f'{ns}/monitor: input': ns for ns in namespaces}

        def diag(m: DiagnosticArray) -> None:
            for st in m.status:
                ns = prefixes.get(st.name)
                if ns is not None:
                    self.input[ns] = {kv.key: kv.value for kv in st.values}
                    self.input_at[ns] = time.monotonic()
        node.create_subscription(DiagnosticArray, '/diagnostics', diag, RELIABLE)
        for ns in namespaces:
            def alarm(m: DiagnosticStatus, ns=ns) -> None:
                if m.name.endswith(': fm4') and m.level[0] in (1, 2) and ns not in \
                        self.alarm_at:
                    self.alarm_at[ns] = node.get_clock().now().nanoseconds * 1e-9
                    values = {kv.key: kv.value for kv in m.values}
                    self.alarm_end[ns] = float(values.get('time (s)', 'nan'))
            node.create_subscription(DiagnosticStatus, f'{ns}/alarm', alarm, RELIABLE)

            def fault(m: Float64MultiArray, ns=ns) -> None:
                labels = m.layout.dim[1].label.split(',')
                row = dict(zip(labels, m.data))
                if row.get('crack_length_m', 0.0) > 0 and ns not in self.crack_at:
                    self.crack_at[ns] = row['time_s']
            node.create_subscription(Float64MultiArray, f'{ns}/fault_state', fault, LATCHED)

    def times(self) -> dict[str, float]:
        return dict(self.input_at)

    def counter(self, key: str) -> dict[str, int]:
        return {ns: int(kv.get(key, '0')) for ns, kv in self.input.items()
                if kv.get(key, '').isdigit()}


def spin_until(executor, cond, timeout_s: float) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if cond():
            return True
        executor.spin_once(timeout_sec=0.05)
    return cond()


def set_crack(node, executor, namespace: str) -> bool:
    client = node.create_client(SetParametersAtomically,
                                f'{namespace}/simulator/set_parameters_atomically')
    try:
        if not client.wait_for_service(timeout_sec=10.0):
            return False
        req = SetParametersAtomically.Request()
        req.parameters = [Parameter(name=k, value=ParameterValue(
            type=ParameterType.PARAMETER_DOUBLE, double_value=v)) for k, v in CRACK.items()]
        future = client.call_async(req)
        spin_until(executor, future.done, 10.0)
        return future.done() and future.result().result.successful
    finally:
        node.destroy_client(client)


def trial(mode: str, n: int, args, log_root: Path, processes: int = 0) -> dict:
    from gear_vib_sim.ros.fleet_config import parse_fleet
    log_dir = Path(tempfile.mkdtemp(prefix=f'{mode}_{n}_', dir=log_root))
    data = fleet_description(n)
    fleet = parse_fleet(data)
    fleet_file = log_dir / 'fleet.yaml'
    fleet_file.write_text(yaml.safe_dump(data))
    namespaces = [gb.namespace for gb in fleet.gearboxes]
    node = rclpy.create_node(f'bench_fleet_{mode}_{n}')
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    listen = Listener(node, namespaces)
    processes = min(processes or os.cpu_count() or 1, n)
    t0 = time.monotonic()
    run = Run(mode, fleet_file, fleet, processes, log_dir)
    out: dict = {'mode': mode if mode == 'separate' else f'packed/{processes}', 'n': n}
    try:
        up = spin_until(executor, lambda: len(listen.counter('messages received')) == n
                        and min(listen.counter('messages received').values()) > 0
                        or not run.alive(), args.startup_timeout)
        out['startup_s'] = time.monotonic() - t0 if up and run.alive() else float('nan')
        if not (up and run.alive()):
            out['failed'] = 'not every monitor received its stream'
            return out
        spin_until(executor, lambda: False, args.warm_up)
        lost0 = listen.counter('lost samples (total)')
        recv0 = listen.counter('messages received')
        at0 = listen.times()
        cpu0, _, _ = run.usage()
        w0 = time.monotonic()
        spin_until(executor, lambda: not run.alive(), args.seconds)
        # the counters of the last diagnostics period: wait for one more
        spin_until(executor, lambda: False, 1.2)
        cpu1, rss, nproc = run.usage()
        w1 = time.monotonic() - 1.2
        lost1 = listen.counter('lost samples (total)')
        recv1 = listen.counter('messages received')
        at1 = listen.times()
        wall = w1 - w0
        out.update(cpu_cores=(cpu1 - cpu0) / wall, rss_mb=rss / 1e6, processes=nproc,
                   lost=sum(lost1.get(k, 0) - lost0.get(k, 0) for k in lost1),
                   received=sum(recv1.get(k, 0) - recv0.get(k, 0) for k in recv1),
                   # each monitor's count between two of its statuses, against the
                   # messages 50 a second give between their receipts
                   expected=sum(at1[k] - at0[k] for k in recv1 if k in at0) / PERIOD_S)
        # spread over the fleet and over the packed processes (gearbox i runs in part
        # i % processes): cracks in one process only would load its build worker and its
        # loop with every build and every alarm
        step = max(1, n // args.cracked)
        cracked = list(dict.fromkeys(namespaces[(j * step + j % processes) % n]
                                     for j in range(min(args.cracked, n))))
        sent = [ns for ns in cracked if set_crack(node, executor, ns)]
        spin_until(executor, lambda: all(ns in listen.alarm_at for ns in sent), 20.0)
        lat = [listen.alarm_at[ns] - listen.crack_at[ns] for ns in sent
               if ns in listen.alarm_at and ns in listen.crack_at]
        # split as bench_monitor.py does: the window part (first cracked sample to the end
        # of the window whose update raised the alarm: the indicator's, whatever the load)
        # and the processing part (that end to the alarm's receipt: the fleet's)
        split = [(listen.alarm_end[ns] - listen.crack_at[ns],
                  listen.alarm_at[ns] - listen.alarm_end[ns]) for ns in sent
                 if ns in listen.alarm_at and ns in listen.crack_at]
        out.update(cracked=len(cracked), alarms=len(lat), latency=lat, split=split)
    finally:
        out['stop_s'] = run.stop()
        node.destroy_node()
        executor.shutdown()
    timing = TIMING.findall(run.text())
    out['timing'] = [(float(m[2]), float(m[3]), float(m[4]), int(m[1]), int(m[6]))
                     for m in timing]
    out['traceback'] = 'Traceback' in run.text()
    out['log_dir'] = str(log_dir)
    return out


def holds(r: dict) -> bool:
    return (not r.get('failed') and r['lost'] == 0 and r['received'] >= 0.98 * r['expected']
            and r['alarms'] == r['cracked'] and max(r['latency']) <= LATENCY_LIMIT_S)


def _ms(values) -> str:
    v = list(values) or [float('nan')]
    return f'{1e3 * statistics.median(v):.0f} / {1e3 * max(v):.0f} ms'


def report(r: dict) -> None:
    head = f'{r["mode"]:8s} N={r["n"]:3d}'
    if r.get('failed'):
        print(f'{head}: FAILED ({r["failed"]}); start-up {r["startup_s"]:.1f} s; logs in '
              f'{r.get("log_dir", "?")}', flush=True)
        return
    n = r['n']
    t = r['timing']
    lat = r['latency'] or [float('nan')]
    msgs = sum(x[3] for x in t)
    over = sum(x[4] for x in t)
    print(f'{head}: CPU {100 * r["cpu_cores"] / n:5.2f} % of a core per gearbox '
          f'({r["cpu_cores"]:.2f} cores, {r["processes"]} processes); lost samples '
          f'{r["lost"]}, messages received {r["received"]} of {r["expected"]:.0f}; alarm '
          f'latency median {1e3 * statistics.median(lat):.0f} ms, max {1e3 * max(lat):.0f} ms '
          f'({r["alarms"]} of {r["cracked"]}, limit {1e3 * LATENCY_LIMIT_S:.0f} ms; window '
          f'part {_ms(w for w, _ in r["split"])}, processing part '
          f'{_ms(p for _, p in r["split"])}); '
          f'publish lateness median {statistics.median([x[0] for x in t]) if t else 0:.2f} '
          f'ms, p99 up to {max([x[1] for x in t], default=0):.1f} ms, max '
          f'{max([x[2] for x in t], default=0):.1f} ms, later than 20 ms: {over} of {msgs}; '
          f'start-up {r["startup_s"]:.1f} s; memory {r["rss_mb"] / n:.0f} MB per gearbox; '
          f'stop {r["stop_s"]:.1f} s; real time {"HELD" if holds(r) else "NOT held"}'
          + ('; TRACEBACK in the logs' if r['traceback'] else ''), flush=True)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--gearboxes', default='8,16,32,50', metavar='N,N,...',
                    help='fleet sizes of the packed runs')
    ap.add_argument('--separate', default='8', metavar='N,N,...',
                    help='fleet sizes of the one-process-per-node runs (run beside the '
                         'packed run of the same size if there is one)')
    ap.add_argument('--seconds', type=float, default=300.0,
                    help='measured seconds per run (default 300)')
    ap.add_argument('--warm-up', type=float, default=8.0,
                    help='seconds between start-up and the measurement (default 8)')
    ap.add_argument('--processes', default='0', metavar='K,K,...',
                    help='packed processes, one packed run per value (default 0: one per '
                         'core)')
    ap.add_argument('--cracked', type=int, default=4,
                    help='gearboxes cracked for the latency (default 4)')
    ap.add_argument('--startup-timeout', type=float, default=180.0)
    args = ap.parse_args()
    packed = [int(v) for v in args.gearboxes.split(',') if v]
    separate = [int(v) for v in args.separate.split(',') if v]
    rclpy.init()
    log_root = Path(tempfile.mkdtemp(prefix='bench_fleet_'))
    print(f'bench_fleet: {args.seconds:g} s per run, ROS_DOMAIN_ID '
          f'{os.environ["ROS_DOMAIN_ID"]}, {os.cpu_count()} cores, logs in {log_root}',
          flush=True)
    results = []
    ks = [int(v) for v in args.processes.split(',') if v]
    for n in sorted(set(packed) | set(separate)):
        if n in packed:
            for k in ks:
                r = trial('packed', n, args, log_root, k)
                report(r)
                results.append(r)
        if n in separate:
            r = trial('separate', n, args, log_root)
            report(r)
            results.append(r)
    rclpy.shutdown()
    for mode in sorted({r['mode'] for r in results}):
        held = [r['n'] for r in results if r['mode'] == mode and holds(r)]
        print(f'largest N in real time, {mode}: {max(held) if held else "none"}')
    both: dict = {}
    for r in results:
        if not r.get('failed'):
            both.setdefault(r['n'], {})[r['mode']] = r['cpu_cores'] / r['n']
    for n, d in sorted(both.items()):
        for mode, cpu in sorted(d.items()):
            if mode != 'separate' and 'separate' in d:
                print(f'N={n}: CPU per gearbox {mode} / separate = {cpu / d["separate"]:.2f}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
