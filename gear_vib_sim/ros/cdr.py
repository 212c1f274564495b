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
``std_msgs/msg/Float64MultiArray`` in its serialised form (ROS 2 CDR), without rclpy.

The vibration stream is a Float64MultiArray of a few thousand doubles.  Building the
Python message and letting rclpy convert and serialise it costs more than the samples'
computation; these functions go straight between numpy and the bytes a publisher sends
(``Publisher.publish(bytes)``) or a subscription with ``raw=True`` takes, as the bag
writer does.  Both endiannesses of plain CDR are read; anything else (XCDR2) is
:class:`CdrError`, for the caller's fallback to rclpy's deserialiser.

References
----------
OMG, "Common Object Request Broker Architecture (CORBA) Specification, Version 3.3,
Part 2", section 9.3 (CDR: primitive alignment, strings, sequences); OMG DDS-XTypes 1.3,
section 7.6.3.1.2 (the encapsulation identifiers CDR_BE = 0x0000, CDR_LE = 0x0001).

"""
from __future__ import annotations

import struct
from typing import Sequence

import numpy as np

__all__ = ['CdrError', 'float64_multiarray_cdr', 'float64_multiarray_fields']

_CDR_LE = b'\x00\x01\x00\x00'      # encapsulation header: plain CDR, little endian


class CdrError(ValueError):
    """Bytes that are not a plain-CDR Float64MultiArray (the reason is the message)."""


def _cdr_string(text: str, pos: int) -> tuple[bytes, int]:
    """Return a CDR string at body offset ``pos`` (uint32 length with NUL, bytes, NUL)."""
    raw = text.encode()
    out = struct.pack('<I', len(raw) + 1) + raw + b'\x00'
    return out, pos + len(out)


def float64_multiarray_cdr(dims: Sequence[tuple[str, int, int]], data: np.ndarray,
                           data_offset: int = 0) -> bytes:
    """
    Return a ``std_msgs/msg/Float64MultiArray`` serialised as ROS 2 CDR (little endian).

    The bytes ``rosbags``' generic serialiser gives for the same message (tested), which
    rclpy deserialises to the same message (tested; rclpy's own serialiser leaves its
    padding bytes uninitialised), built in one go: the encapsulation header,
    ``layout.dim`` as (label, size, stride) triples, ``layout.data_offset``, then
    ``data`` (any shape, flattened in C order) as a sequence of float64 whose elements
    start on an 8-byte boundary of the body (no padding when it is empty).  ``data`` is
    copied once, into the result.
    """
    parts, pos = [_CDR_LE, struct.pack('<I', len(dims))], 4
    for label, size, stride in dims:
        text, pos = _cdr_string(label, pos)
        pad = -pos % 4
        parts += [text, b'\x00' * pad, struct.pack('<II', size, stride)]
        pos += pad + 8
    values = np.ascontiguousarray(data, dtype='<f8')
    parts.append(struct.pack('<II', data_offset, values.size))
    pos += 8
    if values.size:
        parts += [b'\x00' * (-pos % 8), memoryview(values).cast('B')]
    return b''.join(parts)


def float64_multiarray_fields(raw: bytes) -> tuple[list[str], list[int], list[int], int,
                                                   np.ndarray]:
    """
    Return the fields of a serialised Float64MultiArray: labels, sizes, strides, offset, data.

    The tuple :func:`gear_vib_sim.signal_processing.stream.fields_of` gives for the
    message object, with ``data`` a read-only float64 view of ``raw`` (no copy for little
    endian; padding bytes are not read, rclpy leaves them uninitialised).  Raises
    :class:`CdrError` for bytes that are not a whole plain-CDR message (wrong
    encapsulation, truncated, a string without its NUL, more bytes left over than the
    alignment of the end gives).
    """
    buf = memoryview(raw)
    if len(buf) < 8 or buf[0] != 0 or buf[1] not in (0, 1):
        head = bytes(buf[:4]).hex()
        raise CdrError(f'not a plain CDR message (encapsulation {head or "missing"})')
    e = '<' if buf[1] == 1 else '>'
    u32, u32x2 = struct.Struct(e + 'I'), struct.Struct(e + 'II')
    end = len(buf)
    try:
        pos = 4                                  # alignment counts from here (the body)
        (n_dims,), pos = u32.unpack_from(buf, pos), pos + 4
        if n_dims > (end - pos) // 13:         # a dimension takes at least 13 bytes
            raise CdrError(f'{n_dims} layout dimensions in {end} bytes')
        labels, sizes, strides = [], [], []
        for _ in range(n_dims):
            pos += -(pos - 4) % 4
            (length,), pos = u32.unpack_from(buf, pos), pos + 4
            if length < 1 or pos + length > end or buf[pos + length - 1] != 0:
                raise CdrError('a dimension label is not a NUL-terminated string')
            labels.append(bytes(buf[pos:pos + length - 1]).decode())
            pos += length
            pos += -(pos - 4) % 4
            (size, stride), pos = u32x2.unpack_from(buf, pos), pos + 8
            sizes.append(size)
            strides.append(stride)
        pos += -(pos - 4) % 4
        (offset, count), pos = u32x2.unpack_from(buf, pos), pos + 8
        if count:
            pos += -(pos - 4) % 8
        if not 0 <= end - (pos + 8 * count) < 8:     # Fast CDR may pad the end to 8
            raise CdrError(f'{count} doubles do not fill the {end - pos} bytes left')
    except struct.error as err:
        raise CdrError(f'truncated message: {err}') from None
    except UnicodeDecodeError as err:
        raise CdrError(f'a dimension label is not UTF-8: {err}') from None
    data = np.frombuffer(buf, dtype=e + 'f8', count=count, offset=pos)
    return labels, sizes, strides, offset, data
