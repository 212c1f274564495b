"""The common ``main()`` of the nodes: init, spin, and a clean exit.

Exit code 0 on Ctrl-C (SIGINT) or an external shutdown, 2 with a one-line reason on an
invalid start-up parameter (ours or rclpy's), no traceback in either case.
"""
from __future__ import annotations

import sys
from typing import Callable

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node

from .params import ParameterError

__all__ = ['run_node']


def run_node(label: str, make_node: Callable[[], Node], args: list[str] | None = None,
             spin: Callable[[SingleThreadedExecutor, Node], None] | None = None) -> int:
    """Create the node with ``make_node`` and spin it (``spin(executor, node)`` if given)."""
    rclpy.init(args=args)
    node = None
    code = 0
    try:
        node = make_node()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        if spin is None:
            executor.spin()
        else:
            spin(executor, node)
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
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code
