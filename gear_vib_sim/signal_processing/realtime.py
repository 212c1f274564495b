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
Pacing a sample stream against the wall clock.

A :class:`Pacer` says how many samples should have been produced by a given wall-clock
instant (and :meth:`Pacer.due_at` when a count falls due), for a sample rate and a
real-time factor (simulated seconds per wall second).  The count is exact over any run
length (no drift: it is computed from the start, not accumulated), and changing the
real-time factor keeps what was already produced.  :class:`Lateness` records how late
each message went out against its due time.  :func:`arrival_delay_s` tells a consumer of
such a stream when the message holding a sample it waits for will have arrived.
:class:`CostWindow` tells when producing a stream costs far more CPU than real time.

Pure module: no ROS import.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass
import math

__all__ = ['Pacer', 'Lateness', 'CostWindow', 'arrival_delay_s']


@dataclass
class Pacer:
    sample_rate: float
    real_time_factor: float
    wall_start: float
    samples_at_start: int = 0

    def due(self, wall_now: float) -> int:
        """Return the samples that should exist at ``wall_now`` (never fewer than at the start)."""
        elapsed = max(0.0, wall_now - self.wall_start)
        return self.samples_at_start + int(
            math.floor(elapsed * self.real_time_factor * self.sample_rate + 1e-9))

    def due_at(self, samples: int) -> float:
        """Wall-clock instant at which ``samples`` samples are due (inverse of :meth:`due`)."""
        return self.wall_start + ((samples - self.samples_at_start)
                                  / (self.real_time_factor * self.sample_rate))

    def retime(self, real_time_factor: float, wall_now: float, produced: int) -> None:
        """Change the factor from ``wall_now`` on, continuing from ``produced`` samples."""
        self.wall_start = wall_now
        self.samples_at_start = produced
        self.real_time_factor = real_time_factor


class Lateness:
    """
    Running record of how late messages went out against their due time.

    ``add(late_s, limit_s)`` per message; :attr:`over_limit` counts those later than the
    limit given with them (e.g. one publish period), :attr:`max_s` is the largest, and
    :meth:`percentile` reads the last ``keep`` messages.
    """

    def __init__(self, keep: int = 20000) -> None:
        self._recent: deque[float] = deque(maxlen=keep)
        self.count = 0
        self.over_limit = 0
        self.max_s = 0.0

    def add(self, late_s: float, limit_s: float = math.inf) -> None:
        self.count += 1
        self.max_s = max(self.max_s, late_s)
        self.over_limit += late_s > limit_s
        self._recent.append(late_s)

    def percentile(self, q: float) -> float:
        """
        Return the q-th percentile of the recent lateness, s.

        q-th percentile (0..100) of the recent lateness, s (nan if none), linear
        interpolation between order statistics (numpy's default).
        """
        if not self._recent:
            return math.nan
        vals = sorted(self._recent)
        pos = q / 100.0 * (len(vals) - 1)
        lo = int(math.floor(pos))
        hi = min(lo + 1, len(vals) - 1)
        return vals[lo] + (vals[hi] - vals[lo]) * (pos - lo)


@dataclass
class CostWindow:
    """
    CPU seconds spent per wall second of stream produced, over windows of ``window_s``.

    :meth:`add` counts one message (the CPU it took, the wall time it stands for); when
    either sum reaches ``window_s`` the window closes and starts again, and :meth:`add`
    returns its ratio if that exceeds ``limit`` (else None).  :meth:`reset` drops the
    window (a new model).
    """

    limit: float
    window_s: float
    cpu_s: float = 0.0
    stream_s: float = 0.0

    def add(self, cpu_s: float, stream_s: float) -> float | None:
        """Count one message; return the closed window's ratio if above the limit."""
        self.cpu_s += cpu_s
        self.stream_s += stream_s
        if self.cpu_s < self.window_s and self.stream_s < self.window_s:
            return None
        ratio = self.cpu_s / self.stream_s
        self.reset()
        return ratio if ratio > self.limit else None

    def reset(self) -> None:
        """Start an empty window."""
        self.cpu_s = self.stream_s = 0.0


def arrival_delay_s(ahead_s: float, message_s: float, age_s: float,
                    slack_s: float = 0.003) -> float | None:
    """
    Return the wall seconds until the message holding a wanted sample has arrived.

    Wall seconds from now until the message holding a wanted sample has arrived, for a
    real-time stream of whole messages of ``message_s`` seconds each.

    ``ahead_s``: stream time from the last sample received to the wanted one; ``age_s``:
    how long ago the message with that last sample arrived.  The wanted sample is in the
    ``ceil(ahead_s / message_s)``-th message after that one, which arrives that many
    message periods after it; ``slack_s`` is added for the publisher's jitter.  None when
    the stream is late (no message for 1.5 periods: nothing to count from) or
    ``message_s`` is not positive; at least 5 ms.
    """
    if not message_s > 0.0 or age_s > 1.5 * message_s:
        return None
    whole = math.ceil(max(ahead_s, 0.0) / message_s - 1e-9) * message_s
    return max(whole - age_s + slack_s, 0.005)
