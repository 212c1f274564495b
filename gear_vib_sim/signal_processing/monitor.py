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
The monitor's pure core: input checks, rolling windows, indicators -> alarms.

:class:`Monitor` is everything the monitor node does except moving messages: it takes the
fields of a ``vibration`` message (contract: :mod:`gear_vib_sim.signal_processing.stream`) and the
wall-clock time of its arrival, and gives back indicator frames, alarm transitions and, on
request, the content of the diagnostic statuses.  No ROS import: the node
(:mod:`gear_vib_sim.ros.monitor_node`) only converts to and from messages.

Pieces (definitions of the indicators: ``docs/monitor.md``):

* :class:`InputChecker`: every way a stream can go wrong (wrong layout, a missing channel,
  NaN or Inf samples, a gap in the time channel, an out-of-order or duplicated message, a
  changed sample rate, a shaft angle that does not increase) is detected, counted and
  either dropped or turned into the start of a new segment; the windows then refill.
* :class:`WindowEngine`: rolling windows of ``window_revs`` revolutions of the watched
  shaft, updated every ``update_revs`` revolutions.  The revolutions come from the shaft
  angle channel, so the windows follow the speed.  Per update (a :class:`Frame`):

  - ``rms``, ``kurtosis``, ``crest_factor`` of the raw samples of the window (RMS about
    the mean, kurtosis m4 / m2^2, crest factor max|x| / RMS);
  - the time-synchronous average (TSA) of the window's revolutions and its classical
    residual (TSA minus shaft orders 1..``n_shaft_orders`` and all mesh harmonics;
    :func:`gear_vib_sim.signal_processing.indicators.decompose_tsa`): ``residual_rms``,
    ``residual_kurtosis``, ``residual_crest_factor``;
  - ``fm0`` (TSA), ``fm4`` (difference signal = residual minus first-order sidebands),
    ``na4`` (residual, normalised by the mean residual variance of every update since the
    run or the baseline started: the run history);
  - sideband amplitudes ``A(h Z +/- k)``, k = 1..``n_sidebands``, for each mesh harmonic
    h in ``harmonics``, exact from the TSA's order spectrum; ``sideband_h<h>`` is the sum
    of the 2 n amplitudes of harmonic h, ``ser`` the Sideband Energy Ratio of harmonic
    ``ser_harmonic`` (sum of its min(n, 6) sidebands a side / its mesh amplitude).
  - the TSA is band-limited and its angle convention is ``tsa_angle``
    (:func:`gear_vib_sim.signal_processing.indicators.resample_revolutions`); the
    indicators are :func:`gear_vib_sim.signal_processing.indicators.tsa_indicators`, the
    same as ``gear-vib indicators``; those of a degenerate residual are ``nan``.

* alarms: one :class:`gear_vib_sim.signal_processing.alarms.IndicatorAlarm` per indicator
  whose group is not 'disabled'; limits absolute or relative to a baseline learned over
  ``baseline_revs`` revolutions of updates; hysteresis and hold time as in
  :mod:`gear_vib_sim.signal_processing.alarms`.  Alarm times are the times of the vibration
  samples (the end of each window), so hold times mean the same in a faster-than-real-time
  replay.  STALE is decided on the wall clock: no usable message for ``stale_after_s``.

