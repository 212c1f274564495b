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
The common ``main()`` of the nodes: init, spin, and a clean exit.

Exit code 0 on Ctrl-C (SIGINT), SIGTERM or an external shutdown, 2 with a one-line reason
on an invalid start-up parameter (ours or rclpy's), no traceback in either case.

rclpy's own signal handlers are not installed: they shut the context down as soon as the
signal arrives, so everything the node logs while it stops (the simulator's timing line,
the monitor's last transitions) would fail to reach ``/rosout``.  Here SIGINT and SIGTERM
raise ``KeyboardInterrupt`` in the spinning thread instead; the node is destroyed while
its context is still up, then the context is shut down.  A second signal during that
short shutdown is ignored.
"""
from __future__ import annotations

import signal
import sys
from typing import Callable

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from .process import freeze_startup_objects
from ..physics.params import ParameterError

__all__ = ['run_node']


def _interrupt(signum: int, frame: object) -> None:
    # stop listening: one signal is enough to stop, a second one must not cut the shutdown
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    raise KeyboardInterrupt(signal.Signals(signum).name)


def run_ros(label: str, body: Callable[[], None], cleanup: Callable[[], None],
            args: list[str] | None = None,
            on_signal: Callable[[int, object], None] = _interrupt) -> int:
    """
    Run ``body`` in an rclpy process until it returns or SIGINT/SIGTERM; the exit code.

    rclpy without its signal handlers (``on_signal`` instead; by default it raises
    KeyboardInterrupt once and ignores further signals); a ParameterError or rclpy's
    invalid start-up parameter ends it with code 2 and one line naming the parameter.
    ``cleanup`` runs in any case, with the signals ignored, before rclpy shuts down.
    """
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    code = 0
    try:
        body()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ParameterError as err:
        print(f'{label}: invalid parameter {err.name}: {err.reason}', file=sys.stderr)
        code = 2
    except Exception as err:  # noqa: BLE001 - an invalid start-up parameter from rclpy
        if type(err).__name__.startswith(('InvalidParameter', 'ParameterImmutable')):
            print(f'{label}: {err}', file=sys.stderr)
            code = 2
        else:
            raise
    finally:
        for s in previous:
            signal.signal(s, signal.SIG_IGN)
        try:
            cleanup()
        finally:
            rclpy.try_shutdown()
            for s, handler in previous.items():
                signal.signal(s, handler)
    return code


def run_node(label: str, make_node: Callable[[], Node], args: list[str] | None = None,
             spin: Callable[[SingleThreadedExecutor, Node], None] | None = None) -> int:
    """Create the node with ``make_node`` and spin it (``spin(executor, node)`` if given)."""
    made: list[Node] = []

    def body() -> None:
        made.append(make_node())
        executor = SingleThreadedExecutor()
        executor.add_node(made[0])
        frozen = freeze_startup_objects()
        made[0].get_logger().debug(f'{frozen} start-up objects left out of the cyclic '
                                   'garbage collector (gc.freeze)')
        if spin is None:
            executor.spin()
        else:
            spin(executor, made[0])

    def cleanup() -> None:
        if made:
            made[0].destroy_node()
    return run_ros(label, body, cleanup, args)
