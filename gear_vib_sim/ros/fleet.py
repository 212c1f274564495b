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
A packed fleet process: the simulators and monitors of several gearboxes in one process.

    python -m gear_vib_sim.ros.fleet FLEET.yaml --part 0/2     # process 0 of 2
    gear-vib fleet FLEET.yaml                                  # starts every part

Each gearbox of the share (:func:`gear_vib_sim.ros.fleet_config.part_of`) gets the same
two nodes as ``gear-vib simulator`` and ``gear-vib monitor`` started in its namespace
(:class:`.SimulatorNode`, :class:`.MonitorNode`): the same topics, parameters,
services and ``/diagnostics``.  What is shared in the process:

* one rclpy context (one DDS participant) and one executor for every node, served every
  ``SERVE_PERIOD_S`` (timers, parameter services), as a single monitor is;
* one thread that publishes every simulator's due messages (each simulator's own
  timer is off), computes their messages ahead one message per simulator at a time
  (each simulator's own producer thread is off), and takes each monitor's queued input
  when that monitor's next update is due (:func:`.monitor_node.spin_batched`'s rule, per
  monitor), publishing what falls due between two of these steps.  One thread, not a
  producer thread beside it: two busy Python threads hand the GIL to each other at every
  numpy call that releases it and wait up to the switch interval (5 ms) for it back, so
  the streams went out late with a core idle (docs/fleet.md);
* one build worker process for every simulator's model changes (:class:`.BuildWorker`),
  not one per node.