Pure module: numpy and the package's pure modules only.
"""
from __future__ import annotations

from collections import deque
import dataclasses
from dataclasses import dataclass
import math
from typing import Any, Sequence

import numpy as np

from . import stream as layout
from .alarms import AlarmBank, IndicatorAlarm, Level, Transition
from .indicators import Moments, NA4History, RollingTSA, tsa_indicators, TWO_PI
from .monitor_config import indicator_names, indicator_unit, MonitorConfig

__all__ = ['BAD_INPUT', 'Frame', 'WindowEngine', 'Verdict', 'InputChecker', 'CheckStatus',
           'Update', 'Monitor']

BAD_INPUT: dict[str, str] = {
    'layout': 'wrong layout',
    'missing_channel': 'missing channel',
    'non_finite': 'NaN or Inf samples',
    'gap': 'gap in the time channel',
    'out_of_order': 'out-of-order message',
    'duplicate': 'duplicated message',
    'sample_rate': 'changed sample rate',
    'angle': 'shaft angle not increasing',
}
"""Kinds of bad input, counted separately (key: counter name, value: what the user sees)."""

_RATE_TOLERANCE = 0.005     # relative change of the block sample rate that counts as changed
_GAP_PERIODS = 1.5          # a step of more than this many sample periods is a gap
_RESYNC_BLOCKS = 3          # continuous blocks behind the stream that mean it restarted
_MAX_BUFFER = 1 << 22       # raw samples kept at most (a crawling shaft)


# -- windows and indicators ---------------------------------------------------------------
@dataclass(frozen=True)
class Frame:
    """
    One indicator update: the window of revolutions ending at sample time ``t_s``.

    ``values``: every indicator (:func:`indicator_names`), ``nan`` where undefined (a zero
    variance); ``sidebands``: amplitudes ``A(h Z + k)``, row per harmonic, column ``k + n``
    for k = -n..n (centre: the mesh harmonic); ``speed_rpm``: mean speed of the watched
    shaft over the window; ``revs``: revolutions processed since the windows started.
    """

    t_s: float
    t_start_s: float
    values: dict[str, float]
    sidebands: np.ndarray
    speed_rpm: float
    revs: int
    end_rev: int


class WindowEngine:
    """Rolling windows in revolutions of the watched shaft and the indicators on them."""

    def __init__(self, config: MonitorConfig):
        self.config = config
        c = config
        self._names = indicator_names(c.harmonics)
        self._tsa = RollingTSA(c.points_per_rev, c.window_revs, angle=c.tsa_angle)
        self._na4 = NA4History()
        self.total_revs = 0
        self.reset_windows()

    def reset_windows(self) -> None:
        """Forget the samples and revolutions (after a discontinuity); keeps NA4's history."""
        self._tsa.reset()
        self._blocks: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []   # raw (t, a, x)
        self._n_raw = 0
        self._pending: list[tuple[np.ndarray, np.ndarray]] = []
        self._since = 0

    def reset_history(self) -> None:
        """Start NA4's run history again (new baseline)."""
        self._na4.reset()

    @property
    def revs_in_window(self) -> int:
        return self._tsa.n_stored

    def push(self, t: np.ndarray, a: np.ndarray, x: np.ndarray) -> Frame | None:
        """
        Add a checked block; return a frame when an update is due.

        Add a checked block (times, increasing shaft angles, samples): a frame when an
        update is due.
        """
        self._blocks.append((t, a, x))       # joined only when a frame needs them
        self._n_raw += t.size
        self._pending.append((x, a))
        if not self._due(a):
            self._trim()
            return None
        if len(self._pending) == 1:
            px, pa = self._pending[0]
        else:
            px = np.concatenate([p[0] for p in self._pending])
            pa = np.concatenate([p[1] for p in self._pending])
        self._pending = []
        new = self._tsa.push(px, pa)
        frame = None
        if new:
            self._since += new
            self.total_revs += new
            if self._tsa.full and self._since >= self.config.update_revs:
                frame = self._frame()
                self._since = 0
        self._trim()
        return frame

    def stream_time_to_update(self) -> float | None:
        """
        Return the stream seconds until the samples received complete the next update.

        Stream seconds until the samples received so far complete the next update
        (None while the window fills or before any sample): from the last block's angle,
        its speed and the TSA's margin.  0 when it is due already.
        """
        tsa = self._tsa
        if not self._blocks or not tsa.full or tsa.last_rev is None:
            return None
        t, a, _ = self._blocks[-1]
        if a.size < 2 or not t[-1] > t[0]:
            return None
        w = (a[-1] - a[0]) / (t[-1] - t[0])              # rad/s
        dt = (t[-1] - t[0]) / (a.size - 1)               # s per sample
        need_end = tsa.last_rev + 1 + max(self.config.update_revs - self._since, 1)
        angle, samples = tsa.ready_at(need_end)
        step = w * dt                                    # rad per sample
        # first sample at the angle (within the 1e-9 revolution the TSA allows)
        k = math.ceil((angle - 1e-9 * TWO_PI - a[-1]) / step)
        # the needed sample is the (k + samples)-th from now; half a period less, so that
        # the float64 rounding of ROS times in dt cannot move it into the next block
        return max(0.0, (k + samples - 0.5) * dt)

    def _due(self, a: np.ndarray) -> bool:
        """
        Return whether the TSA should take the pending samples now.

        Always while the window fills, then only when they complete the revolution at which
        the next update is due (one resampling per update instead of one per message).
        """
        tsa = self._tsa
        if not tsa.full or tsa.last_rev is None:
            return True
        need_end = tsa.last_rev + 1 + max(self.config.update_revs - self._since, 1)
        angle, samples = tsa.ready_at(need_end)
        return bool(a[max(a.size - 1 - samples, 0)] >= angle - 1e-9 * TWO_PI)

    def _trim(self) -> None:
        """Drop the raw blocks that no later window can reach."""
        last = self._tsa.last_rev
        blocks = self._blocks
        if last is not None:
            keep_from = 2.0 * math.pi * (last + 2 - self.config.window_revs)
            while len(blocks) > 1 and blocks[0][1][-1] < keep_from:
                self._n_raw -= blocks.pop(0)[0].size
        while len(blocks) > 1 and self._n_raw - blocks[0][0].size > _MAX_BUFFER:
            self._n_raw -= blocks.pop(0)[0].size

    def _frame(self) -> Frame:
        c = self.config
        if len(self._blocks) > 1:
            self._blocks = [tuple(np.concatenate(col) for col in zip(*self._blocks))]
        tt, aa, xx = self._blocks[0]
        end_rev = int(self._tsa.last_rev) + 1
        a_end = 2.0 * math.pi * end_rev
        a_start = a_end - 2.0 * math.pi * c.window_revs
        i0 = int(np.searchsorted(aa, a_start))
        i1 = int(np.searchsorted(aa, a_end))
        xw = xx[i0:i1]
        t_end = float(np.interp(a_end, aa, tt))
        t_start = float(np.interp(a_start, aa, tt))
        keep = max(i0 - 2, 0)                 # later windows start later
        self._blocks = [(tt[keep:], aa[keep:], xx[keep:])]
        self._n_raw = tt.size - keep
        m = Moments.of(xw)
        r = m.rms
        values = {
            'rms': r, 'kurtosis': m.kurtosis,
            'crest_factor': float(np.max(np.abs(xw))) / r if r > 0.0 else math.nan,
        }
        got = tsa_indicators(self._tsa.tsa().signal, c.teeth, c.harmonics, c.n_sidebands,
                             c.ser_harmonic, c.n_shaft_orders, self._na4)
        sb = got.sidebands
        n = c.n_sidebands
        values.update(got.values)
        for h, row in zip(c.harmonics, sb):
            values[f'sideband_h{h}'] = float(row[:n].sum() + row[n + 1:].sum())
        values = {k: float(values[k]) for k in self._names}
        dt = t_end - t_start
        speed = 60.0 * c.window_revs / dt if dt > 0 else math.nan
        return Frame(t_end, t_start, values, sb, speed, self.total_revs, end_rev)


