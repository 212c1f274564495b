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
A fleet run as a user runs it: ``gear-vib fleet FLEET.yaml``, real processes, real DDS.

Three gearboxes in two packed processes: one healthy, one with a crack along part of the
width, one with a crack through the width at another speed, in another namespace depth.
FM4 has absolute limits (healthy about 3, these cracks about 40), so each monitor's
verdict on its own stream is known without a learned baseline.  The tests run in order on
one fleet (start-up is the slow part); the last one stops it with SIGINT.
"""
from __future__ import annotations

from pathlib import Path
import signal
import subprocess
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from gear_vib_sim.physics.params import ALL_SPECS
from gear_vib_sim.signal_processing.fault_state import FAULT_STATE_FIELDS
from gear_vib_sim.signal_processing.monitor_config import MONITOR_PARAMS
import pytest
from rcl_interfaces.srv import ListParameters
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosutil import (alive, block_of, descendants, LATCHED, node_env, Probe,
                     ROOT)
from std_srvs.srv import Trigger
import yaml

pytestmark = pytest.mark.timeout(150)
RELIABLE = QoSProfile(depth=200, reliability=ReliabilityPolicy.RELIABLE)
WARN, ERROR = 1, 2
FM4 = {'mode': 'absolute', 'warn': 8.0, 'error': 15.0, 'hold_s': 0.0}
CRACK_PART = {'crack_depth_m': 1.5e-3, 'crack_length_m': 0.012}
CRACK_THROUGH = {'crack_depth_m': 1.5e-3, 'crack_depth_end_m': 1.5e-3,
                 'crack_length_m': 0.02}
FLEET = {
    'processes': 2,
    'defaults': {
        'simulator': {'channels': ['pinion_y_accel'], 'noise_accel_mps2': 20.0},
        'monitor': {'channel': 'pinion_y_accel', 'alarms': {'fm4': FM4}},
    },
    'gearboxes': [
        {'name': 'healthy', 'simulator': {'noise_seed': 1}},
        {'name': 'part', 'simulator': {'noise_seed': 2, **CRACK_PART}},
        {'name': 'through', 'namespace': '/line_b/through',
         'simulator': {'noise_seed': 3, 'pinion_speed_rpm': 1500.0, **CRACK_THROUGH}},
    ],
}
NAMESPACES = {'healthy': '/healthy', 'part': '/part', 'through': '/line_b/through'}


def fields(msg) -> dict[str, float]:
    b = block_of(msg)
    return dict(zip(b.labels, b.data[-1]))


class Fleet:
    """``gear-vib fleet`` in its own process, output to a file (read, never a full pipe)."""

    def __init__(self, path: Path, log_dir: Path):
        self.out = open(log_dir / 'gear_vib_fleet.out', 'w+', encoding='utf-8')
        self.log_dir = log_dir
        self.proc = subprocess.Popen(
            [sys.executable, '-m', 'gear_vib_sim.apps.cli', 'fleet', str(path),
             '--log-dir', str(log_dir), '--watch', '--interval', '1'],
            stdout=self.out, stderr=subprocess.STDOUT, env=node_env(), cwd=ROOT)

    def text(self) -> str:
        self.out.flush()
        return Path(self.out.name).read_text(encoding='utf-8')

    def logs(self) -> str:
        return '\n'.join(p.read_text(encoding='utf-8', errors='replace')
                         for p in sorted(self.log_dir.glob('fleet_*.log')))


class Watch:
    """The probe's record: every /diagnostics status level, alarms and fault states."""

    def __init__(self, probe: Probe):
        self.levels: dict[str, list[int]] = {}
        self.alarms: dict[str, list[DiagnosticStatus]] = {}
        self.faults: dict[str, list] = {}
        self.vib: dict[str, list] = {}

        def diag(m: DiagnosticArray) -> None:
            for st in m.status:
                self.levels.setdefault(st.name, []).append(st.level[0])
        probe.node.create_subscription(DiagnosticArray, '/diagnostics', diag, RELIABLE)
        for name, ns in NAMESPACES.items():
            self.alarms[name] = probe.listen(f'{ns}/alarm', RELIABLE, DiagnosticStatus)
            self.faults[name] = probe.listen(f'{ns}/fault_state', LATCHED)
            self.vib[name] = probe.listen(f'{ns}/vibration')

    def level(self, name: str, check: str = 'fm4') -> int | None:
        seen = self.levels.get(f'{NAMESPACES[name]}/monitor: {check}')
        return seen[-1] if seen else None


