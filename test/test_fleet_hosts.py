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
A fleet across two hosts: simulators in one network namespace, monitors in another.

The test makes two Linux network namespaces joined by a veth pair (10.231.0.1 and
10.231.0.2, addresses that exist only inside them) and runs the fleet's simulators in
one (``python -m gear_vib_sim.ros.fleet FLEET --nodes simulators``) and its monitors in
the other (``--nodes monitors``), with DDS discovery as a user configures it:

* ``multicast``: ROS 2's default discovery and transports, nothing configured but
  ``ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET`` (the default; the test suite sets LOCALHOST);
* ``initial_peers``: the profile shipped in ``config/fastdds_fleet_peers.xml``
  (``FASTRTPS_DEFAULT_PROFILES_FILE``): UDPv4 only, discovery sent to the listed peers;
  the namespaces' multicast route is removed for it, so the peers are the only way (with
  other addresses in the profile the test fails).

Each monitor must hear its own simulator across the veth (FM4 alarm on the cracked
gearbox only), and the veth's counters must show that the samples crossed it (the
namespaces share a machine: a shared-memory short cut would not be a network).  Needs root
(CAP_NET_ADMIN) and ``ip``; skipped with the reason otherwise.
"""
from __future__ import annotations

import json
import os
from pathlib import Path
import re
import shutil
import signal
import subprocess
import sys
import time

import pytest
from rosutil import node_env, ROOT
import yaml

pytestmark = pytest.mark.timeout(150)
SIM_ADDR, MON_ADDR = '10.231.0.1', '10.231.0.2'
PROFILE = ROOT / 'config' / 'fastdds_fleet_peers.xml'
FLEET = {
    'defaults': {
        'simulator': {'channels': ['pinion_y_accel'], 'noise_accel_mps2': 20.0},
        'monitor': {'channel': 'pinion_y_accel',
                    'alarms': {'fm4': {'mode': 'absolute', 'warn': 8.0, 'error': 15.0,
                                       'hold_s': 0.0}}},
    },
    'gearboxes': [
        {'name': 'healthy', 'simulator': {'noise_seed': 1}},
        {'name': 'cracked', 'simulator': {'noise_seed': 2, 'crack_depth_m': 1.5e-3,
                                          'crack_length_m': 0.012}},
    ],
}
# one message: 1024 samples of time_s, pinion_angle, pinion_y_accel (float64)
MESSAGE_BYTES = 1024 * 3 * 8


def _ip(*args: str) -> str:
    return subprocess.run(['ip', *args], check=True, capture_output=True, text=True).stdout


@pytest.fixture(scope='module')
def namespaces():
    if shutil.which('ip') is None:
        pytest.skip('the ip command (iproute2) is not installed')
    if os.geteuid() != 0:
        pytest.skip('creating network namespaces needs root (CAP_NET_ADMIN)')
    tag = str(os.getpid() % 100000)
    sim_ns, mon_ns = f'gvs_sim_{tag}', f'gvs_mon_{tag}'
    sim_if, mon_if = f'gvs_s{tag}', f'gvs_m{tag}'
    try:
        _ip('netns', 'add', sim_ns)
    except subprocess.CalledProcessError as err:
        pytest.skip(f'cannot create a network namespace here: {err.stderr.strip()}')
    try:
        _ip('netns', 'add', mon_ns)
        _ip('link', 'add', sim_if, 'netns', sim_ns, 'type', 'veth', 'peer', 'name', mon_if,
            'netns', mon_ns)
        for ns, dev, addr in ((sim_ns, sim_if, SIM_ADDR), (mon_ns, mon_if, MON_ADDR)):
            _ip('-n', ns, 'link', 'set', 'lo', 'up')
            _ip('-n', ns, 'addr', 'add', f'{addr}/24', 'dev', dev)
            _ip('-n', ns, 'link', 'set', dev, 'up')
            _ip('-n', ns, 'route', 'add', '224.0.0.0/4', 'dev', dev)   # DDS multicast
        yield sim_ns, sim_if, mon_ns, mon_if
    finally:
        for ns in (sim_ns, mon_ns):     # the veth pair goes with its namespaces
            subprocess.run(['ip', 'netns', 'del', ns], capture_output=True)


def _tx_bytes(ns: str, dev: str) -> int:
    out = _ip('-n', ns, '-s', 'link', 'show', dev)
    lines = out.splitlines()
    at = next(i for i, line in enumerate(lines) if line.strip().startswith('TX:'))
    return int(lines[at + 1].split()[0])


class Part:
    """A packed fleet process inside a network namespace, logging to a file."""

    def __init__(self, ns: str, nodes: str, fleet: Path, env: dict, log: Path):
        self.log = log
        self._file = open(log, 'w', encoding='utf-8')
        self.proc = subprocess.Popen(
            ['ip', 'netns', 'exec', ns, sys.executable, '-m', 'gear_vib_sim.ros.fleet',
             str(fleet), '--nodes', nodes], stdout=self._file, stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL, env=env, cwd=ROOT)

    def text(self) -> str:
        if not self._file.closed:
            self._file.flush()
        return self.log.read_text(encoding='utf-8', errors='replace')

    def stop(self) -> tuple[int, float]:
        start = time.monotonic()
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
        try:
            code = self.proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            code = self.proc.wait()
        self._file.close()
        return code, time.monotonic() - start


# run inside the monitors' namespace: the statuses on /diagnostics, as JSON {status name:
# [level, {key: value}]} (the last of each), from when every name asked for has been heard
# (a new participant's discovery takes a few seconds) for 3 s more; at most argv[1] s
PROBE = """
import json, sys, time
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.qos import QoSProfile, ReliabilityPolicy
rclpy.init()
node = rclpy.create_node('hosts_probe')
last = {}
def cb(m):
    for st in m.status:
        last[st.name] = [st.level[0], {kv.key: kv.value for kv in st.values}]
