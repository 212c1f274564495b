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
``gear-vib fleet FLEET.yaml``: a fleet of gearboxes, packed into a few processes.

    gear-vib fleet config/fleet_example.yaml                  # runs until Ctrl-C
    gear-vib fleet config/fleet_example.yaml --watch          # with a live table
    gear-vib fleet config/fleet_example.yaml --aggregator-config > fleet_aggregator.yaml
    gear-vib fleet FLEET.yaml --nodes simulators    # on one host; --nodes monitors on another

Checks the fleet description (:mod:`gear_vib_sim.ros.fleet_config`; a bad entry: exit
code 2 and one line naming the gearbox and the parameter, nothing started), then starts
``--processes`` packed processes (default: the file's ``processes``, else one per core),
each running its share of the gearboxes (``python -m gear_vib_sim.ros.fleet FLEET.yaml
--part I/K``, :mod:`gear_vib_sim.ros.fleet`).  Their logs go to files in ``--log-dir``
(named at the start).  Ctrl-C (or SIGTERM, or the end of ``--duration``) stops every
process with one SIGINT and waits for them; a process that has not ended after
``--stop-timeout`` seconds is killed.  Exit code 0 after a stop, 1 if a process failed.

``--watch`` prints, every ``--interval`` seconds, one row per gearbox: its crack
(fault_state), speed and some indicators (indicators/all) and its highest alarm level
(/diagnostics), as the demo's live view does for one gearbox.
"""
from __future__ import annotations

import argparse
import math
import os
from pathlib import Path
import signal
import sys
import tempfile
import time
from typing import Any, Sequence

import yaml

from .aggregator import aggregator_config
from .demo import Child, LEVELS

__all__ = ['main', 'FleetTable', 'fleet_aggregator_config', 'fleet_aggregator_yaml']

COLUMNS = (('fm0', 'FM0', '{:6.3f}'), ('fm4', 'FM4', '{:6.2f}'), ('na4', 'NA4', '{:7.1f}'),
           ('residual_rms', 'resRMS', '{:7.1f}'), ('ser', 'SER', '{:6.3f}'))


def fleet_aggregator_config(fleet: Any, path: str = 'Gearboxes',
                            timeout_s: float = 5.0) -> dict[str, Any]:
    """
    Return diagnostic_aggregator's parameters for a fleet: one group per gearbox.

    As :func:`gear_vib_sim.apps.aggregator.aggregator_config`, each gearbox with the
    checks of its own monitor (its ``harmonics``).
    """
    params: dict[str, Any] = {}
    for gb in fleet.gearboxes:
        one = aggregator_config([gb.namespace], path=path, timeout_s=timeout_s,
                                harmonics=gb.monitor.get('harmonics'))
        params.update(one['analyzers']['ros__parameters'])
    return {'analyzers': {'ros__parameters': params}}


def fleet_aggregator_yaml(fleet: Any, source: str, **kwargs: Any) -> str:
    """:func:`fleet_aggregator_config` as the text of a ROS 2 parameter file."""
    head = (f'# diagnostic_aggregator: one group per gearbox of {source} '
            f'({len(fleet.gearboxes)} gearboxes).\n'
            '#   ros2 run diagnostic_aggregator aggregator_node --ros-args --params-file '
            'THIS_FILE\n'
            f'# Made by: gear-vib fleet {source} --aggregator-config\n')
    return head + yaml.safe_dump(fleet_aggregator_config(fleet, **kwargs), sort_keys=False,
                                 width=99)


class FleetTable:
    """The live table of a fleet: one row per gearbox (plain values in, text out)."""

    def __init__(self, gearboxes: Sequence[Any]):
        self.names = {gb.namespace: gb.name for gb in gearboxes}
        self.fault: dict[str, dict[str, float]] = {}
        self.frame: dict[str, dict[str, float]] = {}
        self.levels: dict[str, dict[str, int]] = {}

    def on_fault(self, ns: str, fields: dict[str, float]) -> None:
        self.fault[ns] = fields

    def on_frame(self, ns: str, fields: dict[str, float]) -> None:
        self.frame[ns] = fields

    def on_diagnostics(self, ns: str, statuses: list) -> None:
        levels = self.levels.setdefault(ns, {})
        for check, level, _, _ in statuses:
            levels[check] = level

    def level_text(self, ns: str) -> str:
        """Highest level of the indicator checks, with the checks at it; input if not OK."""
        levels = self.levels.get(ns, {})
        checks = {k: v for k, v in levels.items() if k != 'input'}
        if not checks:
            return 'waiting'
        top = max(checks.values())
        names = sorted(k for k, v in checks.items() if v == top and top > 0)
        text = LEVELS[top]
        if names:
            text += f' ({", ".join(names[:3])}{", ..." if len(names) > 3 else ""})'
        if levels.get('input', 0) > 0:
            text += f'; input {LEVELS[levels["input"]]}'
        return text

    def lines(self) -> list[str]:
        """Return the header and one row per gearbox."""
        width = max([len(n) for n in self.names.values()] + [7])
        cols = ' '.join(f'{title:>{len(fmt.format(0.0))}}' for _, title, fmt in COLUMNS)
        out = [f'{"gearbox":{width}s} {"Wc[mm]":>6} {"q2[mm]":>6} {"rpm":>6} {cols}  level']
        for ns, name in self.names.items():
            f, fr = self.fault.get(ns, {}), self.frame.get(ns, {})
            vals = ' '.join(fmt.format(fr.get(k, math.nan)) for k, _, fmt in COLUMNS)
            out.append(f'{name:{width}s} {1e3 * f.get("crack_length_m", math.nan):6.2f} '
                       f'{1e3 * f.get("crack_depth_end_m", math.nan):6.2f} '
                       f'{fr.get("speed_rpm", math.nan):6.0f} {vals}  {self.level_text(ns)}')
        return out


class _Stop:
    def __init__(self) -> None:
        self.reason = ''

    def __call__(self, signum, frame) -> None:
        self.reason = 'interrupted (Ctrl-C)' if signum == signal.SIGINT else 'terminated'


def _stop_all(children: list[Child], timeout_s: float) -> None:
    """One SIGINT to each process, then wait for all; kill what outlives ``timeout_s``."""
    for c in children:
        if c.alive():
            c.proc.send_signal(signal.SIGINT)
    end = time.monotonic() + timeout_s
    for c in children:
        try:
            c.proc.wait(max(end - time.monotonic(), 0.01))
        except Exception:  # noqa: BLE001 - subprocess.TimeoutExpired: killed below
            pass
    for c in children:
        if c.alive():
            c.proc.kill()
            c.proc.wait()
        c.code = c.proc.returncode
        c._file.close()


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='gear-vib fleet', description='Run a fleet of gearboxes '
                                '(a simulator and a monitor each) packed into a few processes.')
    p.add_argument('fleet', metavar='FLEET.yaml', help='fleet description '
                   '(config/fleet_example.yaml shows every feature)')
    p.add_argument('--processes', type=int, default=0, metavar='K',
                   help="packed processes (default: the file's 'processes', else one per "
                        'core)')
    p.add_argument('--nodes', choices=('both', 'simulators', 'monitors'), default='both',
                   help='run both nodes of each gearbox (default), or only the simulators '
                        'or only the monitors (the other half runs on another host)')
    p.add_argument('--watch', action='store_true', help='print one row per gearbox every '
                                                        '--interval seconds')
    p.add_argument('--interval', type=float, default=2.0, metavar='S',
                   help='seconds between two tables of --watch (default 2)')
    p.add_argument('--duration', type=float, default=0.0, metavar='S',
                   help='stop after S seconds (default 0: run until Ctrl-C)')
    p.add_argument('--log-dir', metavar='DIR', help='where the processes log (default: a '
                                                    'new temporary directory)')
    p.add_argument('--stop-timeout', type=float, default=5.0, metavar='S',
                   help='a process still running S seconds after the SIGINT is killed '
                        '(default 5)')
    p.add_argument('--aggregator-config', action='store_true',
                   help='print the diagnostic_aggregator parameters of the fleet (one group '
                        'per gearbox) and exit')
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``gear-vib fleet``."""
    args = build_parser().parse_args(list(sys.argv[1:] if argv is None else argv))
    from ..physics.params import ParameterError
    from ..ros.fleet_config import load_fleet
    if args.processes < 0 or args.interval < 0.1 or args.duration < 0:
        print('gear-vib fleet: --processes must be >= 0, --interval >= 0.1 and --duration '
              '>= 0', file=sys.stderr)
        return 2
    try:
        fleet = load_fleet(args.fleet)
    except OSError as exc:
        print(f'gear-vib fleet: {exc}', file=sys.stderr)
        return 2
    except ParameterError as exc:
        print(f'gear-vib fleet: invalid fleet description {args.fleet}: {exc}',
              file=sys.stderr)
        return 2
    if args.aggregator_config:
        print(fleet_aggregator_yaml(fleet, args.fleet), end='')
        return 0
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    return _run(fleet, args)


def _run(fleet: Any, args: argparse.Namespace) -> int:
    k = args.processes or fleet.process_count()
    k = max(1, min(k, len(fleet.gearboxes)))
    log_dir = Path(args.log_dir or tempfile.mkdtemp(prefix='gear_vib_fleet_'))
    log_dir.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ, PYTHONUNBUFFERED='1')
    stop = _Stop()
    previous = {s: signal.signal(s, stop) for s in (signal.SIGINT, signal.SIGTERM)}
    path = str(Path(args.fleet).resolve())
    children: list[Child] = []
    view = table = None
    code = 0
    try:
        start = tempfile.mkdtemp(prefix='start_', dir=log_dir)   # the parts start together
        for i in range(k):
            argv = [sys.executable, '-m', 'gear_vib_sim.ros.fleet', path, '--part', f'{i}/{k}']
            argv += ['--start-together', start]
            if args.nodes != 'both':
                argv += ['--nodes', args.nodes]
            children.append(Child(f'fleet_{i}', argv, log_dir, env))
        print(f'gear-vib fleet: {len(fleet.gearboxes)} gearboxes in {k} processes (pids '
              f'{", ".join(str(c.pid) for c in children)}); logs in {log_dir}; Ctrl-C stops',
              flush=True)
        if args.watch:
            from ..ros.fleet_view import FleetView
            table = FleetTable(fleet.gearboxes)
            view = FleetView([gb.namespace for gb in fleet.gearboxes], table.on_fault,
                             table.on_frame, table.on_diagnostics)
        start = time.monotonic()
        next_table = start + args.interval
        while not stop.reason:
            if view is not None:
                view.spin_once(0.05)
            else:
                time.sleep(0.1)
            dead = [c for c in children if not c.alive()]
            if dead:
                for c in dead:
                    print(f'gear-vib fleet: process {c.name} stopped (exit '
                          f'{c.proc.returncode}); its log:\n{c.tail()}', flush=True)
                stop.reason = f'{dead[0].name} stopped'
                code = 1
                break
            now = time.monotonic()
            if table is not None and now >= next_table:
                print('\n'.join([f'--- {now - start:.0f} s', *table.lines()]), flush=True)
                next_table = now + args.interval
            if args.duration and now - start >= args.duration:
                stop.reason = 'finished'
    finally:
        for s in previous:
            signal.signal(s, signal.SIG_IGN)
        t0 = time.monotonic()
        _stop_all(children, args.stop_timeout)
        took = time.monotonic() - t0
        if view is not None:
            view.close()
        ends = ', '.join(f'{c.name} (pid {c.pid}) exit {c.code}' for c in children)
        print(f'gear-vib fleet: {stop.reason or "stopped"}; every process ended within '
              f'{took:.1f} s: {ends}', flush=True)
        for s, handler in previous.items():
            signal.signal(s, handler)
    if any(c.code not in (0, None) for c in children):
        code = code or 1
    return code


if __name__ == '__main__':
    sys.exit(main())