# -- input checks -------------------------------------------------------------------------
@dataclass(frozen=True)
class Verdict:
    """
    What to do with a block.

    ``accept`` it (``new_segment``: after resetting the windows), and the bad-input
    ``kinds`` found with a human ``reason``.
    """

    accept: bool
    new_segment: bool = False
    kinds: tuple[str, ...] = ()
    reason: str = ''
    lost: int = 0


class InputChecker:
    """
    Continuity of the stream of blocks: time, sample rate, shaft angle.

    A *segment* is a run of blocks whose time channel continues at one sample rate.  A
    block is dropped when it cannot be used at all (non-finite samples, time or angle not
    increasing inside it, a gap inside it, out of order, duplicated); it starts a new
    segment (the windows restart) after a gap, a changed sample rate or an angle that went
    back.  After :data:`_RESYNC_BLOCKS` continuous blocks behind the stream (a publisher
    restarted with an earlier clock) they are taken as the new stream.
    """

    def __init__(self) -> None:
        self.sample_rate_hz = math.nan
        self.samples_per_message = 0
        self.restarts = 0
        self.break_segment()

    def break_segment(self) -> None:
        """
        Make the next block start a new segment.

        The next block starts a new segment without being compared with the last one.
        """
        self._t_end: float | None = None
        self._a_end = math.nan
        self._firsts: deque[float] = deque(maxlen=16)
        self._behind_end: float | None = None
        self._behind_count = 0

    def check(self, t: np.ndarray, a: np.ndarray, x: np.ndarray) -> Verdict:
        n = t.size
        # one reduction per channel: a NaN or Inf anywhere makes the sum non-finite
        if not math.isfinite(float(t.sum()) + float(a.sum()) + float(x.sum())):
            bad = ~(np.isfinite(t) & np.isfinite(a) & np.isfinite(x))
            if bad.any():
                self.break_segment()
                return Verdict(False, kinds=('non_finite',),
                               reason=f'{int(bad.sum())} of {n} samples are NaN or Inf')
        dt = np.diff(t)
        dt_min, dt_max = float(dt.min()), float(dt.max())
        if not dt_min > 0.0:
            self.break_segment()
            return Verdict(False, kinds=('out_of_order',),
                           reason='time does not increase inside the message')
        fs = (n - 1) / (t[-1] - t[0])
        if n > 2 and dt_max > _GAP_PERIODS * dt_min:
            self.break_segment()
            return Verdict(False, kinds=('gap',),
                           reason=f'a gap of {dt_max * 1e3:.3f} ms inside the message')
        if not float(np.diff(a).min()) > 0.0:
            self.break_segment()
            return Verdict(False, kinds=('angle',),
                           reason='the shaft angle does not increase inside the message')
        self.samples_per_message = n
        if self._t_end is None:
            return self._start(t, a, fs, (), '')
        period = 1.0 / self.sample_rate_hz
        # float64 holds a ROS time (~1.8e9 s) to 0.24 us: allow that in the rate estimate
        tol = _RATE_TOLERANCE + 4.0 * np.spacing(abs(t[-1])) / (t[-1] - t[0])
        if abs(fs / self.sample_rate_hz - 1.0) > tol:
            return self._start(t, a, fs, ('sample_rate',),
                               f'sample rate changed from {self.sample_rate_hz:.6g} to '
                               f'{fs:.6g} Hz')
        step = t[0] - self._t_end
        if step < 0.5 * period:
            return self._behind(t, a, fs, period)
        self._behind_count = 0
        if step > _GAP_PERIODS * period:
            lost = max(int(round(step / period)) - 1, 1)
            verdict = self._start(t, a, fs, ('gap',), f'a gap of {step * 1e3:.3f} ms '
                                                      f'({lost} samples missing)')
            return dataclasses.replace(verdict, lost=lost)
        if not a[0] > self._a_end:
            return self._start(t, a, fs, ('angle',), 'the shaft angle went back')
        self._continue(t, a)
        return Verdict(True)

    def check_continuous(self, t: np.ndarray, a: np.ndarray, x: np.ndarray,
                         starts: np.ndarray, ends: np.ndarray) -> bool:
        """
        Accept several messages in one pass if each continues the segment cleanly.

        Accept several messages, concatenated, in one pass if each continues the
        segment cleanly, so that :meth:`check` would accept each in turn with no bad-input
        kind; then advance the state as those calls would and return True.  Otherwise
        change nothing and return False (the caller checks them one by one).

        Message k is ``[starts[k], ends[k])``.  The conditions are those of :meth:`check`,
        taken over the whole concatenation where that is stricter (a step between two
        messages must pass the test of a step inside one): every sample finite, time and
        angle increasing, no step above ``_GAP_PERIODS`` times the smallest, each message's
        sample rate within the tolerance of the segment's, each first sample 0.5 to
        ``_GAP_PERIODS`` sample periods after the previous message's last.
        """
        if self._t_end is None or t.size < 2:
            return False
        if not math.isfinite(float(t.sum()) + float(a.sum()) + float(x.sum())):
            return False
        dt = np.diff(t)
        dt_min, dt_max = float(dt.min()), float(dt.max())
        if not dt_min > 0.0 or dt_max > _GAP_PERIODS * dt_min:
            return False
        if not (float(np.diff(a).min()) > 0.0 and a[0] > self._a_end):
            return False
        last = ends - 1
        if np.any(last - starts < 1):
            return False
        span = t[last] - t[starts]
        fs = (last - starts) / span
        tol = _RATE_TOLERANCE + 4.0 * np.spacing(np.abs(t[last])) / span
        if np.any(np.abs(fs / self.sample_rate_hz - 1.0) > tol):
            return False
        period = 1.0 / self.sample_rate_hz
        steps = t[starts] - np.concatenate(([self._t_end], t[last[:-1]]))
        if not (float(steps.min()) >= 0.5 * period
                and float(steps.max()) <= _GAP_PERIODS * period):
            return False
        self.samples_per_message = int(ends[-1] - starts[-1])
        self._firsts.extend(t[starts[-self._firsts.maxlen:]].tolist())
        self._continue_to(float(t[-1]), float(a[-1]))
        return True

    def _behind(self, t, a, fs, period) -> Verdict:
        if any(abs(t[0] - f) < 0.5 * period for f in self._firsts):
            return Verdict(False, kinds=('duplicate',),
                           reason=f'a message starting at t = {t[0]:.6f} s came twice')
        if (self._behind_end is not None
                and abs(t[0] - self._behind_end - period) < 0.5 * period):
            self._behind_count += 1
        else:
            self._behind_count = 1
        self._behind_end = t[-1]
        if self._behind_count >= _RESYNC_BLOCKS:
            self.restarts += 1
            return self._start(t, a, fs, ('out_of_order',),
                               'time went back for several messages: stream restarted')
        return Verdict(False, kinds=('out_of_order',),
                       reason=f'a message starting at t = {t[0]:.6f} s is '
                              f'{(self._t_end - t[0]) * 1e3:.3f} ms behind the stream')

    def _start(self, t, a, fs, kinds, reason) -> Verdict:
        self.break_segment()
        self.sample_rate_hz = float(fs)
        self._continue(t, a)
        return Verdict(True, True, kinds, reason)

    def _continue(self, t, a) -> None:
        self._firsts.append(float(t[0]))
        self._continue_to(float(t[-1]), float(a[-1]))

    def _continue_to(self, t_end: float, a_end: float) -> None:
        self._t_end = t_end
        self._a_end = a_end
        self._behind_end = None
        self._behind_count = 0


