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
A client of a running simulator and monitor: their outputs as plain Python values.

The ROS side of ``gear-vib demo`` (:mod:`gear_vib_sim.apps.demo` is a pure front-end).
"""
from __future__ import annotations

import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from std_msgs.msg import Float64MultiArray

from ..signal_processing import stream as layout

__all__ = ['MonitorView']

RELIABLE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)


def _row(msg: Float64MultiArray, strip_units: bool) -> dict[str, float]:
    labels = msg.layout.dim[1].label.split(',') if len(msg.layout.dim) == 2 else []
    if strip_units:
        labels = [layout.split_label(lbl)[0] for lbl in labels]
    return dict(zip(labels, (float(v) for v in msg.data)))


def _level(level: Any) -> int:
    return level[0] if isinstance(level, (bytes, bytearray)) else int(level)


LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


def private_node(name: str, namespace: str | None = None) -> tuple[Context, Any, Any]:
    """
    Return (context, node, executor): a node in a context of its own.

    Its own rclpy context (no signal handlers), so a viewer inside an application never
    touches the application's own ROS state.
    """
    context = Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node(name, namespace=namespace, context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    return context, node, executor


class MonitorView:
    """
    A client of a running simulator and monitor: their outputs as plain Python values.

    The ROS side of ``gear-vib demo`` (:mod:`gear_vib_sim.apps.demo` is a pure front-end).
    Subscribes in ``namespace`` to ``fault_state`` (full labels: ``crack_length_m``, ...),
    ``indicators/all`` (names without unit suffix: ``fm4``, ``residual_rms``, ...) and
    ``alarm``, and to ``/diagnostics`` (the statuses of ``<namespace>/monitor``), and calls
    ``on_fault(dict)``, ``on_frame(dict)``, ``on_alarm(check, level, message)`` and
    ``on_diagnostics([(check, level, message, {key: value})])``; levels are ints 0..3.
    Creates its own context with rclpy's signal handlers off (the caller handles SIGINT).
    """

    def __init__(self, namespace: str, on_fault, on_frame, on_alarm, on_diagnostics):
        self.ns = '/' + namespace.strip('/')
        self._prefix = f'{self.ns}/monitor: '
        self.context, self.node, self.executor = private_node('demo_view', self.ns)
        latched = LATCHED
        deep = QoSProfile(depth=200, reliability=ReliabilityPolicy.RELIABLE)
        n = self.node
        n.create_subscription(Float64MultiArray, 'fault_state',
                              lambda m: on_fault(_row(m, False)), latched)
        n.create_subscription(Float64MultiArray, 'indicators/all',
                              lambda m: on_frame(_row(m, True)), deep)

        def alarm(m: DiagnosticStatus) -> None:
            if m.name.startswith(self._prefix):
                on_alarm(m.name[len(self._prefix):], _level(m.level), m.message)

        def diagnostics(m: DiagnosticArray) -> None:
            out = [(st.name[len(self._prefix):], _level(st.level), st.message,
                    {kv.key: kv.value for kv in st.values})
                   for st in m.status if st.name.startswith(self._prefix)]
            if out:
                on_diagnostics(out)
        n.create_subscription(DiagnosticStatus, 'alarm', alarm, deep)
        n.create_subscription(DiagnosticArray, '/diagnostics', diagnostics, RELIABLE)

    def spin_once(self, timeout_s: float) -> None:
        self.executor.spin_once(timeout_sec=timeout_s)

    def set_parameters(self, node_name: str, values: dict[str, float],
                       timeout_s: float = 5.0) -> str:
        """
        Set DOUBLE parameters of ``<namespace>/<node_name>`` in one SetParameters call.

        Set DOUBLE parameters of ``<namespace>/<node_name>`` in one SetParameters call
        (as ``ros2 param set`` does); returns '' on success, else the reason.
        """
        client = self.node.create_client(SetParameters,
                                         f'{self.ns}/{node_name}/set_parameters')
        try:
            if not client.wait_for_service(timeout_sec=timeout_s):
                return f'no {self.ns}/{node_name}/set_parameters service'
            req = SetParameters.Request()
            req.parameters = [Parameter(name=k, value=ParameterValue(
                type=ParameterType.PARAMETER_DOUBLE, double_value=float(v)))
                for k, v in values.items()]
            future = client.call_async(req)
            end = time.monotonic() + timeout_s
            while not future.done() and time.monotonic() < end:
                self.executor.spin_once(timeout_sec=0.05)
            if not future.done():
                return 'set_parameters did not answer'
            bad = [r.reason for r in future.result().results if not r.successful]
            return '; '.join(bad)
        finally:
            self.node.destroy_client(client)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
