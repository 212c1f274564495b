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
A crack growth scenario: the life of a root crack as the paper's Fig. 4 draws it.

The crack starts at the face x = W with depth q0 (``crack_depth_m``) and grows along the
width (``crack_length_m`` from its current value up to the face width W, Eq. 19); once it
runs through the width it grows in depth at the other face (``crack_depth_end_m``, q2, up
to q0, Eq. 20).  Rates are per second of SIMULATED time, so a faster-than-real-time run
shows a whole life in minutes.

Pure module: no ROS import.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

__all__ = ['CrackGrowth']


@dataclass(frozen=True)
class CrackGrowth:
    """Growth rates in m per simulated second: along the width, then in depth (q2)."""

    length_rate: float = 0.0
    depth_rate: float = 0.0

    @property
    def active(self) -> bool:
        return self.length_rate > 0 or self.depth_rate > 0

    def advance(self, values: Mapping[str, Any], dt: float) -> dict[str, float]:
        """
        Return the crack parameters that change after ``dt`` simulated seconds (possibly none).

        Time left over when the crack reaches the far face is spent growing in depth.
        Nothing grows while q0 is zero (there is no crack to grow) or once q2 = q0.
        """
        w = values['face_width_m']
        wc = values['crack_length_m']
        q0 = values['crack_depth_m']
        q2 = values['crack_depth_end_m']
        changes: dict[str, float] = {}
        if q0 <= 0 or dt <= 0:
            return changes
        if wc < w:
            if self.length_rate <= 0:
                return changes
            reach = (w - wc) / self.length_rate
            if dt < reach:
                changes['crack_length_m'] = wc + self.length_rate * dt
                return changes
            changes['crack_length_m'] = w
            dt -= reach
            q2 = 0.0 if q2 > q0 else q2
        if self.depth_rate > 0 and q2 < q0 and dt > 0:
            changes['crack_depth_end_m'] = min(q0, q2 + self.depth_rate * dt)
        return changes

    def finished(self, values: Mapping[str, Any]) -> bool:
        """Return True when the crack runs through the width at full depth (or cannot grow)."""
        through = values['crack_length_m'] >= values['face_width_m']
        return values['crack_depth_m'] <= 0 or (
            through and values['crack_depth_end_m'] >= values['crack_depth_m']) or (
            not through and self.length_rate <= 0) or (through and self.depth_rate <= 0)
