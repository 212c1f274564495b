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
A client of a running fleet: every gearbox's outputs as plain Python values.

The ROS side of ``gear-vib fleet --watch`` (:mod:`gear_vib_sim.apps.fleet` is the
front-end), as :mod:`.view` is for one gearbox: one node in its own context subscribes to
each gearbox's ``fault_state`` and ``indicators/all``, and once to ``/diagnostics``.
"""
from __future__ import annotations

from typing import Callable, Iterable

from diagnostic_msgs.msg import DiagnosticArray
import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray

from .view import _level, _row, LATCHED, private_node, RELIABLE

__all__ = ['FleetView']


class FleetView:
    """
    Subscribes to the outputs of the gearboxes in ``namespaces``.

    Calls ``on_fault(namespace, dict)`` (fault_state, full labels),
    ``on_frame(namespace, dict)`` (indicators/all, names without unit suffix) and
    ``on_diagnostics(namespace, [(check, level, message, {key: value})])`` for the
    statuses of ``<namespace>/monitor``; levels are ints 0..3.  rclpy's signal handlers
    are off (the caller handles SIGINT).
    """

    def __init__(self, namespaces: Iterable[str], on_fault: Callable, on_frame: Callable,
                 on_diagnostics: Callable):
        self.namespaces = ['/' + ns.strip('/') for ns in namespaces]
        self.context, self.node, self.executor = private_node('fleet_watch')
        latched = LATCHED
        deep = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)
        n = self.node
        for ns in self.namespaces:
            n.create_subscription(Float64MultiArray, f'{ns}/fault_state',
                                  lambda m, ns=ns: on_fault(ns, _row(m, False)), latched)
            n.create_subscription(Float64MultiArray, f'{ns}/indicators/all',
                                  lambda m, ns=ns: on_frame(ns, _row(m, True)), deep)
        prefixes = [(f'{ns}/monitor: ', ns) for ns in self.namespaces]

        def diagnostics(m: DiagnosticArray) -> None:
            found: dict[str, list] = {}
            for st in m.status:
                for prefix, ns in prefixes:
                    if st.name.startswith(prefix):
                        found.setdefault(ns, []).append(
                            (st.name[len(prefix):], _level(st.level), st.message,
                             {kv.key: kv.value for kv in st.values}))
                        break
            for ns, statuses in found.items():
                on_diagnostics(ns, statuses)
        n.create_subscription(DiagnosticArray, '/diagnostics', diagnostics, RELIABLE)

    def spin_once(self, timeout_s: float) -> None:
        self.executor.spin_once(timeout_sec=timeout_s)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
