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
The bag writer's own CDR serialiser against rosbags' generic one, byte for byte.

Every padding case of the layout (label lengths 0-8, 0-3 dimensions, empty and non-empty
data) and a whole bag written by ``gear-vib simulate``: each message in it, decoded and
serialised again by rosbags, gives the bytes the file holds.
"""
import os
from pathlib import Path
import subprocess
import sys

from gear_vib_sim.apps.bag import float64_multiarray_cdr
from gear_vib_sim.signal_processing.stream import Stamp
import numpy as np
import pytest
from rosbags.rosbag2 import Reader
from rosbags.typesys import get_typestore, Stores

ROOT = Path(__file__).resolve().parents[1]
MSGTYPE = 'std_msgs/msg/Float64MultiArray'
STORE = get_typestore(Stores.ROS2_JAZZY)


def generic(dims, data, data_offset=0) -> bytes:
    """Serialise with rosbags' typestore (the reference)."""
    t = STORE.types
    layout = t['std_msgs/msg/MultiArrayLayout'](
        dim=[t['std_msgs/msg/MultiArrayDimension'](label=lbl, size=s, stride=st)
             for lbl, s, st in dims], data_offset=data_offset)
    msg = t[MSGTYPE](layout=layout, data=np.asarray(data, dtype=np.float64).reshape(-1))
    return bytes(STORE.serialize_cdr(msg, MSGTYPE))


@pytest.mark.parametrize('n_dims', [0, 1, 2, 3])
@pytest.mark.parametrize('size', [0, 1, 3, 2 * 5])
def test_every_padding_case_matches_the_generic_serialiser(n_dims, size):
    rng = np.random.default_rng(n_dims * 100 + size)
    for length in range(9):
        dims = [('é' * (length // 2) + 'x' * (length % 2 + k), int(rng.integers(0, 2 ** 32)),
                 int(rng.integers(0, 2 ** 32))) for k in range(n_dims)]
        data = rng.standard_normal(size) * 10.0 ** rng.integers(-300, 300, size)
        if size >= 3:
            data[:3] = [np.nan, -0.0, np.inf]
        offset = int(rng.integers(0, 2 ** 32))
        ours = float64_multiarray_cdr(dims, data.reshape(-1, 1) if size else data, offset)
        assert ours == generic(dims, data, offset), (dims, size)


def test_a_strided_or_float32_block_is_serialised_as_its_float64_values():
    rows = np.arange(24, dtype=np.float32).reshape(4, 6)[:, ::2]
    dims = [('samples', 4, 12), ('a,b,c', 3, 3)]
    assert float64_multiarray_cdr(dims, rows) == generic(dims, rows.astype(np.float64))


def test_every_message_of_a_simulated_bag_is_what_rosbags_would_write(tmp_path):
    bag = tmp_path / 'bag'
    proc = subprocess.run([sys.executable, '-m', 'gear_vib_sim.apps.cli', 'simulate',
                           '--duration', '1.23', '--chunk-s', '0.5', '--out', str(bag),
                           '--quiet', '--t0-ns', '1700000000123456789', '-p',
                           'noise_accel_mps2:=1.0', '-p',
                           'fault_state_period_s:=0.4'],
                          cwd=ROOT, capture_output=True, text=True, timeout=300,
                          env=dict(os.environ, PYTHONPATH=str(ROOT)))
    assert proc.returncode == 0, proc.stderr
    counts = {}
    with Reader(bag) as reader:
        for conn, log_ns, raw in reader.messages():
            msg = STORE.deserialize_cdr(raw, conn.msgtype)
            # logged when the node would publish it: after its last sample (vibration),
            # at its first (fault_state)
            stamp = Stamp.parse(msg.layout.dim[0].label)
            after = msg.layout.dim[0].size if conn.topic == '/vibration' else 0
            assert log_ns == stamp.time_ns(after), conn.topic
            again = generic([(d.label, d.size, d.stride) for d in msg.layout.dim], msg.data,
                            msg.layout.data_offset)
            assert bytes(raw) == again, conn.topic
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
    # 1.23 s of 20 ms messages (the last one short), a fault-state row every 0.4 s
    assert counts == {'/vibration': 62, '/fault_state': 4}
