"""Pacing a sample stream against the wall clock.

A :class:`Pacer` says how many samples should have been produced by a given wall-clock
instant, for a sample rate and a real-time factor (simulated seconds per wall second).
The count is exact over any run length (no drift: it is computed from the start, not
accumulated), and changing the real-time factor keeps what was already produced.

Pure module: no ROS import.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ['Pacer']


@dataclass
class Pacer:
    sample_rate: float
    real_time_factor: float
    wall_start: float
    samples_at_start: int = 0

    def due(self, wall_now: float) -> int:
        """Samples that should exist at ``wall_now`` (never fewer than at the start)."""
        elapsed = max(0.0, wall_now - self.wall_start)
        return self.samples_at_start + int(
            math.floor(elapsed * self.real_time_factor * self.sample_rate + 1e-9))

    def retime(self, real_time_factor: float, wall_now: float, produced: int) -> None:
        """Change the factor from ``wall_now`` on, continuing from ``produced`` samples."""
        self.wall_start = wall_now
        self.samples_at_start = produced
        self.real_time_factor = real_time_factor
