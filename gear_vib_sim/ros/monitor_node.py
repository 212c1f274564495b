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
The monitor node: gear condition indicators and alarms from a vibration stream.

    ros2 run gear_vib_sim monitor --ros-args -r __ns:=/gearbox_1 -p channel:=pinion_y_accel
    gear-vib monitor --ros-args --params-file config/monitor.yaml

Subscribes to ``vibration`` (std_msgs/Float64MultiArray, the contract of
:mod:`gear_vib_sim.signal_processing.stream`; best-effort QoS, so it hears best-effort and reliable
publishers) and publishes, every update of the rolling windows (every ``update_revs``
revolutions of the watched shaft; each of these topics only while someone subscribes):

* ``indicators/<name>`` (std_msgs/Float64, one number per topic for plotting tools):
  ``rms``, ``residual_rms`` and ``sideband_h<h>`` in the watched channel's unit (m/s^2 for
  an accelerometer channel, m for a displacement); ``kurtosis``, ``crest_factor``,
  ``residual_kurtosis``, ``residual_crest_factor``, ``fm0``, ``fm4``, ``na4``, ``ser``
  dimensionless; ``speed_rpm`` (rpm) the followed speed of the watched shaft;
* ``indicators/all`` (Float64MultiArray, one row in the vibration layout): ``time_s`` (the
  sample time at the end of the window), ``window_start_s``, ``speed_rpm``,
  ``revolutions``, then every indicator (labels carry the unit suffix);
* ``indicators/sidebands`` (Float64MultiArray): amplitudes ``A(h Z + k)``, one row per
  harmonic, columns k = -n..n; the labels list them;
* ``/diagnostics`` (diagnostic_msgs/DiagnosticArray, reliable, every
  ``diagnostics_period_s`` and at once on a level change): one status per check named
  ``<fully qualified node name>: <check>`` (``<node name>: <check>`` with
  ``diagnostic_updater.use_fqn:=false``) with ``hardware_id``: ``input`` (stream health,
  counters of every kind of bad input) and one per indicator (value, limits, baseline,
  settings as KeyValues with units);
* ``alarm`` (diagnostic_msgs/DiagnosticStatus, reliable): one message per level change of
  any check (its new level; from, to, reason, value and limit as KeyValues), also logged.

