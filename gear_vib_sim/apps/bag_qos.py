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
QoS and message types between a live ROS 2 graph (rclpy) and a bag (rosbags).

rosbag2's rules, followed by ``gear-vib record`` and ``gear-vib play``
(``Rosbag2QoS`` in rosbag2_storage's qos.cpp, Jazzy):

* record: the subscription asks reliable only if every publisher of the topic offers
  reliable, transient-local only if every one offers transient-local
  (:func:`request_for_offers`); the publishers' own profiles go into ``metadata.yaml`` as
  ``offered_qos_profiles`` (:func:`to_bag_qos`);
* play: one publisher per topic with the recorded profile when all recorded offers agree
  on reliability, durability, deadline and liveliness, else the default (reliable,
  volatile); keep last 10 (:func:`offer_for_recorded`).

The QoS enum values of rclpy, of rmw and of rosbag2's version 8 metadata are the same
numbers (keep last 1, reliable 1, best effort 2, transient local 1, volatile 2).
"""
from __future__ import annotations

import importlib
from typing import Any, Sequence

__all__ = ['to_bag_qos', 'from_bag_qos', 'request_for_offers', 'offer_for_recorded',
           'message_class', 'PLAY_DEPTH']

PLAY_DEPTH = 10          # rosbag2's Rosbag2QoS: rmw_qos_profile_default's depth
_NS = 1_000_000_000


def _split(ns: int):
    from rosbags.interfaces import QosTime
    ns = int(ns)
    return QosTime(sec=ns // _NS, nsec=ns % _NS)


def to_bag_qos(profile: Any):
    """Return an rclpy ``QoSProfile`` (a publisher's offer) as a rosbags ``Qos``."""
    from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness,
                                    QosReliability)
    return Qos(history=QosHistory(int(profile.history)), depth=int(profile.depth),
               reliability=QosReliability(int(profile.reliability)),
               durability=QosDurability(int(profile.durability)),
               deadline=_split(profile.deadline.nanoseconds),
               lifespan=_split(profile.lifespan.nanoseconds),
               liveliness=QosLiveliness(int(profile.liveliness)),
               liveliness_lease_duration=_split(
                   profile.liveliness_lease_duration.nanoseconds),
               avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions))


def from_bag_qos(qos: Any, depth: int | None = None):
    """Return a rosbags ``Qos`` as an rclpy ``QoSProfile`` (``depth`` replaces its depth)."""
    from rclpy.duration import Duration
    from rclpy.qos import (DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile,
                           ReliabilityPolicy)

    def dur(t):
        return Duration(nanoseconds=t.sec * _NS + t.nsec)
    history = HistoryPolicy(int(qos.history.value))
    if history not in (HistoryPolicy.KEEP_LAST, HistoryPolicy.KEEP_ALL):
        history = HistoryPolicy.KEEP_LAST
    return QoSProfile(history=history, depth=int(depth if depth is not None else qos.depth),
                      reliability=ReliabilityPolicy(int(qos.reliability.value)),
                      durability=DurabilityPolicy(int(qos.durability.value)),
                      deadline=dur(qos.deadline), lifespan=dur(qos.lifespan),
                      liveliness=LivelinessPolicy(int(qos.liveliness.value)),
                      liveliness_lease_duration=dur(qos.liveliness_lease_duration),
                      avoid_ros_namespace_conventions=qos.avoid_ros_namespace_conventions)


def request_for_offers(offers: Sequence[Any], depth: int):
    """
    Return the subscription QoS that hears every offered profile (rclpy ``QoSProfile``).

    Reliable if all offers are reliable, transient local if all are: the rule of
    rosbag2's ``Rosbag2QoS::adapt_request_to_offers``.
    """
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    reliable = bool(offers) and all(o.reliability == ReliabilityPolicy.RELIABLE
                                    for o in offers)
    latched = bool(offers) and all(o.durability == DurabilityPolicy.TRANSIENT_LOCAL
                                   for o in offers)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=(ReliabilityPolicy.RELIABLE if reliable
                                   else ReliabilityPolicy.BEST_EFFORT),
                      durability=(DurabilityPolicy.TRANSIENT_LOCAL if latched
                                  else DurabilityPolicy.VOLATILE))


def offer_for_recorded(recorded: Sequence[Any]):
    """
    Return the publisher QoS of a replayed topic from its recorded offers (rosbags ``Qos``).

    The recorded profile with the history set to keep last ``PLAY_DEPTH`` when every
    recorded offer has the same reliability, durability, deadline, liveliness and lease
    duration, else rclpy's default: the rule of rosbag2's
    ``Rosbag2QoS::adapt_offer_to_recorded_offers``.
    """
    from rclpy.qos import QoSProfile

    def key(q):
        return (q.reliability, q.durability, q.deadline, q.liveliness,
                q.liveliness_lease_duration)
    if recorded and all(key(q) == key(recorded[0]) for q in recorded):
        profile = from_bag_qos(recorded[0], PLAY_DEPTH)
        from rclpy.qos import HistoryPolicy
        profile.history = HistoryPolicy.KEEP_LAST
        return profile
    return QoSProfile(depth=PLAY_DEPTH)


def message_class(msgtype: str):
    """
    Return the rclpy message class of ``pkg/msg/Name``.

    Raises ``ValueError`` naming the type when its package is not installed.
    """
    try:
        pkg, kind, name = msgtype.split('/')
        return getattr(importlib.import_module(f'{pkg}.{kind}'), name)
    except (ValueError, ImportError, AttributeError) as exc:
        raise ValueError(f'message type {msgtype!r} is not installed ({exc})') from None
