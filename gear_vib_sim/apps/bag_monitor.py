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
The monitor's topics in a simulated bag: ``gear-vib simulate --monitor``.

The pure monitor core (:class:`gear_vib_sim.signal_processing.monitor.Monitor`) takes
each vibration message as the bag logs it and its outputs are written beside it, as the
monitor node (:mod:`gear_vib_sim.ros.monitor_node`) publishes them in the same namespace:
the same topic names, types, offered QoS and content (``/diagnostics``,
``alarm``, ``indicators/all``, ``indicators/sidebands``, ``indicators/<name>``,
``indicators/speed_rpm``).  There is no wall clock in a simulated run: the core's wall
and ROS times are both the stream time of the message (its log time), so the
diagnostics come every ``diagnostics_period_s`` of stream time, stamped with it, and
the input never goes STALE.
"""
from __future__ import annotations

import math
from typing import Any, Mapping

import numpy as np

from ..signal_processing import stream as layout
from ..signal_processing.alarms import Level, Transition
from ..signal_processing.monitor import Frame, Monitor
from ..signal_processing.monitor_config import indicator_unit, MonitorConfig, transition_text

__all__ = ['BagMonitor', 'monitor_config']

DIAGNOSTICS = 'diagnostic_msgs/msg/DiagnosticArray'
STATUS = 'diagnostic_msgs/msg/DiagnosticStatus'
ARRAY = 'std_msgs/msg/Float64MultiArray'
FLOAT = 'std_msgs/msg/Float64'
_LEVEL_BYTES = {Level.OK: 0, Level.WARN: 1, Level.ERROR: 2, Level.STALE: 3}
_NS = 1_000_000_000


def monitor_config(model: Mapping[str, Any], monitor: Mapping[str, Any]) -> MonitorConfig:
    """Return the monitor's configuration: the model's tooth counts, then ``monitor``."""
    return MonitorConfig.from_params({'pinion_teeth': model['pinion_teeth'],
                                      'gear_teeth': model['gear_teeth'], **monitor})


def _fmt(v: float) -> str:
    return f'{v:.6g}' if v is not None else 'off'


class BagMonitor:
    """Run the monitor core on a bag's vibration messages, write its topics (root ns)."""

    def __init__(self, writer: Any, store: Any, config: MonitorConfig, t0_s: float,
                 qos: Any) -> None:
        self._w, self._store = writer, store
        self._monitor = Monitor(config, t0_s)
        c = config
        self._prefix = '/monitor' if c.use_fqn else 'monitor'
        self._hw = c.hardware_id or 'gear_pair'
        reliable = qos(True, False, 10)
        self._diag = writer.add_connection('/diagnostics', DIAGNOSTICS, typestore=store,
                                           offered_qos_profiles=[reliable])
        self._alarm = writer.add_connection('/alarm', STATUS, typestore=store,
                                            offered_qos_profiles=[qos(True, False, 100)])
        self._all = writer.add_connection('/indicators/all', ARRAY, typestore=store,
                                          offered_qos_profiles=[reliable])
        self._sb = writer.add_connection('/indicators/sidebands', ARRAY, typestore=store,
                                         offered_qos_profiles=[reliable])
        self._speed = writer.add_connection('/indicators/speed_rpm', FLOAT,
                                            typestore=store, offered_qos_profiles=[reliable])
        self._one = {n: writer.add_connection(f'/indicators/{n}', FLOAT, typestore=store,
                                              offered_qos_profiles=[reliable])
                     for n in self._monitor.names}
        self._period_s = c.diagnostics_period_s
        self._next_diag_s = t0_s + self._period_s
        self._all_labels: tuple = (None, '')
        t = self._store.types
        self._kv, self._st, self._arr = (t['diagnostic_msgs/msg/KeyValue'], t[STATUS],
                                         t[DIAGNOSTICS])
        self._time, self._header = t['builtin_interfaces/msg/Time'], t['std_msgs/msg/Header']
        self._f64, self._ma = t[FLOAT], t[ARRAY]
        self._layout = t['std_msgs/msg/MultiArrayLayout']
        self._dim = t['std_msgs/msg/MultiArrayDimension']

    @property
    def monitor(self) -> Monitor:
        return self._monitor

    # -- input ---------------------------------------------------------------------------
    def on_message(self, log_ns: int, labels: str, samples_label: str,
                   rows: np.ndarray) -> None:
        """Take one vibration message (its log time, dim labels and (n, c) rows)."""
        n, c = rows.shape
        t = log_ns / _NS
        msg = ([samples_label, labels], [n, c], [n * c, c], 0, rows.reshape(-1))
        upd = self._monitor.on_messages([msg], t, t)
        for f in upd.frames:
            self._frame(log_ns, f)
        self._emit(log_ns, upd.transitions)
        if t >= self._next_diag_s:
            self._next_diag_s += self._period_s * max(1, math.floor(
                (t - self._next_diag_s) / self._period_s) + 1)
            if not self._emit(log_ns, self._monitor.tick(t, t)):
                self._diagnostics(log_ns)

    # -- output (the content of MonitorNode's messages) ----------------------------------
    def _write(self, conn: Any, log_ns: int, msg: Any, msgtype: str) -> None:
        self._w.write(conn, log_ns, self._store.serialize_cdr(msg, msgtype))

    def _array(self, labels: list[str], rows: np.ndarray, samples_label: str) -> Any:
        rows = np.ascontiguousarray(rows, dtype=np.float64)
        n, c = rows.shape
        return self._ma(layout=self._layout(dim=[
            self._dim(label=samples_label, size=n, stride=n * c),
            self._dim(label=','.join(labels), size=c, stride=c)], data_offset=0),
            data=rows.reshape(-1))

    def _frame(self, log_ns: int, f: Frame) -> None:
        for name, value in f.values.items():
            self._write(self._one[name], log_ns, self._f64(data=value), FLOAT)
        self._write(self._speed, log_ns, self._f64(data=f.speed_rpm), FLOAT)
        unit = self._monitor.channel_unit
        key = (tuple(f.values), unit)
        if self._all_labels[0] != key:
            labels = ['time_s', 'window_start_s', 'speed_rpm', 'revolutions']
            for name in f.values:
                u = indicator_unit(name, unit)
                labels.append(layout.label(name, u) if u in layout.UNIT_SUFFIX and u != '1'
                              else name)
            self._all_labels = (key, ','.join(labels))
        row = [f.t_s, f.t_start_s, f.speed_rpm, float(f.revs), *f.values.values()]
        self._write(self._all, log_ns, self._array([self._all_labels[1]], np.array([row]),
                                                   layout.SAMPLES_LABEL), ARRAY)
        c = self._monitor.config
        n = c.n_sidebands
        self._write(self._sb, log_ns, self._array(
            ['sideband_order:' + ','.join(str(k) for k in range(-n, n + 1))], f.sidebands,
            'harmonics:' + ','.join(str(h) for h in c.harmonics)), ARRAY)

    def _emit(self, log_ns: int, transitions: list[Transition]) -> bool:
        if not transitions:
            return False
        unit = self._monitor.channel_unit
        for tr in transitions:
            text, u = transition_text(tr, unit)
            label = f' ({u})' if u else ''
            kv = [('check', tr.name), ('from', tr.from_level.name),
                  ('to', tr.to_level.name), ('reason', tr.reason),
                  (f'value{label}', _fmt(tr.value)), (f'limit{label}', _fmt(tr.limit)),
                  ('time (s)', f'{tr.t:.6f}')]
            self._write(self._alarm, log_ns, self._status(tr.to_level, tr.name, text, kv),
                        STATUS)
        self._diagnostics(log_ns)
        return True

    def _status(self, level: Level, check: str, message: str, kv) -> Any:
        return self._st(level=_LEVEL_BYTES[level], name=f'{self._prefix}: {check}',
                        message=message, hardware_id=self._hw,
                        values=[self._kv(key=k, value=v) for k, v in kv])

    def _diagnostics(self, log_ns: int) -> None:
        sec, nsec = divmod(int(log_ns), _NS)
        header = self._header(stamp=self._time(sec=sec, nanosec=nsec), frame_id='')
        status = [self._status(s.level, s.check, s.message, s.values)
                  for s in self._monitor.statuses(log_ns / _NS)]
        self._write(self._diag, log_ns, self._arr(header=header, status=status), DIAGNOSTICS)
