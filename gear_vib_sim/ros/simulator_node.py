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
The simulator node: real-time synthetic gear vibration on ROS 2.

    ros2 run gear_vib_sim simulator --ros-args --params-file config/gear_pair.yaml
    gear-vib simulator --ros-args -p crack_depth_m:=1e-3 -p crack_length_m:=0.012

Runs :class:`gear_vib_sim.physics.Simulator` against the wall clock and publishes

* ``vibration`` (std_msgs/Float64MultiArray): one block of ``publish_period_s`` per message,
  samples in rows, channels in columns (contract:
  :mod:`gear_vib_sim.signal_processing.stream`); sensor-data QoS, or reliable with
  ``reliable:=true``;
* ``fault_state`` (std_msgs/Float64MultiArray, one row, same layout): the ground truth
  (crack size, cracked tooth, speed, load) every ``fault_state_period_s`` and on every
  change; reliable, transient-local, so a late subscriber gets the current state.

Three places do the work: the timer (executor thread) publishes each computed message
when it falls due and nothing else; a producer thread computes the messages
``produce_ahead_s`` ahead and switches in prepared model changes between two of them; a
worker process builds the model of an accepted change (stiffness and propagators, 0.3-1 s)
so that it does not hold the interpreter lock.  Parameter changes are validated in the
on-set callback (rejected with a reason naming the parameter, nothing changes).  The
publisher's own lateness record is logged at shutdown (``timing: ...``).  No physics here:
this file only moves parameters in and messages out.
"""
from __future__ import annotations

import collections
from concurrent.futures import Future, ThreadPoolExecutor
import sys
import threading
import time
from typing import Any

import numpy as np
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile
from rclpy.qos import qos_profile_sensor_data, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray

from .build_worker import BuildWorker
from .cdr import float64_multiarray_cdr
from .messages import array_message
from .node_main import run_node
from .parameters import (changes_of, check_changes, coerce_types, declare_specs, ours,
                         result, unknown_overrides, validated)
from .process import exit_within
from ..physics.crack_growth import CrackGrowth
from ..physics.equations import CHANNEL_UNITS, CHANNELS
from ..physics.params import ALL_SPECS, ParameterError, SIMULATOR_SPECS, SPECS
from ..physics.propagation import UnstableModel
from ..physics.simulator import Simulator
from ..physics.stepping import warm_up
from ..physics.validation import check_buildable, check_channels, check_consistency
from ..signal_processing import stream as layout
from ..signal_processing.fault_state import FAULT_STATE_FIELDS, fault_state_row
from ..signal_processing.monitor_config import MONITOR_SPECS
from ..signal_processing.realtime import CostWindow, Lateness, Pacer

__all__ = ['SimulatorNode', 'main', 'FAULT_STATE_FIELDS']

ALWAYS = ('time_s', layout.SHAFT)
SHUTDOWN_LIMIT_S = 1.5          # SIGINT/SIGTERM end the node within 2 s
MAX_MESSAGES_PER_TICK = 25        # computed per producer wake-up (then a switch check)
MAX_AHEAD_MESSAGES = 50           # computed ahead at most, whatever produce_ahead_s says
ACK_LIMIT = MAX_AHEAD_MESSAGES - 5    # reliable: most messages a reader may not have acked
HELD_WARNING_S = 2.0              # reliable: warn when messages wait this long for a reader
# a stepped motion that costs more than SLOW_FACTOR CPU seconds per wall second of its
# stream, measured over SLOW_WINDOW_S CPU seconds, starts again from the quasi-static state
SLOW_FACTOR = 3.0
SLOW_WINDOW_S = 2.0


class SimulatorNode(Node):
    """Publishes simulated vibration paced to the wall clock (see module docstring)."""

    def __init__(self, build_workers: Any = None, driven: bool = False,
                 **kwargs: Any) -> None:
        """
        Declare the parameters, build the model and start publishing.

        ``kwargs`` go to rclpy's Node (``namespace``, ``parameter_overrides``, ...).  A
        process that runs several nodes (:mod:`.fleet`) passes one ``build_workers`` to
        all of them (a :class:`.BuildWorker`, that it closes itself) and, with ``driven``,
        calls :meth:`publish_due` and
        :meth:`produce` itself instead of the node's own timer and producer thread.
        """
        super().__init__('simulator', **kwargs)
        self._own_workers = build_workers is None
        self._ready = False
        model = declare_specs(self, SPECS.values())
        run = declare_specs(self, SIMULATOR_SPECS.values())
        self._values = {**model, **run}
        given = {k for k, v in self._values.items() if v != ALL_SPECS[k].default}
        check_consistency(self._values, given)
        self._channels = check_channels(run['channels'], CHANNELS)
        self._channels_out = list(self._channels)     # the channels of the model in effect
        check_buildable(self._values, given or None, len(self._channels) + len(ALWAYS))
        for warning in unknown_overrides(self, {*ALL_SPECS, *MONITOR_SPECS}):
            self.get_logger().warning(warning)
        self._sim = Simulator(model, channels=[*ALWAYS[1:], *self._channels],
                              build_memory_mb=run['build_memory_mb'],
                              build_time_s=run['build_time_s'])
        warm_up()        # the stepping kernels loaded now: a later switch does not stall
        self._model_values = dict(model)
        self._speed_rpm = self._sim.nominal_rpm      # at the published end of the stream
        self._ending_profile = False
        self._growth = CrackGrowth(run['crack_growth_rate_mps'],
                                   run['crack_depth_growth_rate_mps'])
        self._next_growth = run['crack_growth_step_s']

        qos = (QoSProfile(depth=MAX_AHEAD_MESSAGES, reliability=ReliabilityPolicy.RELIABLE,
                          history=HistoryPolicy.KEEP_LAST)
               if run['reliable'] else qos_profile_sensor_data)
        self._pub = self.create_publisher(Float64MultiArray, 'vibration', qos)
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self._fault_pub = self.create_publisher(Float64MultiArray, 'fault_state', latched)

        # prepare() waits in a thread; the build itself runs in a worker process so that it
        # does not hold the interpreter lock that publishing needs (spawned: no fork of a
        # process with DDS threads; it ignores SIGINT, the node shuts it down).
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix='prepare')
        self._stopping = False
        self._workers = BuildWorker() if build_workers is None else build_workers
        self._lock = threading.Lock()
        self._pending: dict[str, Any] = {}
        self._end_refused: list[float] | None = None
        self._last_applied: tuple[dict, dict] | None = None   # (changes, values before)
        self._diverged_model = None        # the last model whose stepped motion diverged
        # set-backs the producer thread asks for, carried out by the executor thread
        # (see _run_set_backs); no build starts while one waits
        self._set_backs: collections.deque = collections.deque()
        self._cost = CostWindow(SLOW_FACTOR, SLOW_WINDOW_S)   # of stepped messages
        self._rolling_back = False
        self._future: Future | None = None
        self._build_started = time.monotonic()     # the last build's submission
        self._build_cpu_s = 0.0                     # and its worker CPU time so far
        self._in_flight: dict[str, Any] = {}
        self._realign_of = None

        # the stream's time origin: sample n is at t0 + n / fs exactly (the stamp on
        # every message, signal_processing.stream.Stamp)
        self._t0_ns = self.get_clock().now().nanoseconds
        # messages are computed ahead by the producer thread into _ready (n_end, message,
        # fault values if the model changed at its first sample) and published when due
        self._ready_q: collections.deque = collections.deque()
        self._produced = 0                 # samples computed (producer thread)
        self._published = 0                # samples published (timer)
        self._fault_next: dict | None = None
        self._fault_values = dict(self._model_values)    # in effect at the published end
        self.messages_published = 0
        self._reliable = bool(run['reliable'])
        self._unacked = 0                  # published since the readers last acknowledged
        self._held_since: float | None = None
        self.lateness = Lateness()         # publish time minus due time, per message
        self.add_pre_set_parameters_callback(coerce_types(ALL_SPECS))
        self.add_on_set_parameters_callback(self._on_set)
        self.add_post_set_parameters_callback(self._post_set)
        self._timer = self.create_timer(self._tick_period(), self._tick,
                                        autostart=not driven)
        self._fault_timer = self.create_timer(run['fault_state_period_s'],
                                              self._publish_fault_state)
        self._ready = True
        # a driven node's owner starts its clock; this node's own clock starts at its first
        # timer tick (_tick), when the executor spins.  A clock started here would have run
        # 0.15-0.2 s by then (the executor's set-up, gc.freeze), and the first tick would
        # publish the 30-40 messages due meanwhile at once: a burst in which a best-effort
        # reader's transport drops messages
        self._pacer = Pacer(self._sim.sample_rate, run['real_time_factor'], time.monotonic())
        self._started = driven
        if driven:
            self._publish_fault_state()
        self._stop = threading.Event()
        self._producer = threading.Thread(target=self._produce_loop, name='produce',
                                          daemon=True)
        self.get_logger().info(
            f'publishing {len(self._channels) + len(ALWAYS)} channels at '
            f'{self._sim.sample_rate:g} Hz, {self._samples_per_message()} samples per message '
            f'on {self._pub.topic_name}')

    def start_clock(self) -> None:
        """
        Start the stream now (when driven: its owner's loop starts).

        Sample 0 is stamped now and due now, as a node's own start does at its first
        timer tick; a driven node computes nothing before.
        """
        self._t0_ns = self.get_clock().now().nanoseconds
        with self._lock:
            self._pacer = Pacer(self._sim.sample_rate, self._values['real_time_factor'],
                                time.monotonic())
        self._publish_fault_state()

    def publish_due(self) -> None:
        """Publish the computed messages that are due (the owner's call when driven)."""
        self._tick()

    def next_due(self) -> float | None:
        """Return when the next computed message falls due (``time.monotonic()``), or None."""
        try:
            n_end = self._ready_q[0][0]
        except IndexError:
            return None
        with self._lock:
            return self._pacer.due_at(n_end)

    def produce(self, most: int = MAX_MESSAGES_PER_TICK) -> bool:
        """
        Compute the messages due soon, at most ``most`` (the owner's call when driven).

        True if more are wanted now (see :meth:`_produce`).
        """
        return self._produce(most)

    # -- timing -------------------------------------------------------------------------
    def _stamp(self, first_index: int) -> layout.Stamp:
        """Return the exact time stamp of a block starting at sample ``first_index``."""
        return layout.Stamp(self._t0_ns, int(first_index), self._sim.sample_rate)

    def _samples_per_message(self) -> int:
        return max(1, round(self._values['publish_period_s'] * self._sim.sample_rate))

    def _message_wall_s(self) -> float:
        """
        Return the wall-clock duration of one message.

        The publish period at this real-time factor: a message later than this is a period
        late.
        """
        return self._values['publish_period_s'] / self._values['real_time_factor']

    def timing_summary(self) -> str:
        """
        Return one line: messages published and how late they went out.

        One line: messages published and how late they went out against their due
        time (logged at shutdown; the bench reads it).
        """
        lat, per = self.lateness, self._message_wall_s()
        return (f'timing: {lat.count} messages; publish lateness median '
                f'{lat.percentile(50) * 1e3:.2f} ms, p99 {lat.percentile(99) * 1e3:.2f} ms, '
                f'max {lat.max_s * 1e3:.2f} ms; later than one period ({per * 1e3:g} ms): '
                f'{lat.over_limit}')

    def _tick_period(self) -> float:
        """
        Return the wall-clock timer period.

        A quarter of a message's wall duration (a message goes out at most that late), between
        2 and 20 ms; each tick sends what is due.
        """
        period = self._values['publish_period_s'] / self._values['real_time_factor'] / 4
        return min(max(period, 0.002), 0.02)

    def _tick(self) -> None:
        """
        Timer (executor thread): set back what could not run, publish what is due.

        The first tick of a node that is not driven starts the stream: the clock, the
        first messages, the producer thread.
        """
        if not self._started:
            self._started = True
            self.start_clock()
            self._produce()
            self._producer.start()
        self._run_set_backs()
        with self._lock:
            due = self._pacer.due(time.monotonic())
        q = self._ready_q
        while q and q[0][0] <= due:
            if self._reliable and not self._may_publish():
                break
            n_end, msg, n, fault, rpm = q.popleft()
            self._pub.publish(msg)
            self._speed_rpm = rpm
            self.messages_published += 1
            self._unacked += 1
            self._published = n_end
            with self._lock:
                late = time.monotonic() - self._pacer.due_at(n_end)
            self.lateness.add(late, self._message_wall_s())
            if fault is not None:         # the change is in the signal from this message on
                self._fault_values = fault
                self._publish_fault_state(n_end - n)
            self._grow_crack()
        self._end_profile()

    def _may_publish(self) -> bool:
        """
        Tell whether the next message may go out (reliable QoS: no message is lost).

        The writer keeps the last MAX_AHEAD_MESSAGES messages for its readers; a reader
        further behind would lose the oldest.  So once ACK_LIMIT messages are not yet
        acknowledged by every reader, the next ones wait (in the queue, without blocking
        the executor) until they are: a reader that cannot keep up slows the stream down
        instead of losing messages.  The held messages go out late; their stamps do not
        change.  With no reader, nothing waits.
        """
        if self._unacked and self._pub.wait_for_all_acked(Duration(seconds=0)):
            self._unacked = 0
            self._held_since = None
        if self._unacked < ACK_LIMIT:
            return True
        now = time.monotonic()
        if self._held_since is None:
            self._held_since = now
        elif now - self._held_since > HELD_WARNING_S:
            self.get_logger().warning(
                f'vibration held back for {now - self._held_since:.1f} s: a reliable reader '
                'has not acknowledged the last messages', throttle_duration_sec=10.0)
        return False

    # -- the producer thread -----------------------------------------------------------------
    def _produce_period(self) -> float:
        """
        Return the producer wake-up period.

        A quarter of the time computed ahead (it never runs dry between two wake-ups), at least
        the timer's, at most 50 ms.
        """
        ahead = self._values['produce_ahead_s']
        return min(max(self._tick_period(), ahead / 4), 0.05)

    def _produce_loop(self) -> None:
        behind = False
        while not self._stop.wait(0.0 if behind else self._produce_period()):
            try:
                behind = self._produce()
            except Exception as err:  # noqa: BLE001 - keep publishing what can be
                self.get_logger().error(f'producing samples failed: {err!r}')
                behind = False

    def _produce(self, most: int = MAX_MESSAGES_PER_TICK) -> bool:
        """
        Compute the messages due within produce_ahead_s (at most MAX_AHEAD_MESSAGES ahead).

        Switch in a prepared model change between two of them.  True if it stopped at
        ``most`` messages with more due (then it runs again at once).
        """
        self._switch_if_prepared()
        self._submit()
        spm = self._samples_per_message()
        v = self._values
        with self._lock:
            now = time.monotonic()
            due = self._pacer.due(now)
            ahead = self._pacer.due(now + v['produce_ahead_s']) - due
        # at most MAX_AHEAD_MESSAGES ahead of what is due and of what went out (a reliable
        # reader may hold the stream back)
        target = min(due + min(ahead, MAX_AHEAD_MESSAGES * spm),
                     self._published + MAX_AHEAD_MESSAGES * spm)
        made = 0
        while self._produced + spm <= target and made < most:
            rpm = self._sim.nominal_rpm
            cpu = time.thread_time()
            try:
                block = self._sim.step(spm)
            except UnstableModel as err:     # the stepped motion left every physical bound
                self._diverged(err)
                return False
            self._watch_cost(time.thread_time() - cpu, spm)
            names = list(ALWAYS) + self._channels_out
            stamp = self._stamp(self._produced)
            labels, rows = layout.encode(block, CHANNEL_UNITS, names, stamp)
            fault, self._fault_next = self._fault_next, None
            self._produced += spm
            # serialised here (publish(bytes)): a Float64MultiArray of these rows would
            # cost rclpy more to convert than the rows cost to compute
            msg = float64_multiarray_cdr([(stamp.label(), spm, rows.size),
                                          (','.join(labels), len(labels), len(labels))], rows)
            self._ready_q.append((self._produced, msg, spm, fault, rpm))
            made += 1
            self._switch_if_prepared()
        return made >= most and self._produced + spm <= target

    # -- parameters ---------------------------------------------------------------------
    def _on_set(self, parameters) -> Any:
        """Validate only (rclpy has checked type, range and read_only already)."""
        if not self._ready:
            return result()

        def check() -> None:
            changes = check_changes(changes_of(ours(parameters, ALL_SPECS)))
            values = {**self._values, **changes}
            check_consistency(values, set(changes))
            if 'channels' in changes:
                check_channels(changes['channels'], CHANNELS)
            check_buildable(values, set(changes), len(values['channels']) + len(ALWAYS))
        return validated(check)

    def _post_set(self, parameters) -> None:
        if not self._ready:
            return
        changes = check_changes(changes_of(ours(parameters, ALL_SPECS)))
        if not changes:
            return
        self._values.update(changes)
        run = {k: v for k, v in changes.items() if k in SIMULATOR_SPECS}
        model = {k: v for k, v in changes.items() if k in SPECS}
        if 'channels' in run:        # a model of these channels, built like any change
            model['__channels__'] = list(run['channels'])
        if 'real_time_factor' in run:
            with self._lock:
                self._pacer.retime(run['real_time_factor'], time.monotonic(),
                                   self._published)
        if {'real_time_factor', 'publish_period_s'} & set(run):
            self._timer.timer_period_ns = int(self._tick_period() * 1e9)
        if 'fault_state_period_s' in run:
            self._fault_timer.timer_period_ns = int(run['fault_state_period_s'] * 1e9)
        if {'crack_growth_rate_mps', 'crack_depth_growth_rate_mps'} & set(run):
            self._growth = CrackGrowth(self._values['crack_growth_rate_mps'],
                                       self._values['crack_depth_growth_rate_mps'])
            # grow from now on (no catch-up of the time the growth was off)
            self._next_growth = self._published_s() + self._values['crack_growth_step_s']
        if {'build_memory_mb', 'build_time_s'} & set(run):
            self._sim.set_budget(self._values['build_memory_mb'], self._values['build_time_s'])
        if self._rolling_back:
            return                   # the values in use: nothing to build
        if model:  # prepared from the next tick on: changes set one by one coalesce
            with self._lock:
                self._pending.update(model)
            self._publish_fault_state()        # reports the change as being built

    def _submit(self) -> None:
        with self._lock:
            if self._future is not None or self._set_backs:
                return
            if self._pending:
                self._in_flight, self._pending = self._pending, {}
                changes = dict(self._in_flight)
                channels = changes.pop('__channels__', None)
                if channels is not None:
                    channels = [*ALWAYS[1:], *channels]
                self._build_started, self._build_cpu_s = time.monotonic(), 0.0
                self._future = self._pool.submit(self._sim.prepare, changes, self._remote,
                                                 channels)
            elif self._sim.needs_realign and self._sim.model is not self._realign_of:
                # after a speed change: rebuild the grid on the samples (same physics;
                # exact sample tables and cheap transients again), once per model
                self._realign_of = self._sim.model
                self._in_flight = {}
                self._build_started, self._build_cpu_s = time.monotonic(), 0.0
                self._future = self._pool.submit(self._sim.prepare_realign, self._remote)

    def _remote(self, fn, *args):
        """
        Run fn(*args) in the build worker (:class:`.BuildWorker`), never in this process.

        A build here would stall publishing.  A worker that died is replaced and the build
        tried once more (not while the node stops); a worker starved of the CPU is replaced
        by one at the node's priority.
        """
        out, cpu_s = self._workers.run(fn, *args, log=self.get_logger(),
                                       give_up=lambda: self._stopping)
        self._build_cpu_s += cpu_s
        return out

    def _watch_cost(self, cpu_s: float, samples: int) -> None:
        """
        Restart a stepped motion that runs far slower than real time.

        The cost estimate refuses the sets whose stepping would be too slow; a motion can
        still become far costlier than estimated (light gears that lose contact and strike
        again thousands of times a second, from the state a change carried over).  Over
        ``SLOW_WINDOW_S`` of this thread's CPU time, a motion that took more than
        ``SLOW_FACTOR`` times its messages' wall time starts again from the quasi-static
        state (the parameters stay), so the stream goes on instead of falling ever further
        behind.  CPU time, not wall time: a loaded machine triggers nothing.
        """
        if not self._sim.stepping:
            self._cost.reset()
            return
        factor = self._cost.add(cpu_s, samples / self._sim.sample_rate
                                / self._values['real_time_factor'])
        if factor is not None and self._sim.restart_stepping():
            self.get_logger().warning(
                f'the stepped motion cost {factor:.0f} CPU seconds per second of stream '
                f'(limit {SLOW_FACTOR:g}): restarted from the quasi-static state')

    def _switch_if_prepared(self) -> None:
        future = self._future
        if future is None or not future.done():
            return
        with self._lock:
            self._future = None
            changes, self._in_flight = self._in_flight, {}
        try:
            prepared = future.result()
            if not changes:            # a realignment: dropped if a change came first
                if prepared.base == self._sim.params:
                    self._sim.apply(prepared)
                    self.get_logger().debug('grid realigned on the samples')
                self._submit()
                return
            self._sim.apply(prepared)
            self._cost.reset()
            self._last_applied = (dict(changes), dict(prepared.base))
            if '__channels__' in changes:
                self._channels_out = list(changes['__channels__'])
            self._model_values.update({k: v for k, v in changes.items() if k in SPECS})
            self._fault_next = dict(self._model_values)  # sent with the next message
            self.get_logger().info('applied ' + ', '.join(f'{k}={v!r}' for k, v in
                                                          sorted(changes.items()))
                                   + f' (built in {self._build_took()})')
        except ParameterError as err:  # found by the build (no stable steady state)
            if not self._stopping:
                self.get_logger().error(f'could not build {changes}: {err}; parameters '
                                        f'set back to the values in use')
                self._ask_set_back(self._roll_back, changes)
        except Exception as err:  # noqa: BLE001 - the build failed twice: keep publishing
            if not self._stopping:
                self.get_logger().error(f'could not build {changes}: {err!r}; parameters '
                                        f'set back to the values in use')
                self._ask_set_back(self._roll_back, changes)
        self._submit()

    def _build_took(self) -> str:
        """Return the wall time since the last build was submitted and its worker CPU time."""
        return (f'{time.monotonic() - self._build_started:.2f} s, '
                f'{self._build_cpu_s:.2f} CPU s')

    def _ask_set_back(self, fn, *args) -> None:
        """
        Have the executor thread call ``fn(*args)`` (a set-back of parameters) at its next tick.

        rclpy's parameter store is not thread-safe: a set from the producer thread while the
        executor thread answers a set_parameters request could interleave with it (the
        request's change accepted during a set-back but never built, or parameter events
        out of the store's order).  So every parameter set of the node's own runs on the
        executor thread, where the requests are answered; until it has run, no build starts
        (the changes accepted meanwhile stay pending, as a set-back expects).
        """
        with self._lock:
            self._set_backs.append((fn, args))

    def _run_set_backs(self) -> None:
        """Carry out the set-backs the producer thread asked for (executor thread)."""
        while True:
            with self._lock:
                if not self._set_backs:
                    return
                fn, args = self._set_backs[0]
            try:
                fn(*args)
            finally:
                with self._lock:
                    self._set_backs.popleft()

    def _roll_back(self, changes: dict[str, Any]) -> None:
        """
        Set the parameters of a change that could not be built back to the values in use.

        Names set again since (pending) keep their newer values; the parameters and
        fault_state then tell the model that runs.  Executor thread (:meth:`_ask_set_back`).
        """
        if self._sim.profile_done and changes == {
                'speed_profile': [], 'pinion_speed_rpm': float(self._sim.profile_end_rpm)}:
            # the end of the profile alone could not be built: not tried again, the stream
            # holds the profile's end speed.  A change that failed with other parameters
            # in it leaves the end to be tried again, alone, after the set-back.
            self._end_refused = list(self._sim.params['speed_profile'])
        with self._lock:
            names = [k for k in changes if k not in self._pending]
        res = self._set_back(names)
        if res is not None and not res.successful:
            # the changes accepted after this one were checked with its values: they may not
            # fit the values in use (a face width narrower than a crack that was not built),
            # so they are set back too, all at once
            with self._lock:
                later, self._pending = dict(self._pending), {}
            res = self._set_back(list(dict.fromkeys([*names, *later])))
            if res is not None and res.successful:
                self.get_logger().warning(
                    f'set back too, accepted after the change that could not be built: '
                    f'{", ".join(sorted(k.strip("_") for k in later))}')
        if res is not None and not res.successful:
            self.get_logger().error(f'could not set the parameters back: {res.reason}')
        self._publish_fault_state()

    def _set_back(self, names: list[str]) -> Any:
        """Set ``names`` to the values in use, atomically; the result (None: nothing to do)."""
        if {'speed_profile', 'pinion_speed_rpm'} & set(names):
            # set together: a speed alone is refused while a profile runs
            names = list(dict.fromkeys([*names, 'speed_profile', 'pinion_speed_rpm']))
        back = self._as_parameters(names, self._sim.params, self._channels_out)
        if not back:
            return None
        self._rolling_back = True
        try:
            return self.set_parameters_atomically(back)
        finally:
            self._rolling_back = False

    @staticmethod
    def _as_parameters(names, values: dict, channels: list[str]) -> list[Parameter]:
        """Return rclpy Parameters of ``names`` with ``values`` ('__channels__': channels)."""
        out = []
        for name in names:
            if name == '__channels__':
                out.append(Parameter('channels', Parameter.Type.STRING_ARRAY, list(channels)))
            elif name == 'speed_profile':
                out.append(Parameter(name, Parameter.Type.DOUBLE_ARRAY,
                                     [float(v) for v in values[name]]))
            elif name in values:
                out.append(Parameter(name, value=values[name]))
        return out

    def _diverged(self, err: Exception) -> None:
        """
        Handle a stepped motion that diverged: set the model's values back to the last ones.

        The simulator has restarted from the quasi-static state.  The first time a model
        diverges, every model parameter that differs from the values before its change is
        set back (atomically, an ordinary update built like any; names set again since
        keep their newer values), so that parameters and fault_state tell what runs.
        """
        first = self._diverged_model is not self._sim.model
        self._diverged_model = self._sim.model
        if not first:
            self.get_logger().debug(f'{err}: restarted from the quasi-static state')
            return
        _, base = self._last_applied or ({}, {})
        self._ask_set_back(self._set_back_diverged, err, dict(base), self._sim.params,
                           list(self._channels_out))

    def _set_back_diverged(self, err: Exception, base: dict, now: dict,
                           channels: list[str]) -> None:
        """Set back the change of a model that diverged (executor thread, see _diverged)."""
        with self._lock:
            names = sorted(k for k in base if k in SPECS and base[k] != now[k]
                           and k not in self._pending and k not in self._in_flight)
        told = ', '.join(f'{k}={base[k]!r}' for k in names)
        self.get_logger().error(f'{err}: restarted from the quasi-static state' +
                                (f'; set back to {told}' if names else ''))
        back = self._as_parameters(names, base, channels)
        if back:
            res = self.set_parameters_atomically(back)
            if not res.successful:
                self.get_logger().error(f'could not set the parameters back: {res.reason}')

    def _end_profile(self) -> None:
        """
        Set the speed where a finished speed profile ended.

        The node sets its own speed to where the profile ended (and the profile to []),
        atomically, so parameters and fault_state tell the speed; the model is then built
        for that constant speed (a tabulated revolution if it fits).
        """
        if self._ending_profile or not self._sim.profile_done:
            return
        if self._end_refused == list(self._sim.params['speed_profile']):
            return                   # its end speed could not be built: hold the profile's
        with self._lock:
            if 'speed_profile' in self._pending or 'speed_profile' in self._in_flight:
                return
        self._ending_profile = True
        rpm = float(self._sim.profile_end_rpm)
        res = self.set_parameters_atomically([
            Parameter('speed_profile', Parameter.Type.DOUBLE_ARRAY, []),
            Parameter('pinion_speed_rpm', value=rpm)])
        if not res.successful:
            self.get_logger().warning(f'speed profile ended at {rpm:g} rpm: {res.reason}')
        self._ending_profile = False

    def _published_s(self) -> float:
        """Return the simulated time of the next sample to publish, s."""
        return self._published / self._sim.sample_rate

    def _grow_crack(self) -> None:
        if not self._growth.active or self._published_s() < self._next_growth:
            return
        step = self._values['crack_growth_step_s']
        self._next_growth += step
        changes = self._growth.advance(self._values, step)
        if changes:
            res = self.set_parameters([Parameter(k, value=float(v))
                                       for k, v in changes.items()])
            for r in res:
                if not r.successful:
                    self.get_logger().warning(f'crack growth stopped: {r.reason}')
                    self._growth = CrackGrowth()

    # -- fault state --------------------------------------------------------------------
    def _publish_fault_state(self, at_sample: int | None = None) -> None:
        """
        Publish the fault state in effect at the published end of the stream.

        The fault state in effect at the published end of the stream (or from sample
        ``at_sample`` on, when a change reaches it).
        """
        v = self._fault_values
        n = self._published if at_sample is None else at_sample
        with self._lock:
            pending = bool(self._pending) or bool(self._in_flight)
        rows = np.array([fault_state_row(v, self._speed_rpm, self._stamp(n).time_ns() * 1e-9,
                                         pending)])
        self._fault_pub.publish(array_message(list(FAULT_STATE_FIELDS), rows,
                                              self._stamp(n).label()))

    def destroy_node(self) -> None:
        self._stopping = True
        exit_within(SHUTDOWN_LIMIT_S, 'simulator')
        if hasattr(self, '_stop'):
            self._stop.set()
            if self._producer.is_alive():
                self._producer.join(timeout=5.0)
        if self.lateness.count:
            self.get_logger().info(self.timing_summary())
        self._pool.shutdown(wait=False, cancel_futures=True)
        if self._own_workers:       # a build in progress is of no use any more
            self._workers.close()
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run gear_vib_sim simulator`` and ``gear-vib simulator``."""
    return run_node('simulator', SimulatorNode, args)


if __name__ == '__main__':
    sys.exit(main())