@pytest.fixture(scope='module')
def fleet(tmp_path_factory):
    tmp = tmp_path_factory.mktemp('fleet')
    path = tmp / 'fleet.yaml'
    path.write_text(yaml.safe_dump(FLEET))
    f = Fleet(path, tmp)
    probe = Probe('fleet_probe')
    watch = Watch(probe)
    yield f, probe, watch
    probe.close()
    if f.proc.poll() is None:
        f.proc.kill()
        f.proc.wait()
    f.out.close()


def test_each_monitor_alarms_on_its_own_gearbox_only(fleet):
    f, probe, watch = fleet
    ok = probe.spin_until(lambda: all(watch.level(n) is not None for n in NAMESPACES)
                          and watch.level('part') == ERROR and watch.level('through') == ERROR
                          and watch.levels['/healthy/monitor: fm4'].count(0) >= 3, 90)
    assert ok, (f.proc.poll(), {n: watch.level(n) for n in NAMESPACES}, f.text(),
                f.logs()[-3000:])
    # the healthy gearbox shares a process with a cracked one: never a word of its crack
    # (STALE before its first window is filled, then OK)
    assert not {WARN, ERROR} & set(watch.levels['/healthy/monitor: fm4'])
    assert not [a for a in watch.alarms['healthy'] if a.name.endswith(': fm4')
                and a.level[0] in (WARN, ERROR)]
    for name in ('part', 'through'):
        assert [a for a in watch.alarms[name] if a.name == f'{NAMESPACES[name]}/monitor: fm4'
                and a.level[0] == ERROR], name
    # each stream is its own gearbox's: speed and crack in its fault_state
    assert probe.spin_until(lambda: all(watch.faults[n] for n in NAMESPACES), 10)
    state = {n: fields(watch.faults[n][-1]) for n in NAMESPACES}
    assert 'crack_length_m' in FAULT_STATE_FIELDS
    assert [state[n]['crack_length_m'] for n in ('healthy', 'part', 'through')] == [
        0.0, 0.012, 0.02]
    assert [round(state[n]['pinion_speed_rpm']) for n in ('healthy', 'part', 'through')] == [
        2000, 2000, 1500]

    # --watch: one row per gearbox with its crack and its level
    def rows():
        last = {}
        for line in f.text().splitlines():
            words = line.split()
            if words and words[0] in NAMESPACES:
                last[words[0]] = words
        return last
    assert probe.spin_until(lambda: len(rows()) == 3 and rows()['part'][-2:] == [
        'ERROR', '(fm4)'], 15), f.text()[-3000:]
    table = rows()
    assert [table[n][1] for n in ('healthy', 'part', 'through')] == ['0.00', '12.00', '20.00']
    assert table['healthy'][-1] == 'OK' and table['through'][-2:] == ['ERROR', '(fm4)']
    for n in NAMESPACES:
        assert probe.spin_until(lambda n=n: len(watch.vib[n]) >= 3, 10), n
        labels = block_of(watch.vib[n][-1]).labels
        assert labels == ('time_s', 'pinion_angle_rad', 'pinion_y_accel_mps2')
    # the two processes built their nodes, then started every stream together: sample 0
    # of each gearbox (its stamp's t0) at the same instant, whichever process it is in
    t0 = {n: block_of(watch.vib[n][-1]).stamp.t0_ns for n in NAMESPACES}
    assert max(t0.values()) - min(t0.values()) < 60e6, t0


