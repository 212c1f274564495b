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

"""How the nodes end: Ctrl-C (SIGINT) and SIGTERM, each node in its own process."""
import re
import signal
import time

from diagnostic_msgs.msg import DiagnosticArray
import pytest
from rclpy.qos import QoSProfile, ReliabilityPolicy

from rosutil import NodeProcess, Probe, ROSOUT_FAILURE

pytestmark = pytest.mark.timeout(120)
RELIABLE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
@pytest.mark.parametrize('module', ['simulator_node', 'monitor_node'])
def test_a_signal_ends_the_node_cleanly_and_its_last_logs_reach_rosout(module, sig):
    """
    A signal ends the node cleanly and its last logs reach /rosout.

    Exit code 0 within 2 s, no traceback, and the lines logged while stopping (the
    simulator's timing record) are published, not refused by a shut-down context.
    """
    ns = f'/t_end_{module[:3]}_{sig.name.lower()}'
    logger = f'{ns[1:]}.{module.split("_")[0]}'           # the node's own logger only
    node = NodeProcess(module, '-r', f'__ns:={ns}', '--log-level', f'{logger}:=debug')
    probe = Probe('end_probe')
    try:
        if module == 'simulator_node':
            got = probe.listen(f'{ns}/vibration')
        else:
            got = []
            probe.node.create_subscription(DiagnosticArray, '/diagnostics', got.append,
                                           RELIABLE)
        assert probe.spin_until(lambda: len(got) >= 3, 30), 'the node did not come up'
    finally:
        probe.close()
    t0 = time.monotonic()
    node.proc.send_signal(sig)
    code, _, err = node.stop(sig, timeout=10.0)
    took = time.monotonic() - t0
    assert code == 0 and 'Traceback' not in err, err[-2000:]
    assert ROSOUT_FAILURE not in err
    assert took < 2.0, f'{took:.2f} s to stop'
    if module == 'simulator_node':
        assert 'timing: ' in err, err[-2000:]
    # before it spins, the node left its start-up objects out of the collector's walks
    # (freeze_startup_objects): tens of thousands of them
    frozen = re.search(r'(\d+) start-up objects left out of the cyclic garbage collector', err)
    assert frozen and int(frozen[1]) > 20000, err[-2000:]
