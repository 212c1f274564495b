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
ROS 2 bags in MCAP storage, written without ROS (the ``rosbags`` package).

A bag is a directory holding one ``.mcap`` file and ``metadata.yaml`` as rosbag2 writes
them, so ``ros2 bag info`` and ``ros2 bag play`` take it.  Its topics and messages are
those of the live simulator node (:mod:`gear_vib_sim.ros.simulator_node`):

* ``vibration``: ``std_msgs/msg/Float64MultiArray`` in the layout of
  :mod:`gear_vib_sim.signal_processing.stream`, one message per ``publish_period_s``,
  logged at the time of the sample after its last (when the node would publish it),
  offered with sensor-data QoS;
* ``fault_state``: one row of :data:`~gear_vib_sim.signal_processing.fault_state.
  FAULT_STATE_FIELDS` at the first sample and every ``fault_state_period_s``, logged at
  the time of the first sample it holds for, offered reliable and transient-local.

The message definitions are embedded in the MCAP file (``ros2msg`` schemas), and each
channel carries its offered QoS and its type's RIHS01 hash (:func:`open_bag`).  The MCAP
file grows by chunks of about 1 MiB; ``metadata.yaml`` and the file's index are written
at the end (see docs/recording.md for what a reader gets after a crash).
"""
from __future__ import annotations

import io
from pathlib import Path
from typing import Any

import numpy as np

from .streaming import RecordingWriter, RunInfo
from ..ros.cdr import float64_multiarray_cdr
from ..signal_processing.fault_state import FAULT_STATE_FIELDS

__all__ = ['BagWriter', 'open_bag', 'VIBRATION_TOPIC', 'FAULT_STATE_TOPIC', 'MSGTYPE',
           'float64_multiarray_cdr']

VIBRATION_TOPIC = '/vibration'
FAULT_STATE_TOPIC = '/fault_state'
MSGTYPE = 'std_msgs/msg/Float64MultiArray'
BAG_VERSION = 8          # the metadata.yaml version of Jazzy's rosbag2


def _qos(reliable: bool, transient_local: bool, depth: int):
    """Return a rosbags QoS profile as the simulator node offers it."""
    from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness,
                                    QosReliability, QosTime)
    never = QosTime(sec=0, nsec=0)
    return Qos(history=QosHistory.KEEP_LAST, depth=depth,
               reliability=QosReliability.RELIABLE if reliable else QosReliability.BEST_EFFORT,
               durability=(QosDurability.TRANSIENT_LOCAL if transient_local
                           else QosDurability.VOLATILE),
               deadline=never, lifespan=never, liveliness=QosLiveliness.AUTOMATIC,
               liveliness_lease_duration=never, avoid_ros_namespace_conventions=False)


def open_bag(path: str | Path):
    """
    Return an opened rosbags ``Writer`` of a bag in MCAP storage (``metadata.yaml`` version 8).

    Each MCAP channel's metadata holds ``offered_qos_profiles`` and ``topic_type_hash`` (the
    type's RIHS01 hash), as rosbag2's MCAP plugin writes them; rosbags writes the QoS only,
    so a reader that takes the hash from the ``.mcap`` alone (``ros2 bag reindex``, rosbag2
    opening the file without ``metadata.yaml``) would get none.  Where rosbags' MCAP writer
    is not laid out as expected, its own writer is used (the hash only in metadata.yaml).
    """
    from rosbags.rosbag2 import StoragePlugin, Writer
    try:
        from rosbags.rosbag2 import storage_mcap as sm
        base, channel, write_string, write_channel = (
            sm.McapWriter, sm.Channel, sm.write_string, sm.write_channel)
    except (ImportError, AttributeError):
        writer = Writer(path, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP)
        writer.open()
        return writer

    class Storage(base):
        def add_connection(self, connection: Any, offered_qos_profiles: str) -> None:
            meta = io.BytesIO()
            for key, value in (('offered_qos_profiles', offered_qos_profiles),
                               ('topic_type_hash', connection.digest)):
                write_string(meta, key)
                write_string(meta, value)
            self.channels.append(channel(connection.id, connection.msgtype, connection.topic,
                                         connection.ext.serialization_format,
                                         meta.getvalue()))
            self.channel_stats[connection.id] = 0
            write_channel(self.chunk.bio, self.channels[-1], self.schemas)

    class HashWriter(Writer):
        STORAGE_PLUGINS = {**Writer.STORAGE_PLUGINS, StoragePlugin.MCAP: Storage}

    writer = HashWriter(path, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP)
    writer.open()
    return writer


class BagWriter(RecordingWriter):
    """A rosbag2 directory in MCAP storage with the ``vibration`` and ``fault_state`` topics."""

    def __init__(self, path: str | Path, monitor: Any = None) -> None:
        self.path = Path(path)
        self._writer = None
        self.monitor = monitor       # a MonitorConfig: add the monitor's topics (.bag_monitor)
        self._mon = None

    def begin(self, info: RunInfo) -> None:
        from rosbags.typesys import get_typestore, Stores
        if self.path.exists():
            raise FileExistsError(f'{self.path} exists already: a bag is a new directory')
        self.info = info
        store = get_typestore(Stores.ROS2_JAZZY)
        self._store = store
        self._writer = open_bag(self.path)
        self._vib = self._writer.add_connection(
            VIBRATION_TOPIC, MSGTYPE, typestore=store,
            offered_qos_profiles=[_qos(False, False, 5)])
        self._fault = self._writer.add_connection(
            FAULT_STATE_TOPIC, MSGTYPE, typestore=store,
            offered_qos_profiles=[_qos(True, True, 1)])
        self._channel_label = ','.join(info.labels)
        if self.monitor is not None:
            from .bag_monitor import BagMonitor
            self._mon = BagMonitor(self._writer, store, self.monitor, info.t0_ns * 1e-9, _qos)

    @staticmethod
    def _message(samples_label: str, columns: str, rows: np.ndarray) -> bytes:
        """Return the CDR of one block (n, c) in the layout of :mod:`...stream`."""
        n, c = rows.shape
        return float64_multiarray_cdr([(samples_label, n, n * c), (columns, c, c)], rows)

    def write_chunk(self, first_index, rows, fault_states) -> None:
        info, spm = self.info, self.info.samples_per_message
        rows = np.ascontiguousarray(rows, dtype='<f8')
        faults = dict(fault_states)
        n = rows.shape[0]
        # the times of every sample and of the one after the last, at once (Stamp.time_ns
        # of each, from the same exact integer arithmetic)
        ns = info.stamp(first_index).times_ns(n + 1)
        times = [int(t) for t in ns[:n:spm]] + [int(ns[n])]     # message starts, end
        for j, a in enumerate(range(0, n, spm)):
            idx = first_index + a
            label = info.stamp(idx).label()
            if idx in faults:
                self._writer.write(self._fault, times[j], self._message(
                    label, ','.join(FAULT_STATE_FIELDS),
                    np.asarray([faults[idx]], dtype=np.float64)))
            part = rows[a:a + spm]
            self._writer.write(self._vib, times[j + 1],
                               self._message(label, self._channel_label, part))
            if self._mon is not None:
                self._mon.on_message(times[j + 1], self._channel_label, label, part)

    def close(self) -> None:
        if self._writer is not None:
            self._writer.close()
            self._writer = None

    def abort(self) -> None:
        """Leave the chunks written so far; no index, no metadata.yaml (as after a crash)."""
        if self._writer is not None:
            self._writer.abort()
            self._writer = None
