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
``gear-vib demo``: the live demo of both nodes in a plain terminal.

``gear-vib demo``: the live demo of both nodes, a crack growing from healthy to through
the width, watched in a plain terminal.

    gear-vib demo [--duration 75] [--real-time-factor 2] [--noise 20] [--crack-depth 1.5e-3]
    ./scripts/demo        # sets up .venv on a fresh clone, then runs gear-vib demo

Starts the simulator and the monitor as two child processes in one namespace (their logs
go to files, named at the start), then:

1. *healthy*: the monitor fills its windows and learns its baseline, then a few seconds
   more of healthy running;
2. *growth*: the demo sets ``crack_growth_rate_mps`` and ``crack_depth_growth_rate_mps``
   on the simulator (parameter updates, as ``ros2 param set`` does) so that the crack
   (depth ``--crack-depth`` at the starting face) runs along the face width, then grows in
   depth at the other face until it is uniform through the width, within the time left;
3. *tail*: a few seconds at the final crack, then both nodes are stopped (SIGINT, as
   Ctrl-C in a terminal does) and a summary is printed.

Every ``--interval`` seconds one line shows the crack (fault_state), the followed speed,
some indicators (indicators/all) and the alarm level (/diagnostics); every alarm
transition (alarm topic) gets its own line.  Ctrl-C stops the run early with the same
summary and exit code 0.  Exit code 1 if a node failed.
"""
from __future__ import annotations

import argparse
import math
import os
from pathlib import Path
import signal
import subprocess
import sys
import tempfile
import time
from typing import Any

__all__ = ['run', 'Demo', 'crack_rates']

LEVELS = ('OK', 'WARN', 'ERROR', 'STALE')
SHOWN = (('fm0', 'FM0', '{:6.3f}'), ('fm4', 'FM4', '{:6.2f}'), ('na4', 'NA4', '{:7.1f}'),
         ('residual_rms', 'resRMS', '{:6.1f}'), ('crest_factor', 'crest', '{:5.2f}'),
         ('ser', 'SER', '{:5.2f}'))


def crack_rates(width_m: float, length_m: float, depth_m: float, sim_seconds: float,
                length_share: float = 0.55) -> tuple[float, float]:
    """
    Return the crack growth rates along the width and in depth.

    Growth rates (m per simulated second) that take a crack of ``length_m`` through the
    width ``width_m`` in ``length_share`` of ``sim_seconds``, then to full depth at the
    other face in the rest.
    """
    t_len = max(sim_seconds * length_share, 1e-9)
    t_dep = max(sim_seconds - t_len, 1e-9)
    return max(width_m - length_m, 0.0) / t_len, depth_m / t_dep


class Child:
    """A node process whose output goes to a log file."""

    def __init__(self, name: str, argv: list[str], log_dir: Path, env: dict[str, str]):
        self.name = name
        self.log = log_dir / f'{name}.log'
        self._file = open(self.log, 'w', encoding='utf-8')
        kwargs: dict[str, Any] = {}
        if sys.platform.startswith('linux'):
            kwargs['preexec_fn'] = _die_with_parent
        # own session: a terminal's Ctrl-C reaches the demo only, which then stops the
        # children exactly once (a second SIGINT during a node's shutdown would be noise)
        self.proc = subprocess.Popen(argv, stdout=self._file, stderr=subprocess.STDOUT,
                                     stdin=subprocess.DEVNULL, env=env,
                                     start_new_session=True, **kwargs)
        self.code: int | None = None

    @property
    def pid(self) -> int:
        return self.proc.pid

    def alive(self) -> bool:
        return self.proc.poll() is None

    def stop(self, timeout: float = 10.0) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.terminate()
                try:
                    self.proc.wait(3.0)
                except subprocess.TimeoutExpired:
                    self.proc.kill()
                    self.proc.wait()
        self.code = self.proc.returncode
        self._file.close()
        return self.code

    def tail(self, lines: int = 15) -> str:
        try:
            return '\n'.join(self.log.read_text(encoding='utf-8').splitlines()[-lines:])
        except OSError:
            return ''


def _die_with_parent() -> None:  # pragma: no cover - runs in the child
    try:
        import ctypes
        ctypes.CDLL('libc.so.6', use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except OSError:
        pass


class Demo:
    """One run of the demo (see the module docstring)."""

    def __init__(self, args: argparse.Namespace, out=None):
        self.args = args
        self.out = out or sys.stdout
        self.ns = '/' + args.namespace.strip('/')
        self.prefix = f'{self.ns}/monitor: '
        self.stop_reason = ''
        self.fault: dict[str, float] = {}
        self.frame: dict[str, float] = {}
        self.frames = 0
        self.levels: dict[str, int] = {}
        self.baselines: dict[str, float] = {}
        self.units: dict[str, str] = {}
        self.learned = False
        self.input_status: dict[str, str] = {}
        self.first: dict[str, tuple[float, str, dict[str, float]]] = {}
        self.transitions = 0
        self.t0 = time.monotonic()
        self.lines = 0
        self.phase = 'starting'

    # -- output -------------------------------------------------------------------------
    def say(self, text: str = '') -> None:
        print(text, file=self.out, flush=True)

    def elapsed(self) -> float:
        return time.monotonic() - self.t0

    def crack_text(self) -> str:
        f = self.fault
        if not f:
            return 'crack ?'
        return (f'Wc {1e3 * f.get("crack_length_m", 0.0):.1f} mm, '
                f'q2 {1e3 * f.get("crack_depth_end_m", 0.0):.2f} mm')

    def header(self) -> None:
        cols = ' '.join(f'{title:>{len(fmt.format(0.0))}}' for _, title, fmt in SHOWN)
        self.say(f'{"t[s]":>6} {"Wc[mm]":>6} {"q2[mm]":>6} {"rpm":>6} {cols} '
                 f'{"SB[m/s2]":>8}  level')

    def level_text(self) -> str:
        """Highest level of the indicator checks, with the checks at it."""
        checks = {k: v for k, v in self.levels.items() if k != 'input'}
        if not checks:
            return 'waiting'
        top = max(checks.values())
        names = [k for k, v in checks.items() if v == top and top > 0]
        text = LEVELS[top]
        if len(names) == 1:
            text += f' ({names[0]})'
        elif names:
            text += f' ({len(names)} checks: {names[0]}, ...)'
        if not self.learned and top == 0:
            text += ', learning the baseline'
        if self.levels.get('input', 0) > 0:
            text += f'; input {LEVELS[self.levels["input"]]}'
        return text

    def live_line(self) -> None:
        if self.lines % 20 == 0:
            self.header()
        self.lines += 1
        f, fr = self.fault, self.frame
        vals = ' '.join(fmt.format(fr.get(k, math.nan)) for k, _, fmt in SHOWN)
        sb = sum(v for k, v in fr.items() if k.startswith('sideband_h'))
        self.say(f'{self.elapsed():6.1f} {1e3 * f.get("crack_length_m", math.nan):6.2f} '
                 f'{1e3 * f.get("crack_depth_end_m", math.nan):6.2f} '
                 f'{fr.get("speed_rpm", math.nan):6.0f} {vals} {sb:8.2f}  '
                 f'{self.level_text()}')

    # -- callbacks (plain values from gear_vib_sim.ros.view.MonitorView) --------------------------
    def on_fault(self, fields: dict[str, float]) -> None:
        self.fault = fields

    def on_frame(self, fields: dict[str, float]) -> None:
        self.frame = fields
        self.frames += 1

    def on_alarm(self, check: str, level: int, message: str) -> None:
        self.levels[check] = level
        self.transitions += 1
        if check != 'input' and level in (1, 2):
            for lev in (1, 2):     # first WARN: the first time any check reached WARN or more
                if level >= lev and LEVELS[lev] not in self.first:
                    self.first[LEVELS[lev]] = (self.elapsed(), check, dict(self.fault))
        early = self.phase == 'healthy' and self.elapsed() < 5.0
        start_up = self.phase == 'starting' or early
        if not (start_up and level in (0, 3)):   # not the STALE/recover of the start-up
            self.say(f'  >> {self.elapsed():6.1f} s  {message}  [{self.crack_text()}]')

    def on_diagnostics(self, statuses: list[tuple[str, int, str, dict[str, str]]]) -> None:
        learned = []
        for check, level, _, kv in statuses:
            self.levels[check] = level
            if check == 'input':
                self.input_status = kv
                continue
            if 'baseline' in kv:
                learned.append(kv['baseline'] == 'learned')
            for key, value in kv.items():
                if key.startswith('baseline median'):
                    try:
                        self.baselines[check] = float(value)
                    except ValueError:
                        pass
                    self.units[check] = key[len('baseline median'):].strip(' ()')
        if learned:
            self.learned = all(learned)

    # -- run ----------------------------------------------------------------------------
    def children_argv(self) -> tuple[list[str], list[str]]:
        a = self.args
        sim = [sys.executable, '-m', 'gear_vib_sim.ros.simulator_node', '--ros-args',
               '-r', f'__ns:={self.ns}',
               '-p', f'real_time_factor:={float(a.real_time_factor)}',
               '-p', f'noise_accel_mps2:={float(a.noise)}', '-p', 'noise_seed:=1',
               # no crack yet, but the growth clock runs (a tiny rate keeps it active), so
               # that growth starts from the moment the depth is set, without catching up
               '-p', 'crack_depth_m:=0.0', '-p', 'crack_length_m:=0.0',
               '-p', 'crack_depth_end_m:=0.0', '-p', 'crack_growth_rate_mps:=1e-09',
               '-p', f'crack_growth_step_s:={2.0 * float(a.real_time_factor)}',
               '-p', 'fault_state_period_s:=0.5',
               '-p', "channels:=['pinion_y_accel']"]
        mon = [sys.executable, '-m', 'gear_vib_sim.ros.monitor_node', '--ros-args',
               '-r', f'__ns:={self.ns}', '-p', 'channel:=pinion_y_accel',
               # SER on order 360, the largest mesh line of pinion_y_accel: on h1 (0.08 %
               # of the signal RMS) the demo's noise hides the crack (docs/monitor.md)
               '-p', 'ser_harmonic:=12']
        return sim, mon

    def run(self) -> int:
        from ..ros.view import MonitorView   # the ROS side lives in the ROS layer

        a = self.args
        env = dict(os.environ)
        env['PYTHONUNBUFFERED'] = '1'
        log_dir = Path(tempfile.mkdtemp(prefix='gear_vib_demo_'))
        previous = signal.signal(signal.SIGINT, self._on_sigint)
        previous_term = signal.signal(signal.SIGTERM, self._on_sigint)
        view = MonitorView(self.ns, self.on_fault, self.on_frame, self.on_alarm,
                           self.on_diagnostics)
        sim_argv, mon_argv = self.children_argv()
        self.say(f'gear_vib_sim live demo: simulator + monitor in namespace {self.ns}, '
                 f'{a.duration:g} s at {a.real_time_factor:g}x real time, noise '
                 f'{a.noise:g} m/s^2, crack depth {1e3 * a.crack_depth:g} mm')
        self.say(f'node logs: {log_dir}/simulator.log, {log_dir}/monitor.log   '
                 '(Ctrl-C stops the demo)')
        children = [Child('simulator', sim_argv, log_dir, env),
                    Child('monitor', mon_argv, log_dir, env)]
        code = 0
        try:
            code = self._loop(view, children)
        finally:
            for c in children:
                c.stop()
            self.summary(children, log_dir)
            view.close()
            signal.signal(signal.SIGINT, previous)
            signal.signal(signal.SIGTERM, previous_term)
        if any(c.code not in (0, None) for c in children):
            code = code or 1
        return code

    def _on_sigint(self, signum, frame) -> None:
        self.stop_reason = 'interrupted (Ctrl-C)' if signum == signal.SIGINT else 'terminated'

    def _loop(self, view, children) -> int:
        a = self.args
        start_deadline = time.monotonic() + 60.0
        next_line = 0.0
        t_growth = t_done = None
        t_run = None
        while not self.stop_reason:
            view.spin_once(0.05)
            dead = [c for c in children if not c.alive()]
            if dead:
                for c in dead:
                    self.say(f'  !! the {c.name} stopped (exit {c.proc.returncode}); its log:')
                    self.say(c.tail())
                self.stop_reason = f'{dead[0].name} stopped'
                return 1
            now = time.monotonic()
            if t_run is None:
                if self.frames and self.fault:
                    t_run = now
                    self.t0 = now
                    self.phase = 'healthy'
                    self.say('both nodes are up; healthy gear, learning the baseline ...')
                elif now > start_deadline:
                    self.say('  !! no indicators within 60 s; logs:')
                    for c in children:
                        self.say(f'--- {c.name}\n{c.tail()}')
                    self.stop_reason = 'no indicators'
                    return 1
                continue
            el = now - t_run
            if now >= next_line:
                self.live_line()
                next_line = now + a.interval
            tail = max(4.0, 0.1 * a.duration)
            healthy = max(4.0, 0.12 * a.duration)
            if t_growth is None and self.learned and el >= healthy:
                sim_s = max(a.duration - el - tail, 1.0) * a.real_time_factor
                width = self.fault.get('face_width_m', 0.02)
                lr, dr = crack_rates(width, self.fault.get('crack_length_m', 0.0),
                                     a.crack_depth, sim_s)
                self.say(f'  -- crack growth starts: {1e3 * lr:.3g} mm/s along the width, '
                         f'then {1e3 * dr:.3g} mm/s in depth (simulated time)')
                refused = view.set_parameters('simulator', {
                    'crack_depth_m': a.crack_depth, 'crack_growth_rate_mps': lr,
                    'crack_depth_growth_rate_mps': dr})
                if refused:
                    self.say(f'  !! the simulator refused the crack growth: {refused}')
                    self.stop_reason = 'crack growth refused'
                    return 1
                t_growth = now
                self.phase = 'growth'
            f = self.fault
            if (t_done is None and t_growth is not None and f
                    and f.get('crack_length_m', 0.0) >= f.get('face_width_m', 0.02)
                    and f.get('crack_depth_end_m', 0.0) >= f.get('crack_depth_m', 1.0)):
                t_done = now
                self.phase = 'tail'
                self.say(f'  -- the crack runs through the width at full depth '
                         f'({self.crack_text()})')
            if el >= a.duration or (t_done is not None and now - t_done >= tail):
                self.stop_reason = 'finished'
        return 0

    # -- summary ------------------------------------------------------------------------
    def summary(self, children: list[Child], log_dir: Path) -> None:
        self.say()
        self.say(f'Summary ({self.stop_reason or "stopped"}, {self.elapsed():.1f} s since '
                 f'the nodes came up)')
        f = self.fault
        if f:
            through = f.get('crack_length_m', 0) >= f.get('face_width_m', 0.02)
            self.say(f'  crack at the end: {1e3 * f.get("crack_length_m", 0):.1f} mm of '
                     f'{1e3 * f.get("face_width_m", 0.02):.0f} mm width, depth '
                     f'{1e3 * f.get("crack_depth_m", 0):.2f} mm at the start face and '
                     f'{1e3 * f.get("crack_depth_end_m", 0):.2f} mm at the other'
                     + (' (through the width)' if through else ''))
        for lev in ('WARN', 'ERROR'):
            if lev in self.first:
                t, check, fault = self.first[lev]
                what = 'alarm' if lev == 'WARN' else 'ERROR'
                self.say(f'  first {what:5s} at {t:6.1f} s by {check}, crack '
                         f'{1e3 * fault.get("crack_length_m", 0):.1f} mm long, '
                         f'{1e3 * fault.get("crack_depth_end_m", 0):.2f} mm at the far face')
            else:
                self.say(f'  no {"alarm" if lev == "WARN" else "ERROR"}')
        checks = {k: v for k, v in self.levels.items() if k != 'input'}
        alarmed = sorted(k for k, v in checks.items() if v in (1, 2))
        top = max(checks.values(), default=0)
        self.say(f'  final level {LEVELS[top]}: {len(alarmed)} of {len(checks)} checks in '
                 f'alarm{(": " + ", ".join(alarmed)) if alarmed else ""}; '
                 f'{self.transitions} transitions')
        if self.frame and self.baselines:
            self.say(f'  {"indicator":22s} {"baseline":>11s} {"last":>11s} {"ratio":>7s}')
            for name, base in self.baselines.items():
                last = self.frame.get(name, math.nan)
                ratio = last / base if base else math.nan
                unit = self.units.get(name, '')
                unit = '' if unit == '1' else unit
                self.say(f'  {name:22s} {base:11.4g} {last:11.4g} {ratio:7.2f}  {unit}')
        kv = self.input_status
        if kv:
            bad = {k[len('bad input: '):-len(' (messages)')]: int(v) for k, v in kv.items()
                   if k.startswith('bad input: ') and v.isdigit() and int(v)}
            what = ', '.join(f'{k} {n}' for k, n in bad.items()) or 'none'
            self.say(f'  input: {kv.get("messages used", "?")} of '
                     f'{kv.get("messages received", "?")} messages used, bad input: {what}; '
                     f'{kv.get("revolutions processed", "?")} revolutions')
        self.say('  ' + ', '.join(f'{c.name} (pid {c.pid}) exit {c.code}' for c in children)
                 + f'; logs in {log_dir}')


def run(args: argparse.Namespace) -> int:
    """Entry point of ``gear-vib demo`` (arguments: see :mod:`gear_vib_sim.apps.cli`)."""
    for name, low in (('duration', 5.0), ('real_time_factor', 0.1), ('interval', 0.1)):
        if getattr(args, name) < low:
            print(f'gear-vib demo: --{name.replace("_", "-")} must be at least {low:g}',
                  file=sys.stderr)
            return 2
    if not 0 < args.crack_depth <= 2e-3 or args.noise < 0:
        print('gear-vib demo: --crack-depth must be in (0, 2e-3] m and --noise >= 0',
              file=sys.stderr)
        return 2
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    return Demo(args).run()
