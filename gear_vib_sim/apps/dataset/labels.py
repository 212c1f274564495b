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
Labels of a run: healthy or cracked, the crack's size, a severity class.

:func:`crack_area_m2` is the area of the crack surface in the plane of Fig. 4 (depth
integrated along the face width, Eqs. 19-20); :class:`SeverityClasses` bins one numeric
run column (a parameter or ``crack_area_m2``) into named classes.
"""
from __future__ import annotations

import bisect
from dataclasses import dataclass
import math
from typing import Any, Mapping, Sequence

from ...physics.params import ParameterError

__all__ = ['crack_area_m2', 'is_cracked', 'SeverityClasses', 'labels']


def is_cracked(values: Mapping[str, Any]) -> bool:
    """Return whether the parameters describe a crack (a depth and a length, Eq. 19)."""
    return values['crack_depth_m'] > 0.0 and values['crack_length_m'] > 0.0


def crack_area_m2(values: Mapping[str, Any]) -> float:
    r"""
    Return the area of the crack, the integral of its depth q(x) along the face width.

    Parameters
    ----------
    values : mapping
        ``crack_depth_m`` (q0), ``crack_depth_end_m`` (q2), ``crack_length_m`` (Wc) and
        ``face_width_m`` (W), in m.

    Returns
    -------
    float
        :math:`\int q(x)\,dx` in m^2: with the depth of Eq. 19,
        :math:`q(x) = q_0 \sqrt{(x + W_c - W) / W_c}` on the cracked length, the area is
        :math:`2 q_0 W_c / 3`; through the width (Eq. 20,
        :math:`q(x)^2 = (q_0^2 - q_2^2) x / W + q_2^2`) it is
        :math:`2 W (q_0^3 - q_2^3) / (3 (q_0^2 - q_2^2))`, :math:`q_0 W` when
        :math:`q_2 = q_0`.  0 for a healthy tooth.

    References
    ----------
    Chen, Z., Shao, Y. (2011), Eqs. 19-20 (the depth profile as
    :meth:`gear_vib_sim.physics.stiffness.Crack.depth_profile` computes it).

    """
    if not is_cracked(values):
        return 0.0
    q0, q2 = values['crack_depth_m'], values['crack_depth_end_m']
    w, wc = values['face_width_m'], min(values['crack_length_m'], values['face_width_m'])
    if wc < w * (1 - 1e-12):
        return 2.0 * q0 * wc / 3.0
    if math.isclose(q0, q2, rel_tol=1e-12):
        return q0 * w
    return 2.0 * w * (q0 ** 3 - q2 ** 3) / (3.0 * (q0 ** 2 - q2 ** 2))


@dataclass(frozen=True)
class SeverityClasses:
    """
    Named classes of one numeric column, split at ascending ``edges``.

    A value ``v`` is ``names[0]`` when ``v <= edges[0]``, ``names[i]`` when
    ``edges[i-1] < v <= edges[i]``, and ``names[-1]`` above the last edge; so
    ``len(names) == len(edges) + 1``.
    """

    by: str
    edges: tuple[float, ...]
    names: tuple[str, ...]

    @classmethod
    def from_spec(cls, raw: Any, columns: Sequence[str]) -> 'SeverityClasses':
        """Build from the spec's ``classes`` map; raises ParameterError naming the key."""
        if not isinstance(raw, dict) or set(raw) != {'by', 'edges', 'names'}:
            raise ParameterError('classes', 'must be a map with exactly by, edges and names')
        by, edges, names = raw['by'], raw['edges'], raw['names']
        if by not in columns:
            raise ParameterError('classes.by', f'{by!r} is not a numeric run column; one of '
                                               f'{", ".join(columns)}')
        if (not isinstance(edges, list) or not edges
                or not all(isinstance(e, (int, float)) and not isinstance(e, bool)
                           and math.isfinite(e) for e in edges)):
            raise ParameterError('classes.edges', 'must be a non-empty list of numbers')
        if any(b <= a for a, b in zip(edges, edges[1:])):
            raise ParameterError('classes.edges', 'must be strictly increasing')
        if (not isinstance(names, list) or len(names) != len(edges) + 1
                or not all(isinstance(n, str) and n for n in names)
                or len(set(names)) != len(names)):
            raise ParameterError('classes.names', f'must be {len(edges) + 1} distinct names '
                                                  '(one more than the edges)')
        return cls(by, tuple(float(e) for e in edges), tuple(names))

    def of(self, value: float) -> str:
        """Return the class name of ``value``."""
        return self.names[bisect.bisect_left(self.edges, value)]


def labels(values: Mapping[str, Any],
           classes: SeverityClasses | None = None) -> dict[str, Any]:
    """Return the label columns of a run: ``cracked``, ``crack_area_m2`` (and ``severity``)."""
    out: dict[str, Any] = {'cracked': is_cracked(values), 'crack_area_m2': crack_area_m2(values)}
    if classes is not None:
        out['severity'] = classes.of(float({**values, **out}[classes.by]))
    return out
