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
The nodes' own Float64MultiArray CDR against rclpy's serialiser and rosbags' big endian.

The simulator publishes bytes built by :func:`float64_multiarray_cdr` and the monitor reads
them in place with :func:`float64_multiarray_fields`: rclpy must read our bytes as the
message, we must read rclpy's bytes (``serialize_message``) as rclpy does, for every
padding case, and malformed bytes must give CdrError, never another exception
(test_bag_cdr.py compares the bytes with rosbags' serialiser).
"""
from gear_vib_sim.ros.cdr import CdrError, float64_multiarray_cdr, float64_multiarray_fields
from gear_vib_sim.ros.messages import array_message
from gear_vib_sim.ros.monitor_node import raw_fields
from gear_vib_sim.signal_processing.stream import fields_of, Stamp
import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.typesys import get_typestore, Stores
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

STORE = get_typestore(Stores.ROS2_JAZZY)
MSGTYPE = 'std_msgs/msg/Float64MultiArray'


def _message(dims, data, offset=0) -> Float64MultiArray:
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=lbl, size=s, stride=st) for lbl, s, st in dims]
    msg.layout.data_offset = offset
    msg.data = np.asarray(data, dtype=np.float64).ravel().tolist()
    return msg


def _cases():
    rng = np.random.default_rng(7)
    for n_dims in range(4):
        for size in (0, 1, 3, 10):
            for length in range(9):
                dims = [('é' * (length // 2) + 'x' * (length % 2 + k),
                         int(rng.integers(0, 2 ** 32)), int(rng.integers(0, 2 ** 32)))
                        for k in range(n_dims)]
                data = rng.standard_normal(size) * 10.0 ** rng.integers(-300, 300, size)
                if size >= 3:
                    data[:3] = [np.nan, -0.0, np.inf]
                yield dims, data, int(rng.integers(0, 2 ** 32))


def _same(a, b) -> bool:
    return a[:4] == b[:4] and np.array_equal(np.asarray(a[4]), np.asarray(b[4]), equal_nan=True)


def test_the_bytes_are_rclpys_and_read_back_as_rclpy_reads_them():
    n = 0
    for dims, data, offset in _cases():
        msg = _message(dims, data, offset)
        want = fields_of(msg)
        ours = float64_multiarray_cdr(dims, data, offset)
        assert _same(fields_of(deserialize_message(ours, Float64MultiArray)), want), dims
        # rclpy's bytes (padding uninitialised, the end padded to 8) read in place
        got = float64_multiarray_fields(serialize_message(msg))
        assert _same(got, want), dims
        assert list(got[4].view(np.uint64)) == list(np.asarray(data).view(np.uint64))  # -0.0
        n += 1
    assert n == 4 * 4 * 9


def test_a_vibration_block_round_trips_in_place():
    stamp = Stamp(1_797_000_000_123_456_789, 51_200 * 7, 51_200)
    rows = np.random.default_rng(1).standard_normal((1024, 6))
    labels = ['time_s', 'pinion_angle_rad', 'a_mps2', 'b_mps2', 'c_mps2', 'd_mps2']
    raw = float64_multiarray_cdr([(stamp.label(), 1024, rows.size), (','.join(labels), 6, 6)],
                                 rows)
    msg = deserialize_message(raw, Float64MultiArray)
    assert _same(fields_of(msg), fields_of(array_message(labels, rows, stamp.label())))
    got = float64_multiarray_fields(raw)
    assert got[:4] == ([stamp.label(), ','.join(labels)], [1024, 6], [6144, 6], 0)
    assert np.array_equal(got[4].reshape(1024, 6), rows)
    assert not got[4].flags.writeable and not got[4].flags.owndata      # a view, no copy


def test_big_endian_cdr_is_read_too():
    dims = [('samples', 3, 6), ('time_s,x', 2, 2)]
    data = np.array([0.0, 1.5, 0.01, -2.0, 0.02, 3.25])
    t = STORE.types
    msg = t[MSGTYPE](layout=t['std_msgs/msg/MultiArrayLayout'](
        dim=[t['std_msgs/msg/MultiArrayDimension'](label=lbl, size=s, stride=st)
             for lbl, s, st in dims], data_offset=0), data=data)
    be = bytes(STORE.serialize_cdr(msg, MSGTYPE, little_endian=False))
    assert be[:2] == b'\x00\x00'
    got = float64_multiarray_fields(be)
    assert got[:4] == (['samples', 'time_s,x'], [3, 2], [6, 2], 0)
    assert np.array_equal(got[4], data)


def test_malformed_bytes_are_a_cdr_error_at_every_cut():
    raw = float64_multiarray_cdr([('samples', 2, 4), ('time_s,x', 2, 2)], np.arange(4.0))
    for cut in range(len(raw)):
        with pytest.raises(CdrError):
            float64_multiarray_fields(raw[:cut])
    with pytest.raises(CdrError, match='fill'):
        float64_multiarray_fields(raw + b'\x00' * 8)
    with pytest.raises(CdrError, match='plain CDR'):
        float64_multiarray_fields(b'\x00\x07\x00\x00' + raw[4:])     # XCDR2
    bad = bytearray(raw)
    bad[12 + len('samples')] = ord('!')                              # the label's NUL
    with pytest.raises(CdrError, match='NUL'):
        float64_multiarray_fields(bytes(bad))
    huge = bytearray(raw)
    huge[4:8] = (10 ** 9).to_bytes(4, 'little')                      # dimensions
    with pytest.raises(CdrError, match='dimensions'):
        float64_multiarray_fields(bytes(huge))


def test_the_monitors_reader_falls_back_to_rclpy_and_rejects_garbage():
    raw = float64_multiarray_cdr([('samples', 2, 4), ('time_s,x', 2, 2)], np.arange(4.0))
    assert _same(raw_fields(raw), float64_multiarray_fields(raw))
    other = b'\x00\x07\x00\x00' + raw[4:]              # not plain CDR: what rclpy reads
    assert _same(raw_fields(other),
                 fields_of(deserialize_message(other, Float64MultiArray)))
    for junk in (b'', b'\xff' * 40, raw[:20]):
        with pytest.raises(ValueError):
            raw_fields(junk)
