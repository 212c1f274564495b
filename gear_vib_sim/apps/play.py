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
``gear-vib play``: a ROS 2 bag published back at its recorded rate, without ros2cli.

    gear-vib play run_bag --clock --rate 2

Reads the bag with ``rosbags`` (``metadata.yaml`` and the MCAP file) and publishes each
message as recorded (serialized bytes, no decoding) when its log time falls due: message
times relative to the first one played, divided by ``--rate``.  One publisher per topic
with the recorded QoS (:func:`~gear_vib_sim.apps.bag_qos.offer_for_recorded`, rosbag2's
rule).  ``--clock [HZ]`` publishes ``/clock`` (``rosgraph_msgs/msg/Clock``, best effort,
keep last 1, as rclpy's time source subscribes) at HZ (40 by default, as ``ros2 bag play --clock``)
with the bag's time at that moment of the replay, so nodes with ``use_sim_time:=true``
follow the recorded time; a clock message also goes out at each played message's time
before the message.  ``--delay`` waits before the first message (time for subscribers to
be discovered), ``--start-offset`` skips the bag's first seconds, ``--topics`` plays only
those topics, ``--loop`` starts again at the end.  Reliable topics get up to
``ACK_WAIT_S`` after the last message for every reader to acknowledge it.
"""
from __future__ import annotations

import math
import sys
import time
from typing import Any

from .bag_qos import message_class, offer_for_recorded

__all__ = ['play', 'run', 'CLOCK_HZ']

CLOCK_HZ = 40.0
ACK_WAIT_S = 2.0
_NS = 1_000_000_000


def _clock_msg(t_ns: int):
    from rosgraph_msgs.msg import Clock
    msg = Clock()
    msg.clock.sec, msg.clock.nanosec = divmod(int(t_ns), _NS)
    return msg


def play(executor: Any, node: Any, reader: Any, connections: list, *, rate: float = 1.0,
         clock_hz: float | None = None, start_offset_s: float = 0.0, delay_s: float = 0.0,
         loop: bool = False, counts: dict[str, int] | None = None,
         wait_for_subscribers: bool = False) -> dict[str, int]:
    """
    Publish ``connections`` of an open rosbags ``Reader`` on ``node``.

    With ``wait_for_subscribers`` nothing is published (not /clock either) before every
    topic's publisher has matched a subscription (a reliable, volatile reader matched
    late misses what went before), then ``delay_s`` more.

    Returns ``counts`` (a new dict if None), the messages published per topic, kept up
    to date while it plays.
    """
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    pubs = {}
    for c in connections:
        if c.topic not in pubs:
            pubs[c.topic] = node.create_publisher(message_class(c.msgtype), c.topic,
                                                  offer_for_recorded(
                                                      c.ext.offered_qos_profiles))
    clock_pub = None
    if clock_hz is not None:
        from rosgraph_msgs.msg import Clock
        clock_pub = node.create_publisher(
            Clock, '/clock', QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
    counts = {} if counts is None else counts
    counts.update(dict.fromkeys(pubs, 0))
    start_ns = reader.start_time + int(round(start_offset_s * 1e9))
    waited = [*pubs.values(), *([clock_pub] if clock_pub is not None else [])]
    while wait_for_subscribers and node.context.ok() and not all(
            p.get_subscription_count() > 0 for p in waited):
        executor.spin_once(timeout_sec=0.05)
    deadline = time.monotonic() + delay_s
    while time.monotonic() < deadline and node.context.ok():
        executor.spin_once(timeout_sec=min(0.05, max(deadline - time.monotonic(), 0.0)))
    clock_period = 1.0 / clock_hz if clock_hz else math.inf
    while node.context.ok():
        wall0 = time.monotonic()
        next_clock = wall0
        for conn, t_ns, data in reader.messages(connections=connections, start=start_ns):
            due = wall0 + (t_ns - start_ns) * 1e-9 / rate
            while True:
                now = time.monotonic()
                if clock_pub is not None and now >= next_clock:
                    clock_pub.publish(_clock_msg(start_ns + (now - wall0) * rate * 1e9))
                    next_clock += clock_period * max(1, math.ceil((now - next_clock)
                                                                  / clock_period))
                if now >= due:
                    break
                time.sleep(min(due, next_clock) - now if clock_pub is not None
                           else due - now)
            if not node.context.ok():
                return counts
            if clock_pub is not None:
                clock_pub.publish(_clock_msg(t_ns))
            pubs[conn.topic].publish(bytes(data))
            counts[conn.topic] += 1
        if not loop:
            break
    end = time.monotonic() + ACK_WAIT_S
    from rclpy.duration import Duration
    for pub in pubs.values():
        if pub.qos_profile.reliability == ReliabilityPolicy.RELIABLE:
            pub.wait_for_all_acked(Duration(seconds=max(end - time.monotonic(), 0.0)))
    return counts


def run(args: Any) -> int:
    """Run ``gear-vib play`` (arguments of :func:`gear_vib_sim.apps.cli.build_parser`)."""
    from pathlib import Path

    import rclpy
    from rosbags.rosbag2 import Reader

    from ..physics.params import ParameterError
    from ..ros.node_main import run_node

    bag = Path(args.bag)
    if not (bag / 'metadata.yaml').is_file():
        raise ParameterError('BAG', f'{bag} has no metadata.yaml (a bag cut off by a crash: '
                             'gear-vib bag-reindex rebuilds it)')
    if not (math.isfinite(args.rate) and args.rate > 0):
        raise ParameterError('--rate', 'must be a positive number')
    for name, value in (('--delay', args.delay), ('--start-offset', args.start_offset)):
        if not (math.isfinite(value) and value >= 0):
            raise ParameterError(name, 'must be a non-negative number of seconds')
    if args.clock is not None and not (math.isfinite(args.clock) and args.clock > 0):
        raise ParameterError('--clock', 'must be a positive frequency in Hz')
    from rosbags.rosbag2 import ReaderError
    try:
        reader = Reader(bag)
        reader.open()
    except ReaderError as exc:
        raise ParameterError('BAG', f'{bag} is not a bag rosbags can read: {exc}') from None
    try:
        wanted = [t.strip() for t in args.topics.split(',') if t.strip()] if args.topics \
            else None
        conns = [c for c in reader.connections if wanted is None or c.topic in wanted]
        missing = sorted(set(wanted or ()) - {c.topic for c in reader.connections})
        if missing:
            raise ParameterError('--topics', f'not in the bag: {", ".join(missing)}; it has '
                                 f'{", ".join(sorted({c.topic for c in reader.connections}))}')
        for c in conns:
            try:
                message_class(c.msgtype)
            except ValueError as exc:
                raise ParameterError('BAG', f'{c.topic}: {exc}') from None
        counts: dict[str, int] = {}

        def spin(executor, node) -> None:
            play(executor, node, reader, conns, rate=args.rate, clock_hz=args.clock,
                 start_offset_s=args.start_offset, delay_s=args.delay, loop=args.loop,
                 counts=counts, wait_for_subscribers=args.wait_for_subscribers)

        code = run_node('gear-vib play', lambda: rclpy.create_node('gear_vib_play'),
                        ['gear-vib', *args.ros_args], spin)
    finally:
        reader.close()
    if not args.quiet:
        done = ', '.join(f'{t} {n}' for t, n in counts.items()) or 'no message'
        print(f'gear-vib play: published {done}', file=sys.stderr)
    return code