# -- the monitor --------------------------------------------------------------------------
@dataclass
class CheckStatus:
    """Content of one diagnostic status: check name, level, message, (key, value) pairs."""

    check: str
    level: Level
    message: str
    values: list[tuple[str, str]]


@dataclass
class Update:
    """What one message produced."""

    frames: list[Frame]
    transitions: list[Transition]
    bad: tuple[str, ...] = ()
    reason: str = ''


def _fmt(v: float | None) -> str:
    if v is None:
        return 'off'
    if v != v:          # nan: an indicator of a degenerate residual, or no value yet
        return 'not defined'
    return f'{v:.6g}'


class Monitor:
    """
    The whole monitor for one vibration stream (see the module docstring).

    Times: ``wall_now`` is a monotonic clock in seconds (arrival of messages, STALE);
    ``t_now`` is the time stamped on input and STALE transitions (ROS time in the node).
    """

    INPUT = 'input'

    def __init__(self, config: MonitorConfig, wall_now: float):
        self.config = config
        self.counters: dict[str, int] = dict.fromkeys(BAD_INPUT, 0)
        self.non_finite_samples = 0
        self.received = 0
        self.accepted = 0
        self.last_bad = ''
        self._wall_bad: float | None = None
        self._wall_msg: float | None = None
        self._wall_ok = wall_now
        self._wall_start = wall_now
        self._stale = False
        self._slow = False
        self._speed_rpm = math.nan
        self._channel_unit = ''
        self._input_level = Level.OK
        self._t_max = -math.inf
        self._columns: tuple | None = None
        self._layout: tuple | None = None     # the last layout that decoded
        self.origin_ns: int | None = None     # internal times are seconds after this
        self.lost_samples = 0
        self._loss: deque[tuple[float, int]] = deque()     # (wall time, samples lost)
        self.checker = InputChecker()
        self._build()

    def _build(self) -> None:
        c = self.config
        self.engine = WindowEngine(c)
        self.names = indicator_names(c.harmonics)
        specs = [s for s in (c.threshold_spec(n) for n in self.names) if s is not None]
        self.bank = AlarmBank(specs, t_start=-math.inf)  # STALE from start if no input
        self.last_frame: Frame | None = None
        self.updates = 0
        self._stale = False          # re-evaluated (for the new alarms) at the next tick
        self.checker.break_segment()

    # -- configuration ------------------------------------------------------------------
    def reconfigure(self, config: MonitorConfig, t_now: float) -> tuple[str, list[Transition]]:
        """
        Apply a validated configuration.

        ``'rebuilt'`` when the windows or the indicator set change (windows, baselines and
        NA4's history start again, every level OK), else ``'updated'``: alarm specs are
        replaced in place (levels kept, hold timers restarted; a changed mode or
        baseline_revs learns the baseline again), an alarm switched off is dropped and
        one switched on starts at OK.  Returns the kind and a transition for every check
        whose level changed because of it (reason ``'reconfigured'``).
        """
        before = self.bank.levels()
        old, self.config = self.config, config
        kind = 'updated'
        if old.structure() != config.structure():
            self._build()
            kind = 'rebuilt'
        else:
            wanted = {n: config.threshold_spec(n) for n in self.names}
            kept = dict(self.bank.alarms)
            self.bank = AlarmBank([s for s in wanted.values() if s is not None],
                                  t_start=-math.inf)
            for n, alarm in kept.items():    # the alarms that stay keep their state
                if n in self.bank.alarms:
                    if alarm.spec != wanted[n]:
                        alarm.set_spec(wanted[n])
                    self.bank.alarms[n] = alarm
            self._stale = False
        after = self.bank.levels()
        out = [Transition(n, lev, after.get(n, Level.OK), t_now, math.nan, math.nan,
                          'reconfigured') for n, lev in before.items()
               if after.get(n, Level.OK) != lev]
        return kind, out

    def reset_baseline(self) -> None:
        """Learn every baseline again from the next updates; NA4's run history restarts."""
        for a in self.bank.alarms.values():
            a.reset_baseline()
        self.engine.reset_history()

    # -- input --------------------------------------------------------------------------
    def on_message(self, dim_labels: Sequence[str], dim_sizes: Sequence[int],
                   dim_strides: Sequence[int], data_offset: int, data: Any,
                   wall_now: float, t_now: float) -> Update:
        """Process one vibration message (the fields of its Float64MultiArray)."""
        self.received += 1
        self._wall_msg = wall_now
        c = self.config
        try:
            block = self._decode(dim_labels, dim_sizes, dim_strides, data_offset, data)
            if block.n < 2:
                raise layout.LayoutError(f'{block.n} samples: need at least 2')
        except layout.LayoutError as err:
            return self._bad('layout', str(err), wall_now, t_now)
        columns = self._find_columns(block)
        if columns is None:
            lx, la = block.find(c.channel), block.find(c.shaft_channel)
            missing = ', '.join(n for n, lbl in ((c.channel, lx), (c.shaft_channel, la))
                                if lbl is None)
            return self._bad('missing_channel', f'no {missing} channel in '
                             f'[{", ".join(block.labels)}]', wall_now, t_now)
        it, ia, ix = columns
        d = block.data
        t = self._times(block, it)
        a = np.ascontiguousarray(d[:, ia])
        x = np.ascontiguousarray(d[:, ix])
        verdict = self.checker.check(t, a, x)
        if verdict.kinds:
            kind = verdict.kinds[0]
            if kind == 'non_finite':
                self.non_finite_samples += int(np.count_nonzero(
                    ~(np.isfinite(t) & np.isfinite(a) & np.isfinite(x))))
            if not verdict.accept:
                return self._bad(kind, verdict.reason, wall_now, t_now)
            if verdict.lost:
                self._lose(verdict.lost, verdict.reason, wall_now)
            else:
                self._count(kind, verdict.reason, wall_now)
        self.accepted += 1
        self._wall_ok = wall_now
        self._stale = False
        if verdict.new_segment:
            self.engine.reset_windows()
        speed = 60.0 * (a[-1] - a[0]) / (2.0 * math.pi * (t[-1] - t[0]))
        self._speed_rpm = speed
        frames: list[Frame] = []
        transitions: list[Transition] = []
        if speed < c.min_speed_rpm:
            if not self._slow:
                self.engine.reset_windows()
            self._slow = True
        else:
            if self._slow:
                self.engine.reset_windows()
            self._slow = False
            self._push(t, a, x, frames, transitions)
        transitions += self._input_transition(wall_now, t_now)
        return Update(frames, transitions, verdict.kinds, verdict.reason)

    def on_messages(self, messages: Sequence[tuple], wall_now: float,
                    t_now: float) -> Update:
        """
        Process messages that arrived together.

        Process messages that arrived together, each the tuple of :meth:`on_message`'s
        first five arguments: the same frames, transitions, counters and state as
        :meth:`on_message` on each in turn.

        When they continue the stream cleanly (the usual case: same layout as the last
        message, no bad input, no new segment, the shaft above ``min_speed_rpm``) the
        per-message work (column copies, input checks, input status) is done once for
        the whole batch; else each goes through :meth:`on_message`.  ``bad`` lists the
        bad-input kinds of every message, ``reason`` is the first one's.
        """
        upd = self._continuous(messages, wall_now, t_now) if len(messages) > 1 else None
        if upd is not None:
            return upd
        frames: list[Frame] = []
        transitions: list[Transition] = []
        bad: tuple[str, ...] = ()
        reason = ''
        for m in messages:
            u = self.on_message(*m, wall_now, t_now)
            frames += u.frames
            transitions += u.transitions
            if u.bad and not bad:
                reason = u.reason
            bad += u.bad
        return Update(frames, transitions, bad, reason)

    def on_undecodable(self, reason: str, wall_now: float, t_now: float) -> Update:
        """
        Count a message that could not be read at all (its bytes): bad input ``layout``.

        As :meth:`on_message` counts a message whose layout breaks the contract.
        """
        self.received += 1
        self._wall_msg = wall_now
        return self._bad('layout', reason, wall_now, t_now)

    def _continuous(self, messages: Sequence[tuple], wall_now: float,
                    t_now: float) -> Update | None:
        """
        Process a clean batch for :meth:`on_messages`, or return None.

        :meth:`on_messages` for a clean batch, or None (nothing changed) when any of
        its messages needs :meth:`on_message`.
        """
        c = self.config
        if self._slow or self._columns is None or self._loss:
            return None
        blocks = []
        for m in messages:
            try:
                block = self._decode(*m)
            except layout.LayoutError:
                return None
            if block.n < 2 or self._columns[0] != (block.labels, c.channel,
                                                   c.shaft_channel):
                return None
            blocks.append(block)
        it, ia, ix = self._columns[1:]
        t = np.concatenate([self._times(b, it) for b in blocks])
        a, x = (np.concatenate([b.data[:, i] for b in blocks]) for i in (ia, ix))
        ends = np.cumsum([b.n for b in blocks])
        starts = ends - np.array([b.n for b in blocks])
        last = ends - 1
        with np.errstate(all='ignore'):
            speeds = 60.0 * (a[last] - a[starts]) / (2.0 * math.pi * (t[last] - t[starts]))
        if not float(speeds.min()) >= c.min_speed_rpm:
            return None
        if not self.checker.check_continuous(t, a, x, starts, ends):
            return None
        n = len(blocks)
        self.received += n
        self.accepted += n
        self._wall_msg = self._wall_ok = wall_now
        self._stale = False
        frames: list[Frame] = []
        transitions: list[Transition] = []
        for k in range(n):
            self._speed_rpm = float(speeds[k])
            i, j = int(starts[k]), int(ends[k])
            self._push(t[i:j], a[i:j], x[i:j], frames, transitions)
            if k == 0:       # the level cannot change again at this wall time
                transitions += self._input_transition(wall_now, t_now)
        return Update(frames, transitions)

    def _push(self, t: np.ndarray, a: np.ndarray, x: np.ndarray, frames: list[Frame],
              transitions: list[Transition]) -> None:
        """One accepted block into the windows; a frame it completes goes to the alarms."""
        frame = self.engine.push(t, a, x)
        if frame is not None:
            origin_s = self.origin_ns * 1e-9
            frame = dataclasses.replace(frame, t_s=frame.t_s + origin_s,
                                        t_start_s=frame.t_start_s + origin_s)
            frames.append(frame)
            self.last_frame = frame
            self.updates += 1
            self._t_max = max(self._t_max, frame.t_s)
            transitions += self.bank.update(frame.values, frame.t_s)

    def _decode(self, dim_labels: Sequence[str], dim_sizes: Sequence[int],
                dim_strides: Sequence[int], data_offset: int, data: Any) -> layout.Block:
        """
        Decode a message, reusing the labels of the last layout that decoded.

        :func:`gear_vib_sim.signal_processing.stream.decode`, without parsing the labels again
        when the layout is the last one that decoded (only the data length can differ).
        """
        key = (tuple(dim_labels), tuple(dim_sizes), tuple(dim_strides))
        known = self._layout
        if known is not None and known[0] == key and data_offset == 0:
            arr = np.asarray(data, dtype=float)
            n, c = key[1]
            if arr.size == n * c:
                return layout.Block(known[1], arr.reshape(n, c))
        block = layout.decode(dim_labels, dim_sizes, dim_strides, data_offset, data)
        self._layout = (key, block.labels)
        return block

    def _find_columns(self, block: layout.Block) -> tuple[int, int, int] | None:
        """
        Return the columns of time, shaft angle and the watched channel, or None if one is missing.

        Remembered for the block's labels (they rarely change).
        """
        c = self.config
        key = (block.labels, c.channel, c.shaft_channel)
        if self._columns is None or self._columns[0] != key:
            lx, la = block.find(c.channel), block.find(c.shaft_channel)
            if lx is None or la is None:
                return None
            self._columns = (key, block.labels.index(layout.TIME), block.labels.index(la),
                             block.labels.index(lx))
            self._channel_unit = layout.split_label(lx)[1]
        return self._columns[1:]

    def _times(self, block: layout.Block, it: int) -> np.ndarray:
        """
        Return the sample times in seconds after :attr:`origin_ns` (the first block's time).

        Exact from the block's stamp, else its ``time_s`` column.
        """
        if self.origin_ns is None:
            self.origin_ns = (block.stamp.t0_ns if block.stamp is not None
                              else int(round(float(block.data[0, it]) * 1e9)))
        if block.stamp is not None:
            return block.stamp.times_s(block.n, self.origin_ns)
        return block.data[:, it] - self.origin_ns * 1e-9

    def _lose(self, samples: int, reason: str, wall_now: float) -> None:
        """Record a gap between messages: counted, and kept for the loss rate of the window."""
        self.counters['gap'] += 1
        self.lost_samples += samples
        self.last_bad = f'{BAD_INPUT["gap"]}: {reason}'
        self._loss.append((wall_now, samples))

    def loss_fraction(self, wall_now: float) -> float:
        """
        Return the fraction of samples lost over the last ``loss_window_s``.

        Samples lost over the last ``loss_window_s`` of arrival time, as a fraction of
        the samples a full window holds at the stream's rate (so a single lost message in
        the first seconds is not a large fraction).
        """
        c = self.config
        while self._loss and wall_now - self._loss[0][0] > c.loss_window_s:
            self._loss.popleft()
        lost = sum(s for _, s in self._loss)
        fs = self.checker.sample_rate_hz
        if not lost or not fs > 0:
            return 0.0
        return lost / (lost + c.loss_window_s * fs)

    def _count(self, kind: str, reason: str, wall_now: float) -> None:
        self.counters[kind] += 1
        self.last_bad = f'{BAD_INPUT[kind]}: {reason}'
        self._wall_bad = wall_now

    def _bad(self, kind: str, reason: str, wall_now: float, t_now: float) -> Update:
        self._count(kind, reason, wall_now)
        return Update([], self._input_transition(wall_now, t_now), (kind,), reason)

    # -- clock --------------------------------------------------------------------------
    def tick(self, wall_now: float, t_now: float) -> list[Transition]:
        """Call periodically (10 Hz): STALE when no usable input for ``stale_after_s``."""
        out: list[Transition] = []
        stale = self.config.stale_after_s
        if not self._stale and wall_now - self._wall_ok > stale:
            self._stale = True
            self.checker.break_segment()
            self.engine.reset_windows()
            base = self._t_max if math.isfinite(self._t_max) else 0.0
            for tr in self.bank.check(base + stale + 1.0):
                out.append(dataclasses.replace(tr, t=t_now))
        out += self._input_transition(wall_now, t_now)
        return out

    def input_level(self, wall_now: float) -> tuple[Level, str]:
        """Level and message of the input status."""
        c = self.config
        since_ok = wall_now - self._wall_ok
        if since_ok > c.stale_after_s:
            if self._wall_msg is not None and wall_now - self._wall_msg <= c.stale_after_s:
                return Level.ERROR, (f'messages arrive but none was usable for '
                                     f'{since_ok:.1f} s; last: {self.last_bad}')
            if self.accepted == 0:
                return Level.STALE, f'no vibration message for {since_ok:.1f} s (none yet)'
            return Level.STALE, f'no vibration message for {since_ok:.1f} s'
        if self._wall_bad is not None and wall_now - self._wall_bad <= c.bad_input_hold_s:
            return Level.WARN, f'bad input {wall_now - self._wall_bad:.1f} s ago: {self.last_bad}'
        loss = self.loss_fraction(wall_now)
        if loss > c.max_loss_fraction:
            return Level.WARN, (f'{100 * loss:.2f} % of the samples lost over the last '
                                f'{c.loss_window_s:g} s (limit {100 * c.max_loss_fraction:g} %)')
        if self.accepted == 0:
            return Level.OK, 'waiting for the first vibration message'
        if self._slow:
            return Level.OK, (f'shaft at {self._speed_rpm:.1f} rpm, below min_speed_rpm '
                              f'({c.min_speed_rpm:g}): indicators paused')
        return Level.OK, (f'{self.checker.sample_rate_hz:.6g} Hz, '
                          f'{self.checker.samples_per_message} samples per message, '
                          f'{self._speed_rpm:.1f} rpm')

    def _input_transition(self, wall_now: float, t_now: float) -> list[Transition]:
        level, message = self.input_level(wall_now)
        if level == self._input_level:
            return []
        old, self._input_level = self._input_level, level
        reason = {Level.STALE: 'stale', Level.OK: 'recover'}.get(level, 'raise' if level > old
                                                                 else 'clear')
        return [Transition(self.INPUT, old, level, t_now, math.nan, math.nan,
                           f'{reason}: {message}')]

    # -- diagnostics --------------------------------------------------------------------
    @property
    def channel_unit(self) -> str:
        return self._channel_unit

    def level(self) -> Level:
        """Highest level of the indicator checks (STALE counts as above ERROR)."""
        return max((a.level for a in self.bank.alarms.values()), default=Level.OK)

    def statuses(self, wall_now: float) -> list[CheckStatus]:
        """Return the input status, then one status per indicator (alarm off: level OK)."""
        out = [self._input_status(wall_now)]
        out += [self._indicator_status(n, wall_now) for n in self.names]
        return out

    def _input_status(self, wall_now: float) -> CheckStatus:
        c = self.config
        level, message = self.input_level(wall_now)
        ks = self.checker
        since = wall_now - (self._wall_msg if self._wall_msg is not None else self._wall_start)
        values = [
            ('channel', c.channel + (f' ({self._channel_unit})' if self._channel_unit else '')),
            ('shaft channel', c.shaft_channel + ' (rad)'),
            ('messages received', str(self.received)),
            ('messages used', str(self.accepted)),
            *((f'bad input: {text} (messages)', str(self.counters[k]))
              for k, text in BAD_INPUT.items()),
            ('NaN or Inf samples', str(self.non_finite_samples)),
            ('lost samples (total)', str(self.lost_samples)),
            (f'loss over the last {c.loss_window_s:g} s (%)',
             f'{100 * self.loss_fraction(wall_now):.3f}'),
            ('loss warn limit (%)', _fmt(100 * c.max_loss_fraction)),
            ('stream restarts (time went back)', str(ks.restarts)),
            ('last bad input', self.last_bad or 'none'),
            ('sample rate (Hz)', _fmt(ks.sample_rate_hz)),
            ('samples per message', str(ks.samples_per_message)),
            (f'{c.watched_gear} speed (rpm)', _fmt(self._speed_rpm)),
            ('mesh frequency (Hz)', _fmt(self._speed_rpm / 60.0 * c.teeth)),
            ('revolutions processed', str(self.engine.total_revs)),
            ('revolutions in the window', f'{self.engine.revs_in_window} of {c.window_revs}'),
            ('since the last message (s)', f'{since:.3f}'),
            ('stale after (s)', _fmt(c.stale_after_s)),
        ]
        return CheckStatus(self.INPUT, level, message, values)

    def _indicator_status(self, name: str, wall_now: float) -> CheckStatus:
        c = self.config
        unit = indicator_unit(name, self._channel_unit) or '?'
        shown = '' if unit == '1' else f' {unit}'
        f = self.last_frame
        value = f.values.get(name, math.nan) if f is not None else math.nan
        alarm: IndicatorAlarm | None = self.bank.alarms.get(name)
        values = [(f'value ({unit})', _fmt(value))]
        if alarm is None:
            values.append(('alarm', 'disabled'))
            msg = f'{name} = {_fmt(value)}{shown} (no alarm)' if f else 'waiting for a window'
            return CheckStatus(name, Level.OK, msg, values)
        s = alarm.spec
        warn, error = alarm.limit(Level.WARN), alarm.limit(Level.ERROR)
        mode = ('absolute' if s.mode == 'absolute' else
                'factor' if s.basis == 'factor' else 'sigma')
        b = alarm.baseline
        values += [
            (f'warn limit ({unit})', _fmt(warn)),
            (f'error limit ({unit})', _fmt(error)),
            (f'warn clears below ({unit})', _fmt(alarm.clear_limit(Level.WARN))),
            (f'error clears below ({unit})', _fmt(alarm.clear_limit(Level.ERROR))),
            ('mode', mode),
            ('warn setting (' + {'absolute': unit, 'factor': 'x baseline median',
                                 'sigma': 'robust sigmas'}[mode] + ')', _fmt(s.warn)),
            ('error setting (' + {'absolute': unit, 'factor': 'x baseline median',
                                  'sigma': 'robust sigmas'}[mode] + ')', _fmt(s.error)),
            ('deadband (fraction of the limit)', _fmt(s.deadband)),
            ('hold (s)', _fmt(s.hold_s)),
        ]
        if s.mode == 'relative':
            state = ('learned' if b.frozen else
                     f'learning: {b.n_values} of {b.n_windows} updates')
            values += [('baseline', state), (f'baseline median ({unit})', _fmt(b.median)),
                       (f'baseline sigma ({unit})', _fmt(b.sigma if b.frozen else math.nan))]
        if f is not None:
            values += [('time of the value (s)', f'{f.t_s:.6f}'),
                       ('window (revolutions)', str(c.window_revs)),
                       (f'{c.watched_gear} speed over the window (rpm)', _fmt(f.speed_rpm))]
        level = alarm.level
        if level == Level.STALE:
            since = wall_now - self._wall_ok
            msg = f'{name}: no usable input for {since:.1f} s'
        elif f is None:
            msg = f'{name}: waiting for the first full window'
        elif alarm.learning:
            msg = (f'{name} = {_fmt(value)}{shown}: learning the baseline '
                   f'({b.n_values}/{b.n_windows})')
        else:
            msg = (f'{name} = {_fmt(value)}{shown} (warn >= {_fmt(warn)}, '
                   f'error >= {_fmt(error)})')
        return CheckStatus(name, level, msg, values)