The streams of the process start together (sample 0 of each is due at the same instant),
so one wake-up publishes a message of every simulator; with ``--start-together DIR`` the
streams of every part start together too, once all parts have built their nodes
(:class:`StartBarrier`).  SIGINT or SIGTERM stop every node of the process; the build
worker dies with it.
"""
from __future__ import annotations

import argparse
import os
from pathlib import Path
import signal
import sys
import threading
import time
from typing import Any, Sequence

from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter

from .build_worker import BuildWorker
from .fleet_config import FleetError, Gearbox, load_fleet, parse_part
from .monitor_node import (ARRIVAL_SLACK_S, MonitorNode, serve, SERVE_PERIOD_S,
                           WAKE_PERIOD_S)
from .node_main import _interrupt, run_ros
from .process import exit_within, freeze_startup_objects, keep_freed_memory, pin_blas_threads
from .simulator_node import SHUTDOWN_LIMIT_S, SimulatorNode
from ..physics.params import ParameterError
from ..signal_processing.realtime import arrival_delay_s

__all__ = ['FleetProcess', 'main', 'parameters_of']

MIN_TICK_S = 0.002        # shortest fallback period of the loop (no message computed yet)
MIN_SLEEP_S = 0.0005      # the loop sleeps at least this long between two passes
START_WAIT_S = 300.0      # a part waits this long at most for the others (StartBarrier)


def parameters_of(values: dict[str, Any]) -> list[Parameter]:
    """Return rclpy Parameters (start-up overrides) of checked ``{name: value}``."""
    return [Parameter(name, value=value) for name, value in values.items()]


class FleetProcess:
    """The nodes of several gearboxes in one process (see the module docstring)."""

    def __init__(self) -> None:
        self.workers: BuildWorker | None = None     # started with the first simulator
        self.simulators: list[SimulatorNode] = []
        self.monitors: list[MonitorNode] = []
        self.executor = SingleThreadedExecutor()
        self._stop = threading.Event()
        self.spinning = False            # the loop of spin() runs (it checks the stop)
        self.wakeups = 0                 # passes of the loop
        self._spin_start: float | None = None

    def add(self, gearboxes: Sequence[Gearbox], nodes: str = 'both') -> None:
        """
        Create the nodes of each gearbox (a simulator builds its model now).

        ``nodes``: ``both``, or only the ``simulators`` or the ``monitors`` (the other
        half runs elsewhere, on another host).
        """
        for gb in gearboxes:
            try:
                if nodes in ('both', 'simulators'):
                    if self.workers is None:
                        self.workers = BuildWorker()
                    sim = SimulatorNode(build_workers=self.workers, driven=True,
                                        namespace=gb.namespace, use_global_arguments=False,
                                        parameter_overrides=parameters_of(gb.simulator))
                    self.simulators.append(sim)
                    self.executor.add_node(sim)
                if nodes in ('both', 'monitors'):
                    mon = MonitorNode(namespace=gb.namespace, use_global_arguments=False,
                                      parameter_overrides=parameters_of(gb.monitor))
                    self.monitors.append(mon)
                    self.executor.add_node(mon)
            except ParameterError as err:
                raise FleetError(gb.name, err.name, err.reason) from None

    # -- threads --------------------------------------------------------------------------
    def _tick_s(self) -> float:
        return max(min((s._tick_period() for s in self.simulators), default=WAKE_PERIOD_S),
                   MIN_TICK_S)

    def _produce_round(self) -> bool:
        """Compute one message of every simulator that wants one; True if any wants more."""
        more = False
        for sim in self.simulators:
            try:
                more = sim.produce(most=1) or more
            except Exception as err:  # noqa: BLE001 - keep the other streams going
                sim.get_logger().error(f'producing samples failed: {err!r}')
        return more

    def _produce(self, due: float, tick_s: float) -> float:
        """
        Compute what every simulator wants ahead, one round at a time.

        Publishes what falls due between two rounds; returns when the next message is due.
        """
        while self._produce_round() and not self._stop.is_set():
            now = time.monotonic()
            if due <= now:
                due = self._publish_due(now, tick_s)
        return due

    def _monitor_delay(self, mon: MonitorNode) -> float:
        """Return the seconds until ``mon``'s next update is due (spin_batched's rule)."""
        ahead = mon.monitor.engine.stream_time_to_update()
        delay = None if ahead is None else arrival_delay_s(
            ahead, mon.message_period_s(), mon.input_age_s(), ARRIVAL_SLACK_S)
        if delay is None or delay > 2.0 * WAKE_PERIOD_S:
            delay = WAKE_PERIOD_S
        return delay

    def spin(self) -> None:
        """Start every stream now and run until the context shuts down."""
        for sim in self.simulators:
            sim.start_clock()
        for sim in self.simulators:
            sim.produce()
        tick_s = self._tick_s()
        produce_s = min((s._produce_period() for s in self.simulators), default=WAKE_PERIOD_S)
        now = time.monotonic()
        next_serve = next_produce = now
        wake = [now] * len(self.monitors)
        context = self.executor.context
        self._spin_start = now
        self.spinning = True
        while context.ok() and not self._stop.is_set():
            self.wakeups += 1
            now = time.monotonic()
            if now >= next_serve:
                serve(self.executor, most=8 * len(self.monitors) + 64,
                      between=lambda: self._publish_due(time.monotonic(), tick_s))
                next_serve = max(next_serve + SERVE_PERIOD_S, now)
                now = time.monotonic()
            due = self._publish_due(now, tick_s)
            if now >= next_produce:
                due = self._produce(due, tick_s)
                next_produce = max(next_produce + produce_s, now)
            for i, mon in enumerate(self.monitors):
                if wake[i] <= now:
                    mon.drain()
                    now = time.monotonic()
                    wake[i] = now + self._monitor_delay(mon)
                    if due <= now:        # a monitor's update delays no message long
                        due = self._publish_due(now, tick_s)
            until = min(due, min(wake, default=due), next_serve, next_produce)
            time.sleep(max(until - time.monotonic(), MIN_SLEEP_S))

    def stop(self) -> None:
        """Make :meth:`spin` return at its loop's next pass (safe in a signal handler)."""
        self._stop.set()

    def _publish_due(self, now: float, tick_s: float) -> float:
        """Publish every simulator's due messages; return when the next one falls due."""
        nxt = None
        for sim in self.simulators:
            due = sim.next_due()
            if due is not None and due <= now:
                sim.publish_due()
                due = sim.next_due()
                if due is not None and due <= now:   # held back for a reliable reader
                    due = now + tick_s
            if due is not None and (nxt is None or due < nxt):
                nxt = due
        return now + tick_s if nxt is None else nxt     # nothing computed yet: look again

    def destroy(self) -> None:
        """
        Stop the producer and the build worker, then destroy every node.

        The worker goes first: a build in progress is of no use any more, and each
        simulator's shutdown ends its process 1.5 s after it began (its safety net), so
        the nodes' part must be short.
        """
        start = time.monotonic()
        exit_within(SHUTDOWN_LIMIT_S, 'fleet')   # the safety net of a stuck join
        self._stop.set()
        for sim in self.simulators:
            sim._stopping = True
        if self.workers is not None:
            self.workers.close()
        for node in [*self.monitors, *self.simulators]:
            try:
                node.destroy_node()
            except Exception as err:  # noqa: BLE001 - destroy the others all the same
                print(f'fleet: destroying {node.get_fully_qualified_name()}: {err!r}',
                      file=sys.stderr)
        ran = start - self._spin_start if self._spin_start is not None else 0.0
        rate = f'; {self.wakeups / ran:.0f} wake-ups a second' if ran > 0 else ''
        print(f'fleet: {len(self.simulators)} simulators and {len(self.monitors)} monitors '
              f'stopped in {time.monotonic() - start:.2f} s{rate}', file=sys.stderr,
              flush=True)


