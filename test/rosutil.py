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
Test helpers for real ROS 2.

Node processes, a probe node with its own context, and the set-parameters service as
``ros2 param set`` calls it.  Deadlines, never fixed sleeps.
"""
from __future__ import annotations

import os
from pathlib import Path
import signal
import subprocess
import sys
import tempfile
import time
from typing import Callable

from gear_vib_sim.signal_processing.stream import decode
import numpy as np
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import GetParameters, SetParameters, SetParametersAtomically
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, qos_profile_sensor_data, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray

ROOT = Path(__file__).resolve().parents[1]
ROSOUT_FAILURE = 'Failed to publish log message to rosout'
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


def node_env(extra: dict | None = None) -> dict:
    env = dict(os.environ)
    env['PYTHONPATH'] = str(ROOT) + os.pathsep + env.get('PYTHONPATH', '')
    env['PYTHONUNBUFFERED'] = '1'
    env.update(extra or {})
    return env


class NodeProcess:
    """
    A node started as a user starts it, in its own process.

    Its stdout and stderr go to files, not pipes: a node that logs more than a pipe holds
    (64 KiB) while the test is busy would block in a write and stall.
    """

    def __init__(self, module: str, *ros_args: str, cmd: list[str] | None = None,
                 env: dict | None = None, data_limit_bytes: int | None = None):
        argv = cmd or [sys.executable, '-m', f'gear_vib_sim.ros.{module}']

        def limit():                  # a memory cap for the node and what it starts
            import resource
            resource.setrlimit(resource.RLIMIT_DATA, (data_limit_bytes, data_limit_bytes))
        self._out = tempfile.TemporaryFile('w+', encoding='utf-8', errors='replace')
        self._err = tempfile.TemporaryFile('w+', encoding='utf-8', errors='replace')
        self.proc = subprocess.Popen(argv + (['--ros-args', *ros_args] if ros_args else []),
                                     stdout=self._out, stderr=self._err,
                                     text=True, env=node_env(env), cwd=ROOT,
                                     preexec_fn=limit if data_limit_bytes else None)

    @staticmethod
    def _read(f) -> str:
        f.seek(0)
        return f.read()

    def out(self) -> str:
        """Return what the node wrote to stdout so far."""
        return self._read(self._out)

    def err(self) -> str:
        """Return what the node wrote to stderr so far."""
        return self._read(self._err)

    def descendants(self) -> list[int]:
        """Return the pids of the processes this node started (and theirs), from /proc."""
        return descendants(self.proc.pid)

    def stop(self, sig=signal.SIGINT, timeout=10.0) -> tuple[int, str, str]:
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
        try:
            self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
            raise AssertionError(f'node did not stop within {timeout} s: {self.err()[-2000:]}')
        out, err = self.out(), self.err()
        # whatever a node logs while it stops must still reach /rosout (its context is up)
        assert ROSOUT_FAILURE not in err, err[-2000:]
        return self.proc.returncode, out, err

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        if self.proc.poll() is None:
            self.stop()


def _ppids() -> dict[int, tuple[int, str]]:
    """Return {pid: (parent pid, state)} of every process, from /proc."""
    out = {}
    for d in Path('/proc').iterdir():
        if d.name.isdigit():
            try:
                stat = (d / 'stat').read_text()
            except OSError:
                continue
            fields = stat.rsplit(')', 1)[1].split()
            out[int(d.name)] = (int(fields[1]), fields[0])
    return out


def descendants(pid: int) -> list[int]:
    """Return the pids of the live descendants of ``pid``."""
    table = _ppids()
    found, frontier = [], [pid]
    while frontier:
        p = frontier.pop()
        kids = [c for c, (pp, st) in table.items() if pp == p and st != 'Z']
        found += kids
        frontier += kids
    return found


def alive(pid: int) -> bool:
    """Return True if ``pid`` is a process that is not a zombie."""
    try:
        stat = Path(f'/proc/{pid}/stat').read_text()
    except OSError:
        return False
    return stat.rsplit(')', 1)[1].split()[0] != 'Z'


def tree_rss_bytes(pid: int) -> int:
    """Return the resident memory of ``pid`` and its descendants (bytes)."""
    total = 0
    for p in [pid, *descendants(pid)]:
        try:
            for line in Path(f'/proc/{p}/status').read_text().splitlines():
                if line.startswith('VmRSS:'):
                    total += int(line.split()[1]) * 1024
        except OSError:
            pass
    return total


def block_of(msg: Float64MultiArray):
    dims = msg.layout.dim
    return decode([d.label for d in dims], [d.size for d in dims], [d.stride for d in dims],
                  msg.layout.data_offset, msg.data)


class Probe:
    """A node in its own context that records messages and calls services."""

    def __init__(self, name: str = 'probe'):
        self.context = Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.messages: dict[str, list] = {}
        self.stamps: dict[str, list] = {}

    def listen(self, topic: str, qos=qos_profile_sensor_data, msg_type=Float64MultiArray):
        self.messages[topic] = []
        self.stamps[topic] = []

        def cb(msg, topic=topic):
            self.messages[topic].append(msg)
            self.stamps[topic].append(time.monotonic())
        self.node.create_subscription(msg_type, topic, cb, qos)
        return self.messages[topic]

    def spin_until(self, cond: Callable[[], bool], timeout: float) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if cond():
                return True
            self.executor.spin_once(timeout_sec=0.02)
        return cond()

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.02)

    def call(self, srv_type, name: str, request, timeout: float = 10.0):
        client = self.node.create_client(srv_type, name)
        assert client.wait_for_service(timeout_sec=timeout), f'no service {name}'
        future = client.call_async(request)
        assert self.spin_until(future.done, timeout), f'{name} did not answer'
        self.node.destroy_client(client)
        return future.result()

    def set_parameters(self, node_name: str, **values):
        """As `ros2 param set` does: one SetParameters call; returns the results."""
        req = SetParameters.Request()
        req.parameters = [ParameterMsg(name=k, value=to_value(v)) for k, v in values.items()]
        return self.call(SetParameters, f'{node_name}/set_parameters', req).results

    def set_parameters_atomically(self, node_name: str, **values):
        """As one atomic SetParametersAtomically call: all or none; returns the result."""
        req = SetParametersAtomically.Request()
        req.parameters = [ParameterMsg(name=k, value=to_value(v)) for k, v in values.items()]
        return self.call(SetParametersAtomically, f'{node_name}/set_parameters_atomically',
                         req).result

    def get_parameters(self, node_name: str, *names):
        req = GetParameters.Request()
        req.names = list(names)
        values = self.call(GetParameters, f'{node_name}/get_parameters', req).values
        return [from_value(v) for v in values]

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def doubles(*xs: float) -> ParameterValue:
    """Return a double-array parameter value (also the empty one, which a list cannot tell)."""
    return ParameterValue(type=ParameterType.PARAMETER_DOUBLE_ARRAY,
                          double_array_value=[float(x) for x in xs])


def to_value(v) -> ParameterValue:
    if isinstance(v, ParameterValue):
        return v
    if isinstance(v, bool):
        return ParameterValue(type=ParameterType.PARAMETER_BOOL, bool_value=v)
    if isinstance(v, int):
        return ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=v)
    if isinstance(v, float):
        return ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=v)
    if isinstance(v, str):
        return ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=v)
    if isinstance(v, list) and v and all(isinstance(x, float) for x in v):
        return ParameterValue(type=ParameterType.PARAMETER_DOUBLE_ARRAY, double_array_value=v)
    if isinstance(v, list) and v and all(isinstance(x, bool) for x in v):
        return ParameterValue(type=ParameterType.PARAMETER_BOOL_ARRAY, bool_array_value=v)
    if isinstance(v, list) and v and all(isinstance(x, int) for x in v):
        return ParameterValue(type=ParameterType.PARAMETER_INTEGER_ARRAY, integer_array_value=v)
    if isinstance(v, list):
        return ParameterValue(type=ParameterType.PARAMETER_STRING_ARRAY, string_array_value=v)
    raise TypeError(v)


def from_value(v: ParameterValue):
    return {ParameterType.PARAMETER_BOOL: lambda: v.bool_value,
            ParameterType.PARAMETER_INTEGER: lambda: v.integer_value,
            ParameterType.PARAMETER_DOUBLE: lambda: v.double_value,
            ParameterType.PARAMETER_STRING: lambda: v.string_value,
            ParameterType.PARAMETER_STRING_ARRAY: lambda: list(v.string_array_value),
            ParameterType.PARAMETER_DOUBLE_ARRAY: lambda: list(v.double_array_value),
            ParameterType.PARAMETER_INTEGER_ARRAY: lambda: list(v.integer_array_value),
            }.get(v.type, lambda: None)()


def stitch(messages) -> tuple[tuple[str, ...], np.ndarray]:
    """Labels and all rows of a list of vibration messages (labels must agree)."""
    blocks = [block_of(m) for m in messages]
    labels = blocks[0].labels
    assert all(b.labels == labels for b in blocks)
    return labels, np.vstack([b.data for b in blocks])