Service ``~/reset_baseline`` (std_srvs/Trigger) learns the baselines again.  Parameters
(``gear-vib``'s parameter contract, :data:`gear_vib_sim.physics.params.MONITOR_SPECS`, plus
``pinion_teeth`` and ``gear_teeth``) are validated in the on-set callback (rejected with a
reason naming the parameter) and applied in the post-set callback.  No signal processing
here: :mod:`gear_vib_sim.signal_processing.monitor` does it all.
"""
from __future__ import annotations

import sys
import time
from typing import Any, Callable

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
import numpy as np
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.executors import ShutdownException, SingleThreadedExecutor, TimeoutException
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from std_msgs.msg import Float64, Float64MultiArray
from std_srvs.srv import Trigger

from .cdr import CdrError, float64_multiarray_fields
from .messages import array_message, fields
from .node_main import run_node
from .parameters import coerce_types, descriptor, plain, result, unknown_overrides, validated
from .process import keep_freed_memory, pin_blas_threads
from ..physics.params import ALL_SPECS
from ..signal_processing import stream as layout
from ..signal_processing.alarms import Level, Transition
from ..signal_processing.monitor import Frame, Monitor, Update
from ..signal_processing.monitor_config import (check_param, indicator_unit, MONITOR_PARAMS,
                                                MONITOR_TABLE, MonitorConfig,
                                                transition_text)
from ..signal_processing.realtime import arrival_delay_s

__all__ = ['MonitorNode', 'main', 'serve', 'spin_batched']

INPUT_QOS = QoSProfile(depth=200, reliability=ReliabilityPolicy.BEST_EFFORT,
                       history=HistoryPolicy.KEEP_LAST)
RELIABLE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                      history=HistoryPolicy.KEEP_LAST)
ALARM_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                       history=HistoryPolicy.KEEP_LAST)
WAKE_PERIOD_S = 0.1      # main(): wake-up period (up to twice that to meet an update)
SERVE_PERIOD_S = 0.25    # main(): timers and services are served this often (+ <= 0.2 s)
MAX_BATCH = 1000         # messages processed per wake-up at most
ARRIVAL_SLACK_S = 0.003  # main(): wake this much after a message is due to arrive
# No QoS-event handlers on the indicator publishers: each one is a waitable that rclpy's
# executor visits on every wake-up (dozens of them cost more CPU than the indicators).
_QUIET = {'event_callbacks': PublisherEventCallbacks(use_default_callbacks=False)}
_LEVEL_BYTES = {Level.OK: DiagnosticStatus.OK, Level.WARN: DiagnosticStatus.WARN,
                Level.ERROR: DiagnosticStatus.ERROR, Level.STALE: DiagnosticStatus.STALE}


def _fmt(v: float) -> str:
    return f'{v:.6g}' if v is not None else 'off'


def raw_fields(raw: bytes) -> tuple:
    """
    Return the fields of a serialised Float64MultiArray (``fields``' tuple).

    Read in place (:func:`.cdr.float64_multiarray_fields`); an encapsulation other than
    plain CDR goes through rclpy's deserialiser.  Raises ValueError for bytes that are
    neither.
    """
    try:
        return float64_multiarray_fields(raw)
    except CdrError as err:
        if str(err).startswith('not a plain CDR'):
            try:
                return fields(deserialize_message(raw, Float64MultiArray))
            except Exception as again:  # noqa: BLE001 - whatever rclpy raises: bad bytes
                raise ValueError(f'undecodable message: {again}') from None
        raise


class MonitorNode(Node):
    """Gear condition monitor (see the module docstring)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('monitor', **kwargs)
        self._ready = False
        self._received_ns: int | None = None
        self._values = self._declare()
        for warning in unknown_overrides(self, {*MONITOR_PARAMS, *ALL_SPECS}):
            self.get_logger().warning(warning)
        config = MonitorConfig.from_params(self._values)
        self._monitor = Monitor(config, time.monotonic())
        self._prefix = self.get_fully_qualified_name() if config.use_fqn else self.get_name()
        # raw: the samples are read in place from the serialised message (cdr)
        self._sub = self.create_subscription(Float64MultiArray, 'vibration',
                                             self._on_vibration, INPUT_QOS, raw=True)
        self._diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', RELIABLE)
        self._alarm_pub = self.create_publisher(DiagnosticStatus, 'alarm', ALARM_QOS)
        self._all_pub = self.create_publisher(Float64MultiArray, 'indicators/all', RELIABLE,
                                              **_QUIET)
        self._sb_pub = self.create_publisher(Float64MultiArray, 'indicators/sidebands',
                                             RELIABLE, **_QUIET)
        self._speed_pub = self.create_publisher(Float64, 'indicators/speed_rpm', RELIABLE,
                                                **_QUIET)
        self._pubs: dict[str, Any] = {}
        self._all_labels: tuple = (None, '', 0)
        self._make_publishers()
        self._reset_srv = self.create_service(Trigger, '~/reset_baseline', self._on_reset)
        self.add_pre_set_parameters_callback(coerce_types(MONITOR_TABLE))
        self.add_on_set_parameters_callback(self._on_set)
        self.add_post_set_parameters_callback(self._post_set)
        # STALE is checked where diagnostic_updater checks it: at every diagnostics period
        self._diag_timer = self.create_timer(config.diagnostics_period_s, self._on_period)
        self._ready = True
        c = config
        self.get_logger().info(
            f'watching {c.channel} on {self._sub.topic_name} with the {c.watched_gear} shaft '
            f'({c.teeth} teeth): windows of {c.window_revs} revolutions every '
            f'{c.update_revs}, baseline over {c.baseline_revs} revolutions; diagnostics as '
            f"'{self._prefix}: <check>'")

    # -- set-up ---------------------------------------------------------------------------
    def _declare(self) -> dict[str, Any]:
        values = {}
        for name in MONITOR_PARAMS:
            spec = MONITOR_TABLE[name]
            param = self.declare_parameter(name, spec.default, descriptor(spec))
            values[name] = check_param(name, plain(param.value))
        return values

    def _make_publishers(self) -> None:
        for name in self._monitor.names:
            if name not in self._pubs:
                self._pubs[name] = self.create_publisher(Float64, f'indicators/{name}',
                                                         RELIABLE, **_QUIET)

    @property
    def hardware_id(self) -> str:
        hw = self._monitor.config.hardware_id
        if hw:
            return hw
        ns = self.get_namespace().strip('/')
        return f'{ns}/gear_pair' if ns else 'gear_pair'

    @property
    def monitor(self) -> Monitor:
        return self._monitor

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    # -- input ----------------------------------------------------------------------------
    def _on_vibration(self, msg: bytes) -> None:
        """
        Process the message and whatever else is queued already.

        One executor wake-up per batch (rclpy's executor costs about 0.5 ms per wake-up, more
        than the work).
        """
        self.drain(first=msg)

    def drain(self, first: bytes | None = None) -> None:
        """
        Process the vibration messages already queued as one batch.

        Process the vibration messages already queued (from the callback, the timer
        and :func:`spin_batched`'s wake-ups without the executor) as one batch
        (:meth:`Monitor.on_messages`: the checks are done once for a clean batch); the
        wall and ROS clocks are read once per batch.  A message that is not a
        Float64MultiArray's bytes is counted as bad input (``layout``) in its place.
        """
        sub = self._sub
        batch: list[tuple] = []
        if first is not None:
            self._received_ns = None           # the executor does not tell when
            self._take(first, batch)
        for _ in range(MAX_BATCH):
            with sub.handle:
                taken = sub.handle.take_message(sub.msg_type, sub.raw)
            if taken is None:
                break
            self._take(taken[0], batch)
            self._received_ns = taken[1].get('received_timestamp') or None
        if batch:
            self._process(batch, time.monotonic(), self._now())

    def _take(self, raw: bytes, batch: list[tuple]) -> None:
        """Append the fields of serialised message ``raw`` to ``batch`` (or count it bad)."""
        try:
            batch.append(raw_fields(raw))
        except ValueError as err:
            if batch:                       # the messages before it, in their order
                self._process(batch, time.monotonic(), self._now())
                batch.clear()
            self._handle(self._monitor.on_undecodable(str(err), time.monotonic(), self._now()))

    def input_age_s(self) -> float:
        """
        Return the seconds since the last vibration message taken arrived.

        Seconds since the last vibration message taken arrived (DDS's receive time on
        the system clock); 0 when not known (taken by the executor, or none yet).
        """
        if self._received_ns is None:
            return 0.0
        return max(time.time_ns() - self._received_ns, 0) * 1e-9

    def message_period_s(self) -> float:
        """Stream time per input message (from the checker; 20 ms before the first)."""
        ks = self._monitor.checker
        n, fs = ks.samples_per_message, ks.sample_rate_hz
        return n / fs if n and fs > 0 else 0.02

    def _process(self, batch: list[tuple], wall_now: float, t_now: float) -> None:
        self._handle(self._monitor.on_messages(batch, wall_now, t_now))

    def _handle(self, upd: Update) -> None:
        for frame in upd.frames:
            self._publish_frame(frame)
        if upd.bad:
            self.get_logger().warning(f'bad input ({upd.bad[0]}): {upd.reason}',
                                      throttle_duration_sec=1.0)
        self._emit(upd.transitions)

    def _publish_frame(self, f: Frame) -> None:
        unit = self._monitor.channel_unit
        msg = Float64()
        for name, value in f.values.items():   # every topic only if listened to
            pub = self._pubs[name]
            if pub.get_subscription_count():
                msg.data = value
                pub.publish(msg)
        if self._speed_pub.get_subscription_count():
            msg.data = f.speed_rpm
            self._speed_pub.publish(msg)
        if self._all_pub.get_subscription_count():
            self._publish_all(f, unit)
        if self._sb_pub.get_subscription_count():
            c = self._monitor.config
            n = c.n_sidebands
            sb = f.sidebands
            self._sb_pub.publish(array_message(
                ['sideband_order:' + ','.join(str(k) for k in range(-n, n + 1))], sb,
                'harmonics:' + ','.join(str(h) for h in c.harmonics)))

    def _publish_all(self, f: Frame, unit: str) -> None:
        key = (tuple(f.values), unit)
        if self._all_labels[0] != key:        # the same names and unit frame after frame
            labels = ['time_s', 'window_start_s', 'speed_rpm', 'revolutions']
            for name in f.values:
                u = indicator_unit(name, unit)
                labels.append(layout.label(name, u) if u in layout.UNIT_SUFFIX and u != '1'
                              else name)
            self._all_labels = (key, ','.join(labels), len(labels))
        _, text, n_labels = self._all_labels
        row = [f.t_s, f.t_start_s, f.speed_rpm, float(f.revs), *f.values.values()]
        self._all_pub.publish(array_message([text], np.array([row])))

    # -- clock and diagnostics ------------------------------------------------------------
    def _on_period(self) -> None:
        self.drain()
        if not self._emit(self._monitor.tick(time.monotonic(), self._now())):
            self._publish_diagnostics()

    def _emit(self, transitions: list[Transition]) -> bool:
        """Log and publish transitions, then /diagnostics at once; False if none."""
        if not transitions:
            return False
        unit = self._monitor.channel_unit
        log = self.get_logger()
        for tr in transitions:
            text, u = transition_text(tr, unit)
            st = DiagnosticStatus(level=_LEVEL_BYTES[tr.to_level],
                                  name=f'{self._prefix}: {tr.name}', message=text,
                                  hardware_id=self.hardware_id)
            label = f' ({u})' if u else ''
            st.values = [KeyValue(key='check', value=tr.name),
                         KeyValue(key='from', value=tr.from_level.name),
                         KeyValue(key='to', value=tr.to_level.name),
                         KeyValue(key='reason', value=tr.reason),
                         KeyValue(key=f'value{label}', value=_fmt(tr.value)),
                         KeyValue(key=f'limit{label}', value=_fmt(tr.limit)),
                         KeyValue(key='time (s)', value=f'{tr.t:.6f}')]
            self._alarm_pub.publish(st)
            if tr.to_level in (Level.WARN, Level.STALE) and tr.to_level > tr.from_level:
                log.warning(text)
            elif tr.to_level == Level.ERROR and tr.to_level > tr.from_level:
                log.error(text)
            else:
                log.info(text)
        self._publish_diagnostics()
        return True

    def _publish_diagnostics(self) -> None:
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        hw = self.hardware_id
        for s in self._monitor.statuses(time.monotonic()):
            st = DiagnosticStatus(level=_LEVEL_BYTES[s.level],
                                  name=f'{self._prefix}: {s.check}', message=s.message,
                                  hardware_id=hw)
            st.values = [KeyValue(key=k, value=v) for k, v in s.values]
            arr.status.append(st)
        self._diag_pub.publish(arr)

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response):
        self._monitor.reset_baseline()
        c = self._monitor.config
        response.success = True
        response.message = (f'learning the baselines again over the next {c.baseline_revs} '
                            f'revolutions ({c.baseline_windows} updates)')
        self.get_logger().info(response.message)
        return response

    # -- parameters -----------------------------------------------------------------------
    @staticmethod
    def _changes(parameters) -> dict[str, Any]:
        return {p.name: plain(p.value) for p in parameters if p.name in MONITOR_PARAMS}

    def _on_set(self, parameters):
        """Validate only: each value, then the whole set (rclpy checked the ranges)."""
        if not self._ready:
            return result()

        def check() -> None:
            changes = {k: check_param(k, v) for k, v in self._changes(parameters).items()}
            MonitorConfig.from_params({**self._values, **changes}, set(changes))
        return validated(check)

    def _post_set(self, parameters) -> None:
        if not self._ready:
            return
        changes = {k: check_param(k, v) for k, v in self._changes(parameters).items()}
        if not changes:
            return
        old = self._monitor.config
        self._values.update(changes)
        config = MonitorConfig.from_params(self._values)
        kind, transitions = self._monitor.reconfigure(config, self._now())
        self._make_publishers()
        if config.diagnostics_period_s != old.diagnostics_period_s:
            self._diag_timer.timer_period_ns = int(config.diagnostics_period_s * 1e9)
        what = ', '.join(f'{k}={v!r}' for k, v in sorted(changes.items()))
        done = 'windows and baselines restarted' if kind == 'rebuilt' else 'applied'
        self.get_logger().info(f'{what}: {done}')
        self._emit(transitions)


