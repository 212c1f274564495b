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
The shipped diagnostic_aggregator configuration against what two monitors publish.

Two monitor nodes (their own processes, namespaces /gearbox_1 and /gearbox_2, real DDS)
publish /diagnostics; the statuses a probe receives are run through diagnostic_aggregator's
naming rules (restated in aggregator_rules.py) with config/diagnostic_aggregator.yaml.
"""
from pathlib import Path
import subprocess
import sys
import time

from aggregator_rules import Aggregator, Item
from diagnostic_msgs.msg import DiagnosticArray
from gear_vib_sim.apps.aggregator import aggregator_config, monitor_checks
import pytest
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosutil import NodeProcess, Probe
import yaml

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / 'config' / 'diagnostic_aggregator.yaml'
RELIABLE = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)
pytestmark = pytest.mark.timeout(120)


def test_shipped_config_is_the_generated_one():
    shipped = yaml.safe_load(CONFIG.read_text())
    assert shipped == aggregator_config(['gearbox_1', 'gearbox_2'])
    proc = subprocess.run([sys.executable, '-m', 'gear_vib_sim.apps.cli', 'aggregator-config',
                           'gearbox_1', 'gearbox_2'], capture_output=True, text=True,
                          cwd=ROOT, check=True)
    assert yaml.safe_load(proc.stdout) == shipped
    bad = subprocess.run([sys.executable, '-m', 'gear_vib_sim.apps.cli', 'aggregator-config',
                          'gearbox_1', '/gearbox_1'], capture_output=True, text=True, cwd=ROOT)
    assert bad.returncode == 2 and 'twice' in bad.stderr


def _collect(extra_args=()):
    """Return the latest /diagnostics statuses of two monitors, as aggregator items."""
    nodes = [NodeProcess('monitor_node', '-r', f'__ns:=/gearbox_{i}', *extra_args)
             for i in (1, 2)]
    probe = Probe('aggregator_probe')
    arrays = []
    probe.node.create_subscription(DiagnosticArray, '/diagnostics', arrays.append, RELIABLE)
    try:
        def both():
            hw = {st.hardware_id for a in arrays for st in a.status}
            return {'gearbox_1/gear_pair', 'gearbox_2/gear_pair'} <= hw
        assert probe.spin_until(both, 60), 'no /diagnostics from both monitors'
        # the STALE timeout (stale_after_s, 2 s) runs from a monitor's start: let it pass
        # and one diagnostics period more, so that the statuses are those of no input
        probe.spin_for(3.5)
        now = time.monotonic()
        latest = {}
        for a in arrays:
            for st in a.status:
                latest[(st.hardware_id, st.name)] = Item(st.name, st.level[0], st.message,
                                                         st.hardware_id, now)
        return list(latest.values()), now
    finally:
        probe.close()
        for n in nodes:
            code, _, err = n.stop()
            assert code == 0 and 'Traceback' not in err, err[-2000:]


def test_the_aggregator_config_groups_two_gearboxes():
    """
    Each gearbox's group holds exactly that monitor's checks.

    Each gearbox's group holds exactly that monitor's checks, named /Gearboxes/<ns>/<check>,
    none missing, none from the other gearbox, none left to the aggregator's 'Other'.
    """
    items, now = _collect()
    params = yaml.safe_load(CONFIG.read_text())['analyzers']['ros__parameters']
    agg = Aggregator(params)
    agg.feed(items)
    assert not agg.other, sorted(agg.other)
    report = agg.report(now)
    checks = monitor_checks()
    for i in (1, 2):
        group = report[f'/Gearboxes/gearbox_{i}']
        header, rows = group[0], group[1:]
        assert header.name == f'/Gearboxes/gearbox_{i}'
        assert sorted(r.name for r in rows) == sorted(f'/Gearboxes/gearbox_{i}/{c}'
                                                      for c in checks)
        assert all(r.message != 'Missing' for r in rows), [r.name for r in rows]
        assert {r.hardware_id for r in rows} == {f'gearbox_{i}/gear_pair'}
        # no vibration yet: the input is STALE, the group shows it
        assert header.level == max(r.level for r in rows) >= 2


def test_short_status_names_collide_in_the_aggregator():
    """
    Short status names collide in the aggregator.

    With diagnostic_updater's short names ('monitor: fm4') the two gearboxes' statuses
    have the same names: the aggregator keeps one item per name, so half of them vanish,
    and no prefix can route them to their gearbox's group.  Hence the monitor's default
    (diagnostic_updater.use_fqn: true).
    """
    items, now = _collect(['-p', 'diagnostic_updater.use_fqn:=false'])
    names = {it.name for it in items}
    assert names == {f'monitor: {c}' for c in monitor_checks()}
    assert len(items) == 2 * len(names)           # both gearboxes published every check
    params = yaml.safe_load(CONFIG.read_text())['analyzers']['ros__parameters']
    agg = Aggregator(params)
    agg.feed(items)
    assert len(agg.other) == len(names)           # keyed by name: one gearbox overwrote
    for group in agg.report(now).values():
        assert all(r.message == 'Missing' for r in group[1:])