def test_the_nodes_services_and_workers_are_those_of_single_nodes(fleet):
    f, probe, watch = fleet
    names = {f'{ns.rstrip("/")}/{n}' if ns != '/' else f'/{n}'
             for n, ns in probe.node.get_node_names_and_namespaces()}
    for ns in NAMESPACES.values():
        assert {f'{ns}/simulator', f'{ns}/monitor'} <= names, names
    # the parameters a single node declares, with the fleet file's values
    for node, names in (('simulator', ALL_SPECS), ('monitor', MONITOR_PARAMS)):
        req = ListParameters.Request()
        listed = probe.call(ListParameters, f'/line_b/through/{node}/list_parameters',
                            req).result.names
        assert set(names) <= set(listed), set(names) - set(listed)
    got = probe.get_parameters('/line_b/through/simulator', 'noise_accel_mps2',
                               'pinion_speed_rpm', 'noise_seed', 'channels')
    assert got == [20.0, 1500.0, 3, ['pinion_y_accel']]
    got = probe.get_parameters('/line_b/through/monitor', 'alarms.fm4.mode', 'channel')
    assert got == ['absolute', 'pinion_y_accel']
    res = probe.call(Trigger, '/line_b/through/monitor/reset_baseline', Trigger.Request())
    assert res.success and 'baselines again' in res.message
    # two packed processes, one build worker each (not one per simulator)
    kids = descendants(f.proc.pid)
    packed = [p for p in kids if 'gear_vib_sim.ros.fleet' in _cmdline(p)]
    assert len(packed) == 2, [_cmdline(p) for p in kids]
    for p in packed:
        workers = [k for k in descendants(p) if 'spawn_main' in _cmdline(k)]
        assert len(workers) == 1, [_cmdline(k) for k in descendants(p)]


def test_a_parameter_change_on_one_gearbox_changes_only_that_one(fleet):
    f, probe, watch = fleet
    before = {n: probe.get_parameters(f'{NAMESPACES[n]}/simulator', 'crack_length_m',
                                      'crack_depth_m') for n in ('part', 'through')}
    res = probe.set_parameters('/healthy/simulator', **CRACK_PART)
    assert all(r.successful for r in res), [r.reason for r in res]
    # and a monitor's limit on another gearbox: its FM4 alarm clears, the others' stay
    res = probe.set_parameters('/part/monitor', **{'alarms.fm4.error': 300.0,
                                                   'alarms.fm4.warn': 200.0})
    assert all(r.successful for r in res), [r.reason for r in res]
    ok = probe.spin_until(lambda: watch.level('healthy') == ERROR
                          and watch.level('part') == 0, 60)
    assert ok, ({n: watch.level(n) for n in NAMESPACES}, f.logs()[-3000:])
    assert fields(watch.faults['healthy'][-1])['crack_length_m'] == 0.012
    probe.spin_for(1.5)
    assert watch.level('through') == ERROR
    assert fields(watch.faults['through'][-1])['crack_length_m'] == 0.02
    after = {n: probe.get_parameters(f'{NAMESPACES[n]}/simulator', 'crack_length_m',
                                     'crack_depth_m') for n in ('part', 'through')}
    assert after == before
    warn = probe.get_parameters('/line_b/through/monitor', 'alarms.fm4.warn')
    assert warn == [8.0]
    # a refused value names the parameter and changes nothing, as on a single node
    res = probe.set_parameters('/part/simulator', crack_length_m=0.05)
    assert not res[0].successful and 'crack_length_m' in res[0].reason


def test_ctrl_c_ends_every_process_within_a_few_seconds(fleet):
    f, probe, watch = fleet
    tree = descendants(f.proc.pid)
    assert len(tree) >= 4, tree            # 2 packed processes and their build workers
    start = time.monotonic()
    f.proc.send_signal(signal.SIGINT)
    code = f.proc.wait(timeout=15)
    took = time.monotonic() - start
    end = time.monotonic() + 3
    while time.monotonic() < end and any(alive(p) for p in tree):
        time.sleep(0.05)
    left = [p for p in tree if alive(p)]
    assert code == 0 and took < 5.0 and not left, (code, took, left, f.text())
    logs = f.logs()
    assert 'Traceback' not in logs and 'shutdown not done' not in logs, logs[-3000:]
    # every simulator's last log line (written while it stops) is there
    for ns in NAMESPACES.values():
        logger = ns.strip('/').replace('/', '.') + '.simulator'
        assert f'[{logger}]: timing: ' in logs, logger


def _cmdline(pid: int) -> str:
    try:
        return Path(f'/proc/{pid}/cmdline').read_bytes().replace(b'\0', b' ').decode()
    except OSError:
        return ''
