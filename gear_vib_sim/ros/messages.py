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
The vibration contract on std_msgs messages (see :mod:`gear_vib_sim.signal_processing.stream`).

Building a ``Float64MultiArray`` in the contract's row-major layout, and reading one back
into the fields the pure core takes.  Assigning a numpy array to ``data`` is slow in
rclpy: the rows go in as an ``array.array`` of their bytes.
"""
from __future__ import annotations

import array
from typing import Sequence

import numpy as np
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from ..signal_processing import stream

__all__ = ['array_message', 'fields']


def array_message(labels: Sequence[str], rows: np.ndarray,
                  samples_label: str = stream.SAMPLES_LABEL) -> Float64MultiArray:
    """
    Build a Float64MultiArray in the vibration layout.

    A Float64MultiArray in the vibration layout: ``rows`` (n, c) under ``labels`` (c),
    ``samples_label`` on dim[0] (a :class:`~gear_vib_sim.signal_processing.stream.Stamp`'s
    label for a stream, plain ``samples`` otherwise).
    """
    rows = np.ascontiguousarray(rows, dtype=np.float64)
    n, c = rows.shape
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=samples_label, size=n, stride=n * c),
                      MultiArrayDimension(label=','.join(labels), size=c, stride=c)]
    msg.layout.data_offset = 0
    msg.data = array.array('d', rows.tobytes())
    return msg


def fields(msg: Float64MultiArray) -> tuple:
    """
    Return the message as the fields the core's decoder takes.

    The message as the fields the core's decoder takes (labels, sizes, strides, offset,
    data).
    """
    return stream.fields_of(msg)
