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
gear-vib simulate --monitor: the monitor's topics in the bag, read back with rosbags.

The bag's alarms, diagnostics and indicator rows must be what the pure monitor core says
when it is fed the bag's own vibration messages at their log times; topic names, types
and offered QoS those of the monitor node's publishers.
"""
from __future__ import annotations

import subprocess
import sys

from gear_vib_sim.signal_processing.monitor import Monitor
from gear_vib_sim.signal_processing.monitor_config import MonitorConfig
from gear_vib_sim.signal_processing.stream import decode
import numpy as np
import pytest
from rosbags.rosbag2 import Reader
from rosbags.typesys import get_typestore, Stores
from rosutil import node_env, ROOT
import yaml

STORE = get_typestore(Stores.ROS2_JAZZY)
# absolute limits that the noisy signal crosses: WARN then ERROR after the hold
MONITOR_YAML = """
monitor:
  ros__parameters:
    window_revs: 5
    update_revs: 5
    baseline_revs: 20
    diagnostics_period_s: 0.5
    alarms:
      rms: {mode: absolute, warn: 1.0, error: 1000000.0, hold_s: 0.5}
      residual_rms: {mode: absolute, warn: 0.5, error: 2.0, hold_s: 1.0}
"""


@pytest.fixture(scope='module')
def bag(tmp_path_factory):
    tmp = tmp_path_factory.mktemp('simulate_monitor')
    params = tmp / 'monitor.yaml'
    params.write_text(MONITOR_YAML)
    out = tmp / 'bag'
    done = subprocess.run(
        [sys.executable, '-m', 'gear_vib_sim.apps.cli', 'simulate', '--duration', '4',
         '--out', str(out), '--channels', 'pinion_y_accel', '--monitor-params', str(params),
         '-p', 'noise_accel_mps2:=20.0', '-p', 'crack_depth_m:=1.5e-3',
         '-p', 'crack_length_m:=6e-3', '--quiet'],
        env=node_env(), cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    topics: dict[str, list] = {}
    with Reader(out) as reader:
        conns = {c.topic: c for c in reader.connections}
        for c, t, raw in reader.messages():
            topics.setdefault(c.topic, []).append((t, STORE.deserialize_cdr(raw, c.msgtype)))
    return out, topics, conns, yaml.safe_load(MONITOR_YAML)['monitor']['ros__parameters']


def flat(d, prefix=''):
    for k, v in d.items():
        if isinstance(v, dict):
            yield from flat(v, f'{prefix}{k}.')
        else:
            yield f'{prefix}{k}', v


def core_run(topics, params):
    """Run the pure core on the bag's vibration messages: (transitions, frames)."""
    config = MonitorConfig.from_params({'pinion_teeth': 30, 'gear_teeth': 25,
                                        **dict(flat(params))})
    vib = topics['/vibration']
    mon = Monitor(config, 0.0)
    transitions, frames = [], []
    for t_ns, m in vib:
        d = m.layout.dim
        t = t_ns * 1e-9
        upd = mon.on_messages([([x.label for x in d], [x.size for x in d],
                                [x.stride for x in d], m.layout.data_offset, m.data)], t, t)
        transitions += upd.transitions
        frames += upd.frames
    return transitions, frames


def test_alarms_are_the_monitor_cores_on_the_same_samples(bag):
    _, topics, _, params = bag
    transitions, frames = core_run(topics, params)
    want = [(tr.name, tr.from_level.name, tr.to_level.name, tr.reason, f'{tr.t:.6f}')
            for tr in transitions if tr.name != 'input']
    got = []
    for _, st in topics['/alarm']:
        kv = {k.key: k.value for k in st.values}
        if kv['check'] != 'input':
            got.append((kv['check'], kv['from'], kv['to'], kv['reason'], kv['time (s)']))
    assert {w[2] for w in want} >= {'WARN', 'ERROR'}       # the limits were crossed
    assert got == want
    rows = np.array([decode([x.label for x in m.layout.dim], [x.size for x in m.layout.dim],
                            [x.stride for x in m.layout.dim], 0, m.data).data[0]
                     for _, m in topics['/indicators/all']])
    core = np.array([[f.t_s, f.t_start_s, f.speed_rpm, f.revs, *f.values.values()]
                     for f in frames])
    assert len(rows) > 10 and np.array_equal(rows, core)
    assert [m.data for _, m in topics['/indicators/rms']] == [f.values['rms'] for f in frames]


def test_diagnostics_are_stamped_in_stream_time(bag):
    _, topics, _, params = bag
    diag = topics['/diagnostics']
    assert all(a.header.stamp.sec * 1_000_000_000 + a.header.stamp.nanosec == t
               for t, a in diag)
    vib = topics['/vibration']
    span_s = (vib[-1][0] - vib[0][0]) * 1e-9
    periodic = span_s / params['diagnostics_period_s']
    assert periodic <= len(diag) <= periodic + 1 + len(topics['/alarm'])
    names = {st.name for _, a in diag for st in a.status}
    assert {'/monitor: input', '/monitor: rms', '/monitor: residual_rms'} <= names


def test_topics_types_and_qos_are_the_monitor_nodes(bag):
    from gear_vib_sim.ros import monitor_node as node
    out, topics, conns, _ = bag
    meta = yaml.safe_load((out / 'metadata.yaml').read_text())
    qos = {t['topic_metadata']['name']: yaml.safe_load(t['topic_metadata']
                                                       ['offered_qos_profiles'])[0]
           for t in meta['rosbag2_bagfile_information']['topics_with_message_count']}
    expect = {'/diagnostics': ('diagnostic_msgs/msg/DiagnosticArray', node.RELIABLE),
              '/alarm': ('diagnostic_msgs/msg/DiagnosticStatus', node.ALARM_QOS),
              '/indicators/all': ('std_msgs/msg/Float64MultiArray', node.RELIABLE),
              '/indicators/sidebands': ('std_msgs/msg/Float64MultiArray', node.RELIABLE),
              '/indicators/fm4': ('std_msgs/msg/Float64', node.RELIABLE)}
    for topic, (msgtype, profile) in expect.items():
        assert conns[topic].msgtype == msgtype
        q = qos[topic]
        assert (q['reliability'], q['durability'], q['history'], q['depth']) == (
            int(profile.reliability), int(profile.durability), int(profile.history),
            profile.depth), topic
