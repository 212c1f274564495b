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
``gear-vib record``: live topics into a ROS 2 bag (MCAP storage), without ros2cli.

    gear-vib record --namespace /gearbox_1 --out run_bag --duration 60

Subscribes to each topic as soon as a publisher of it is seen (the graph is polled every
``POLL_PERIOD_S``), with the QoS that hears every publisher
(:func:`~gear_vib_sim.apps.bag_qos.request_for_offers`, rosbag2's rule), and writes every
message as it arrives, serialized as received (CDR), logged at the recorder's ROS time of
arrival.  The bag layout is that of :mod:`.bag` (``gear-vib simulate``): one ``.mcap``
file with the message definitions embedded and ``metadata.yaml`` in rosbag2's version 8,
whose ``offered_qos_profiles`` are the publishers' own profiles, as ``ros2 bag record``
writes them.  Ctrl-C (SIGINT), SIGTERM or the end of ``--duration`` close the bag: index
and ``metadata.yaml`` written, exit code 0.
"""
from __future__ import annotations

import math
import signal
import sys
import time
from typing import Any, Sequence

from rclpy.node import Node

from .bag_qos import message_class, request_for_offers, to_bag_qos

__all__ = ['Recorder', 'DEFAULT_TOPICS', 'run']

DEFAULT_TOPICS = ('vibration', 'fault_state', '/diagnostics', 'alarm')
POLL_PERIOD_S = 0.1
DEPTH = 1000             # subscription queue: a Python writer may lag a burst


class Recorder(Node):
    """A node that writes the messages of ``topics`` into a rosbags ``Writer``."""

    def __init__(self, writer: Any, topics: Sequence[str], namespace: str = '',
                 duration_s: float | None = None) -> None:
        super().__init__('gear_vib_record', namespace=namespace or '/')
        from rosbags.typesys import get_typestore, Stores
        self._store = get_typestore(Stores.ROS2_JAZZY)
        self._writer = writer
        self._wanted = [self.resolve_topic_name(t) for t in topics]
        self._conns: dict[str, Any] = {}
        self._subs: dict[str, Any] = {}
        self._skipped: set[str] = set()
        self.counts: dict[str, int] = {}
        self.duration_s = duration_s
        self.first_ns: int | None = None       # monotonic time of the first message
        self._timer = self.create_timer(POLL_PERIOD_S, self.poll)
        self.get_logger().info(f'recording {", ".join(self._wanted)}')
        self.poll()

    @property
    def topics(self) -> list[str]:
        return list(self._wanted)

    def poll(self) -> None:
        """Subscribe to every wanted topic that has a publisher now."""
        for topic in self._wanted:
            if topic in self._subs or topic in self._skipped:
                continue
            infos = self.get_publishers_info_by_topic(topic)
            if not infos:
                continue
            types = sorted({i.topic_type for i in infos})
            msgtype = types[0]
            if len(types) > 1:
                self.get_logger().warning(f'{topic}: publishers of several types {types}; '
                                          f'recording {msgtype}')
            try:
                cls = message_class(msgtype)
                if msgtype not in self._store.types:
                    raise ValueError(f'no definition of {msgtype} to embed')
            except ValueError as exc:
                self.get_logger().error(f'{topic}: not recorded: {exc}')
                self._skipped.add(topic)
                continue
            offers = [i.qos_profile for i in infos if i.topic_type == msgtype]
            self._conns[topic] = self._writer.add_connection(
                topic, msgtype, typestore=self._store,
                offered_qos_profiles=[to_bag_qos(o) for o in offers])
            self.counts[topic] = 0
            qos = request_for_offers(offers, DEPTH)
            self._subs[topic] = self.create_subscription(
                cls, topic, lambda data, t=topic: self._on_message(t, data), qos, raw=True)
            self.get_logger().info(
                f'subscribed to {topic} ({msgtype}, {qos.reliability.name.lower()}, '
                f'{qos.durability.name.lower()})')

    def _on_message(self, topic: str, data: bytes) -> None:
        self._writer.write(self._conns[topic], self.get_clock().now().nanoseconds, data)
        self.counts[topic] += 1
        if self.first_ns is None:
            self.first_ns = time.monotonic_ns()

    def done(self) -> bool:
        """Return True once ``duration_s`` has passed since the first message."""
        return (self.duration_s is not None and self.first_ns is not None
                and time.monotonic_ns() - self.first_ns >= self.duration_s * 1e9)


def _spin(executor, node: Recorder) -> None:
    """
    Spin until ``--duration``, SIGINT or SIGTERM.

    The signals only set a flag here (run_node's handlers would raise in the middle of a
    write, between the chunk index entry and the record), so the bag is closed between
    two messages.
    """
    stop: list[int] = []
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, lambda signum, frame: stop.append(signum))
    while node.context.ok() and not node.done() and not stop:
        executor.spin_once(timeout_sec=0.05)


def run(args: Any) -> int:
    """Run ``gear-vib record`` (arguments of :func:`gear_vib_sim.apps.cli.build_parser`)."""
    from pathlib import Path

    from .bag import open_bag
    from ..physics.params import ParameterError
    from ..ros.node_main import run_node

    out = Path(args.out)
    if out.exists():
        raise ParameterError('--out', f'{out} exists already: a bag is written into a new '
                             'directory')
    if not out.parent.is_dir():
        raise ParameterError('--out', f'{out}: the directory {out.parent} does not exist')
    if args.duration is not None and not (args.duration > 0 and math.isfinite(args.duration)):
        raise ParameterError('--duration', 'must be a positive number of seconds')
    topics = [t.strip() for t in args.topics.split(',') if t.strip()] if args.topics \
        else list(DEFAULT_TOPICS)
    if not topics:
        raise ParameterError('--topics', 'names no topic')
    writer = open_bag(out)
    made: list[Recorder] = []

    def make() -> Recorder:
        made.append(Recorder(writer, topics, args.namespace, args.duration))
        return made[0]

    try:
        code = run_node('gear-vib record', make, ['gear-vib', *args.ros_args], _spin)
    finally:
        writer.close()
    if made and not args.quiet:
        counts = ', '.join(f'{t} {n}' for t, n in made[0].counts.items()) or 'no message'
        print(f'gear-vib record: wrote {out}: {counts}', file=sys.stderr)
    return code