def serve(executor: SingleThreadedExecutor, most: int = 64,
          between: Callable[[], Any] | None = None) -> int:
    """
    Run every callback that is ready now (at most ``most``) and return how many ran.

    One executor pass runs a single callback; the vibration subscription is nearly always
    ready, so a pass alone would leave a service request (set_parameters) for the next one.
    ``between`` (if given) is called after each callback (a fleet publishes what fell due
    meanwhile).
    """
    ran = 0
    while ran < most:
        try:
            handler, _, _ = executor.wait_for_ready_callbacks(timeout_sec=0.0)
        except (TimeoutException, ShutdownException):
            break
        handler()
        if handler.exception() is not None:
            raise handler.exception()
        ran += 1
        if between is not None:
            between()
    return ran


def spin_batched(executor: SingleThreadedExecutor, node: MonitorNode,
                 period: float = WAKE_PERIOD_S, serve_s: float = SERVE_PERIOD_S) -> None:
    """
    Spin with few wake-ups.

    The vibration messages queued meanwhile are taken in one go (50 messages/s would cost
    one executor wake-up each otherwise).

    A wake-up takes the queued messages straight from the subscription (a few
    microseconds); only one per ``serve_s`` goes through the executor (timers, services
    such as set_parameters), since building the executor's wait set costs about 0.8 ms,
    more than the messages' processing.  The next wake-up is when the message completing
    the next indicator update will have arrived
    (:func:`gear_vib_sim.signal_processing.realtime.arrival_delay_s`, from
    :meth:`WindowEngine.stream_time_to_update` and the arrival of the last message) if
    that is within ``2 * period``, else ``period`` later: about one wake-up per update,
    and batching adds little to an alarm's latency.  The executor's pass waits for such a
    wake-up instead of waking the process on its own (each wake-up from sleep costs about
    as much again as the work it does, measured: caches gone), so a service waits at most
    ``serve_s + 2 * period``.
    """
    next_serve = time.monotonic()
    while node.context.ok():
        now = time.monotonic()
        if now >= next_serve:
            serve(executor)
            next_serve = max(next_serve + serve_s, now)
        node.drain()                 # the executor's pass may have served something else
        ahead = node.monitor.engine.stream_time_to_update()
        delay = None if ahead is None else arrival_delay_s(
            ahead, node.message_period_s(), node.input_age_s(), ARRIVAL_SLACK_S)
        if delay is None or delay > 2.0 * period:
            delay = min(period, max(next_serve - time.monotonic(), 0.0) + 1e-3)
        time.sleep(delay)


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run gear_vib_sim monitor`` and ``gear-vib monitor``."""
    pin_blas_threads()
    keep_freed_memory()
    return run_node('monitor', MonitorNode, args,
                    lambda executor, node: spin_batched(executor, node))


if __name__ == '__main__':
    sys.exit(main())
