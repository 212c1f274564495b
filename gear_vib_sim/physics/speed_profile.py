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
A nominal pinion speed that follows a profile: constant, a ramp, or a list of points.

The profile is piecewise linear in time: ``points`` are (t_s, rpm) pairs with t_s > 0
strictly increasing, counted from the instant the profile starts (``t_start``, simulated
time) at the speed in effect then (``rpm_start``); after the last point the speed holds.
A single point is a ramp to it; ``[(0.0, 10.0), (10.0, 3000.0)]`` is a step to 10 rpm,
then a run-up to 3000 rpm over 10 s.  The nominal pinion angle is the exact integral of
the speed (piecewise quadratic), so the shaft channel follows the profile without a step.

The parameter ``speed_profile`` carries the points flattened, ``[t0, rpm0, t1, rpm1, ...]``
(one double array, settable with one ``ros2 param set``).

Pure module: no ROS import.
"""
from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Sequence

import numpy as np

from .params import ParameterError

__all__ = ['SpeedProfile', 'parse_profile', 'RPM_TO_RAD_S']

RPM_TO_RAD_S = 2.0 * math.pi / 60.0


def parse_profile(flat: Sequence[float], low_rpm: float = 1.0,
                  high_rpm: float = 20000.0) -> list[tuple[float, float]]:
    """
    Check the flattened points of the ``speed_profile`` parameter and pair them.

    Raises ParameterError('speed_profile', ...) unless the list has an even length, every
    time is finite and strictly increasing (the first one >= 0) and every speed lies in
    [low_rpm, high_rpm].
    """
    values = [float(v) for v in flat]
    if len(values) % 2:
        raise ParameterError('speed_profile', 'must hold pairs [t_s, rpm, t_s, rpm, ...], got '
                                              f'{len(values)} numbers')
    points = list(zip(values[0::2], values[1::2]))
    last = -math.inf
    for t, rpm in points:
        if not (math.isfinite(t) and math.isfinite(rpm)):
            raise ParameterError('speed_profile', f'({t!r}, {rpm!r}) is not finite')
        if t < 0.0 or t <= last:
            raise ParameterError('speed_profile', f'times must be >= 0 and strictly '
                                                  f'increasing, got {t!r} after {last!r}')
        if not low_rpm <= rpm <= high_rpm:
            raise ParameterError('speed_profile', f'{rpm!r} rpm is outside [{low_rpm:g}, '
                                                  f'{high_rpm:g}] rpm (pinion_speed_rpm)')
        last = t
    return points


@dataclass(frozen=True)
class SpeedProfile:
    """
    Nominal pinion speed and angle over simulated time, piecewise linear in speed.

    ``t_start`` (s) and ``rpm_start`` are where the profile begins; ``points`` are the
    (t_s, rpm) knots after it (:func:`parse_profile`).
    """

    t_start: float
    rpm_start: float
    points: tuple[tuple[float, float], ...]
    phi_start: float = 0.0

    @classmethod
    def constant(cls, rpm: float, t_start: float = 0.0, phi_start: float = 0.0) -> SpeedProfile:
        return cls(t_start, rpm, (), phi_start)

    @property
    def knots(self) -> tuple[np.ndarray, np.ndarray]:
        """Return the knot times (absolute, s) and speeds (rad/s), the start included."""
        t, w = [self.t_start], [self.rpm_start]
        for dt, rpm in self.points:
            if dt == 0.0:            # a step at the start: the speed from there on
                w[0] = rpm
            else:
                t.append(self.t_start + dt)
                w.append(rpm)
        return np.asarray(t), np.asarray(w, dtype=float) * RPM_TO_RAD_S

    @property
    def t_end(self) -> float:
        """Return the simulated time after which the speed is constant."""
        return self.t_start + (self.points[-1][0] if self.points else 0.0)

    @property
    def rpm_end(self) -> float:
        return self.points[-1][1] if self.points else self.rpm_start

    def omega(self, t) -> np.ndarray:
        """Return the nominal pinion speed (rad/s) at simulated times ``t``."""
        tk, wk = self.knots
        return np.interp(np.asarray(t, dtype=float), tk, wk)

    def alpha(self, t) -> np.ndarray:
        """Return the nominal angular acceleration (rad/s^2) at ``t`` (right-continuous)."""
        tk, wk = self.knots
        t = np.asarray(t, dtype=float)
        if len(tk) < 2:
            return np.zeros_like(t)
        slopes = np.diff(wk) / np.diff(tk)
        i = np.searchsorted(tk, t, side='right') - 1
        inside = (i >= 0) & (i < len(slopes))
        return np.where(inside, slopes[np.clip(i, 0, len(slopes) - 1)], 0.0)

    def angle(self, t) -> np.ndarray:
        """Return the nominal pinion angle in radians at ``t``: the exact integral of the speed."""
        tk, wk = self.knots
        t = np.asarray(t, dtype=float)
        # angle at every knot, then the quadratic inside the segment
        seg = np.diff(tk)
        cum = np.concatenate([[0.0], np.cumsum(0.5 * (wk[:-1] + wk[1:]) * seg)])
        i = np.clip(np.searchsorted(tk, t, side='right') - 1, 0, len(tk) - 1)
        dt = t - tk[i]
        slope = np.zeros_like(wk)
        if len(tk) > 1:
            slope[:-1] = np.diff(wk) / seg
        before = t < tk[0]
        dt = np.where(before, t - tk[0], dt)
        i = np.where(before, 0, i)
        a = np.where(before, 0.0, np.where(i < len(tk) - 1, slope[i], 0.0))
        return self.phi_start + cum[i] + wk[i] * dt + 0.5 * a * dt * dt