node.create_subscription(DiagnosticArray, '/diagnostics', cb,
                         QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE))
end = time.monotonic() + float(sys.argv[1])
want = set(sys.argv[2:])
while time.monotonic() < end:
    rclpy.spin_once(node, timeout_sec=0.1)
    if want <= set(last):
        end, want = min(end, time.monotonic() + 3.0), set()
print(json.dumps(last))
"""


def _statuses(ns: str, env: dict, names: list[str], limit_s: float = 30.0) -> dict:
    out = subprocess.run(['ip', 'netns', 'exec', ns, sys.executable, '-c', PROBE,
                          str(limit_s), *names], capture_output=True, text=True, env=env,
                         timeout=limit_s + 30, cwd=ROOT)
    assert out.returncode == 0, out.stderr[-2000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


def _wait(cond, timeout: float) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(0.2)
    return cond()


@pytest.mark.parametrize('discovery', ['multicast', 'initial_peers'])
def test_monitors_in_one_namespace_watch_simulators_in_another(namespaces, discovery,
                                                               tmp_path):
    sim_ns, sim_if, mon_ns, mon_if = namespaces
    fleet = tmp_path / 'fleet.yaml'
    fleet.write_text(yaml.safe_dump(FLEET))
    env = node_env({'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET'})
    if discovery == 'multicast':
        env.pop('FASTRTPS_DEFAULT_PROFILES_FILE', None)
    else:
        env['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(PROFILE)
        assert SIM_ADDR in PROFILE.read_text() and MON_ADDR in PROFILE.read_text()
        # no multicast at all between the namespaces: the listed peers are the only way
        for ns, dev in ((sim_ns, sim_if), (mon_ns, mon_if)):
            subprocess.run(['ip', '-n', ns, 'route', 'del', '224.0.0.0/4', 'dev', dev],
                           capture_output=True)
    tx0 = _tx_bytes(sim_ns, sim_if)
    sims = Part(sim_ns, 'simulators', fleet, env, tmp_path / 'simulators.log')
    mons = Part(mon_ns, 'monitors', fleet, env, tmp_path / 'monitors.log')
    try:
        ok = _wait(lambda: '[cracked.monitor]: fm4: OK -> ERROR' in mons.text(), 90)
        t_heard = time.monotonic()
        assert ok, (sims.text()[-2000:], mons.text()[-3000:])
        tx_heard = _tx_bytes(sim_ns, sim_if)
        # both monitors hear their own stream, and only the cracked one alarms
        st = _statuses(mon_ns, env, [f'/{name}/monitor: {check}' for name in
                                     ('healthy', 'cracked') for check in ('input', 'fm4')])
        tx_end = _tx_bytes(sim_ns, sim_if)
        rate = (tx_end - tx_heard) / (time.monotonic() - t_heard)
        for name in ('healthy', 'cracked'):
            level, kv = st[f'/{name}/monitor: input']
            assert level == 0 and int(kv['messages received']) > 100, (name, kv)
        assert st['/healthy/monitor: fm4'][0] == 0 and st['/cracked/monitor: fm4'][0] == 2
        text = mons.text()
        assert not re.search(r'\[healthy\.monitor\]: fm4: \w+ -> (WARN|ERROR)', text), text
        # the streams crossed the veth: 2 gearboxes x 50 messages a second, at least
        assert rate >= 2 * 50 * MESSAGE_BYTES, rate
        assert tx_end - tx0 >= 4 * 2 * 50 * MESSAGE_BYTES
        print(f'{discovery}: {rate / 2 / 1e6:.2f} MB/s per gearbox over the veth '
              f'({MESSAGE_BYTES} bytes of samples per message)')
    finally:
        results = [p.stop() for p in (sims, mons)]
        for ns, dev in ((sim_ns, sim_if), (mon_ns, mon_if)):
            subprocess.run(['ip', '-n', ns, 'route', 'replace', '224.0.0.0/4', 'dev', dev],
                           capture_output=True)
    for code, took in results:
        assert code == 0 and took < 5.0, (results, sims.text()[-2000:], mons.text()[-2000:])
    assert 'Traceback' not in sims.text() + mons.text()