class StartBarrier:
    """
    Part ``index`` of ``count`` processes waits for the others before its streams start.

    Each process builds its nodes (a model build is CPU work of seconds), then marks
    itself ready in the shared directory and waits until every part has: so no process
    publishes while another still builds beside it, and every stream of the fleet starts
    at the same instant.  A part that never comes (it failed) is waited for ``wait_s``
    at most (``START_WAIT_S``).
    """

    def __init__(self, directory: str | os.PathLike, index: int, count: int,
                 wait_s: float = START_WAIT_S) -> None:
        self.directory, self.index, self.count = Path(directory), index, count
        self.wait_s = float(wait_s)

    def wait(self, stop: threading.Event) -> bool:
        """Mark this part ready and wait for the others; False if some never came."""
        self.directory.mkdir(parents=True, exist_ok=True)
        (self.directory / f'ready.{self.index}').touch()
        end = time.monotonic() + self.wait_s
        while not stop.is_set():
            if all((self.directory / f'ready.{i}').exists() for i in range(self.count)):
                return True
            if time.monotonic() > end:
                return False
            time.sleep(0.02)
        return True


def run(gearboxes: Sequence[Gearbox], args: list[str] | None = None,
        nodes: str = 'both', barrier: StartBarrier | None = None) -> int:
    """Run ``gearboxes`` in this process until SIGINT/SIGTERM; return the exit code."""
    fleet: FleetProcess | None = None

    def on_signal(signum: int, frame: object) -> None:
        # while the loop runs, it ends at its next pass: an exception raised here could
        # land inside a call into rclpy's C++ (pybind11 turns it into a RuntimeError)
        if fleet is not None and fleet.spinning:
            signal.signal(signal.SIGINT, signal.SIG_IGN)
            signal.signal(signal.SIGTERM, signal.SIG_IGN)
            fleet.stop()
        else:
            _interrupt(signum, frame)

    def body() -> None:
        nonlocal fleet
        fleet = FleetProcess()
        fleet.add(gearboxes, nodes)
        freeze_startup_objects()
        if barrier is not None and not barrier.wait(fleet._stop):
            print(f'fleet: part {barrier.index}/{barrier.count}: not every part was ready '
                  f'after {barrier.wait_s:g} s; starting anyway', file=sys.stderr, flush=True)
        fleet.spin()

    def cleanup() -> None:
        if fleet is not None:
            fleet.destroy()
    return run_ros('fleet', body, cleanup, args, on_signal)


def main(argv: list[str] | None = None) -> int:
    """Entry point: ``python -m gear_vib_sim.ros.fleet FLEET.yaml [--part I/K]``."""
    parser = argparse.ArgumentParser(prog='gear_vib_sim.ros.fleet',
                                     description='Run a share of a fleet in this process.')
    parser.add_argument('fleet', metavar='FLEET.yaml')
    parser.add_argument('--part', default='0/1', metavar='I/K',
                        help='run gearboxes I, I+K, I+2K, ... (default 0/1: all)')
    parser.add_argument('--start-together', metavar='DIR', default=None,
                        help='start the streams only when every part of --part I/K given '
                             'the same (shared, empty) directory has built its nodes, at '
                             f'most {START_WAIT_S:g} s (gear-vib fleet and the launch '
                             'file pass one)')
    parser.add_argument('--nodes', choices=('both', 'simulators', 'monitors'),
                        default='both', help='run both nodes of each gearbox (default), or '
                                             'only one kind (the other runs on another host)')
    argv = list(sys.argv[1:] if argv is None else argv)
    ros_args = []
    if '--ros-args' in argv:
        at = argv.index('--ros-args')
        argv, ros_args = argv[:at], argv[at:]
    args = parser.parse_args(argv)
    try:
        index, count = parse_part(args.part)
        fleet = load_fleet(args.fleet, buildable=False)
    except (OSError, ValueError) as exc:
        print(f'fleet: {exc}', file=sys.stderr)
        return 2
    share = fleet.part(index, count)
    if not share:
        print(f'fleet: part {index}/{count} has no gearbox', file=sys.stderr)
        return 0
    pin_blas_threads()
    keep_freed_memory()
    barrier = (None if args.start_together is None
               else StartBarrier(args.start_together, index, count))
    return run(share, ['fleet', *ros_args], args.nodes, barrier)


if __name__ == '__main__':
    sys.exit(main())
