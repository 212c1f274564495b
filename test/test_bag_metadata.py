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
Our bags' metadata.yaml against what rosbag2 (Jazzy) itself writes and reads.

No ros2cli here, so rosbag2's reader cannot run; instead the fields are checked against
a metadata.yaml written by rosbag2 (test/resources/rosbag2_jazzy_v8_metadata.yaml, from
rosbag2's own test resources, source in its header) and against what Jazzy's reader
requires (rosbag2_storage/include/rosbag2_storage/yaml.hpp, jazzy branch: every key it
reads with ``as<>`` for version 8, the QoS string that rosbag2_storage/src/qos.cpp
parses for version < 9), and each topic's type hash against the hash that Jazzy's
interface generator wrote for the installed message packages (``share/<pkg>/msg/*.json``).
"""
from __future__ import annotations

import json
import os
from pathlib import Path
import subprocess
import sys

import pytest
from rosutil import node_env, ROOT
import yaml

REFERENCE = Path(__file__).parent / 'resources' / 'rosbag2_jazzy_v8_metadata.yaml'
# keys Jazzy's convert<BagMetadata>::decode reads for version 8 (yaml.hpp)
REQUIRED = {'version', 'storage_identifier', 'duration', 'starting_time', 'message_count',
            'topics_with_message_count', 'relative_file_paths', 'compression_format',
            'compression_mode', 'files', 'custom_data', 'ros_distro'}
REQUIRED_TOPIC = {'name', 'type', 'serialization_format', 'offered_qos_profiles',
                  'type_description_hash'}
REQUIRED_QOS = {'history', 'depth', 'reliability', 'durability', 'deadline', 'lifespan',
                'liveliness', 'liveliness_lease_duration', 'avoid_ros_namespace_conventions'}


def keys(node, path=''):
    """Every key path of a YAML tree (lists by their first item), QoS strings parsed."""
    out = set()
    if isinstance(node, dict):
        for k, v in node.items():
            p = f'{path}/{k}'
            out.add(p)
            if k == 'offered_qos_profiles':
                v = yaml.safe_load(v) if v else []
            out |= keys(v, p)
    elif isinstance(node, list) and node:
        out |= keys(node[0], path + '[]')
    return out


@pytest.fixture(scope='module')
def bag(tmp_path_factory):
    out = tmp_path_factory.mktemp('meta') / 'bag'
    done = subprocess.run([sys.executable, '-m', 'gear_vib_sim.apps.cli', 'simulate',
                           '--duration', '0.5', '--out', str(out), '--channels',
                           'pinion_y_accel', '--monitor', '--quiet'], env=node_env(),
                          cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    return out


@pytest.fixture(scope='module')
def ours(bag):
    return yaml.safe_load((bag / 'metadata.yaml').read_text())


def test_same_keys_as_a_metadata_yaml_rosbag2_wrote(ours):
    ref = yaml.safe_load(REFERENCE.read_text())
    assert keys(ours) == keys(ref)


def test_every_field_jazzys_reader_requires_with_its_type(ours):
    info = ours['rosbag2_bagfile_information']
    assert REQUIRED <= set(info) and info['version'] == 8
    assert info['storage_identifier'] == 'mcap'
    assert isinstance(info['duration']['nanoseconds'], int)
    assert isinstance(info['starting_time']['nanoseconds_since_epoch'], int)
    assert all(isinstance(p, str) for p in info['relative_file_paths'])
    assert {'path', 'starting_time', 'duration', 'message_count'} <= set(info['files'][0])
    assert info['custom_data'] is None or isinstance(info['custom_data'], dict)
    for t in info['topics_with_message_count']:
        meta = t['topic_metadata']
        assert REQUIRED_TOPIC <= set(meta) and isinstance(t['message_count'], int)
        assert isinstance(meta['offered_qos_profiles'], str)     # version < 9: a string
        for q in yaml.safe_load(meta['offered_qos_profiles']):
            assert REQUIRED_QOS <= set(q)
            ints = ('history', 'depth', 'reliability', 'durability', 'liveliness')
            assert all(isinstance(q[k], int) for k in ints)
            assert all(set(q[k]) == {'sec', 'nsec'}
                       for k in ('deadline', 'lifespan', 'liveliness_lease_duration'))


def _interface_json(msgtype: str) -> Path:
    pkg, kind, name = msgtype.split('/')
    roots = [*filter(None, os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep)),
             sys.prefix]
    for root in roots:
        p = Path(root) / 'share' / pkg / kind / f'{name}.json'
        if p.is_file():
            return p
    pytest.fail(f'no {pkg}/{kind}/{name}.json under {roots}')


def test_type_hashes_are_jazzys_own(ours):
    """type_description_hash: the RIHS01 hash rosidl generated for the installed type."""
    topics = ours['rosbag2_bagfile_information']['topics_with_message_count']
    types = {t['topic_metadata']['type']: t['topic_metadata']['type_description_hash']
             for t in topics}
    assert {'std_msgs/msg/Float64MultiArray', 'diagnostic_msgs/msg/DiagnosticArray',
            'std_msgs/msg/Float64'} <= set(types)
    for msgtype, digest in types.items():
        generated = json.loads(_interface_json(msgtype).read_text())['type_hashes']
        assert digest == next(h['hash_string'] for h in generated
                              if h['type_name'] == msgtype), msgtype


def _generated_hash(msgtype: str) -> str:
    generated = json.loads(_interface_json(msgtype).read_text())['type_hashes']
    return next(h['hash_string'] for h in generated if h['type_name'] == msgtype)


def test_each_mcap_channel_carries_its_qos_and_type_hash_as_rosbag2s_plugin_writes(bag, ours):
    """
    The .mcap alone tells each topic's offered QoS and RIHS01 hash (channel metadata).

    rosbag2's MCAP plugin writes ``offered_qos_profiles`` and ``topic_type_hash`` into each
    channel; ``ros2 bag reindex`` and rosbag2 opening a bare .mcap take them from there.
    Read with the ``mcap`` package's own reader.
    """
    from mcap.reader import make_reader
    with open(next(bag.glob('*.mcap')), 'rb') as f:
        summary = make_reader(f).get_summary()
    channels = list(summary.channels.values())
    yaml_topics = {t['topic_metadata']['name']: t['topic_metadata'] for t in
                   ours['rosbag2_bagfile_information']['topics_with_message_count']}
    assert sorted(c.topic for c in channels) == sorted(yaml_topics)
    for c in channels:
        msgtype = summary.schemas[c.schema_id].name
        assert set(c.metadata) == {'offered_qos_profiles', 'topic_type_hash'}, c.metadata
        assert c.metadata['topic_type_hash'] == _generated_hash(msgtype), (c.topic, msgtype)
        assert c.metadata['topic_type_hash'] == yaml_topics[c.topic]['type_description_hash']
        assert yaml.safe_load(c.metadata['offered_qos_profiles']) == \
            yaml.safe_load(yaml_topics[c.topic]['offered_qos_profiles']), c.topic
