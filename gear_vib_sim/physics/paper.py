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
Reference data of Chen & Shao (2011) and the comparisons made with it.

Table 3 compares the stiffness of ONE tooth pair, healthy and with two cracks through the
width, between FEM (Chaari et al. 2009), the paper's model and ours.  The paper does not
say at which contact position its figure is taken; we compare the MINIMUM OVER THE
SINGLE-TOOTH-CONTACT ZONE (the floor of the mesh stiffness curve, where one pair alone
carries the load), chosen before the comparison was made, and print the other statistics
beside it, among them the pair stiffness with the pinion tooth loaded at its tip (where a
crack lowers it most).

Pure module: no ROS import.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

from .params import resolve
from .stiffness import MeshStiffness, summarize_pair

__all__ = ['Table3Case', 'TABLE3', 'Table3Row', 'table3']


@dataclass(frozen=True)
class Table3Case:
    name: str
    crack: dict
    fem: float
    paper: float


TABLE3 = (
    Table3Case('healthy', {}, 1.58e8, 1.52e8),
    Table3Case('crack 1 (q0=q2=0.3 mm, 33 deg)',
               {'crack_depth_m': 0.3e-3, 'crack_depth_end_m': 0.3e-3, 'crack_angle_deg': 33.0},
               1.53e8, 1.47e8),
    Table3Case('crack 2 (q0=q2=0.66 mm, 70 deg)',
               {'crack_depth_m': 0.66e-3, 'crack_depth_end_m': 0.66e-3, 'crack_angle_deg': 70.0},
               1.42e8, 1.38e8),
)


@dataclass(frozen=True)
class Table3Row:
    case: Table3Case
    ours: float          # single-zone minimum, the compared statistic
    ours_ratio: float    # ours / ours healthy
    paper_ratio: float   # paper / paper healthy
    fem_ratio: float
    summary: Any         # PairSummary with the other statistics
    tip: float           # pair stiffness, pinion tooth loaded at its tip (end of contact)
    tip_ratio: float     # tip / healthy tip


def table3(values: Mapping[str, Any] | None = None) -> list[Table3Row]:
    """
    Return our Table 3 for the gear pair in ``values`` (default: the paper's).

    Our Table 3 for the gear pair in ``values`` (default: the paper's), cracks through
    the width of the whole face as in the paper (Wc = W, q0 = q2).
    """
    base = resolve(values)
    rows, healthy, healthy_tip = [], None, None
    for case in TABLE3:
        v = dict(base)
        for k in ('crack_depth_m', 'crack_depth_end_m', 'crack_length_m'):
            v[k] = 0.0
        v.update(case.crack)
        if case.crack:
            v['crack_length_m'] = v['face_width_m']
        model = MeshStiffness.from_params(v)
        summary = summarize_pair(model, cracked=bool(case.crack))
        tip = float(model.pair_stiffness(model.pair.s_end, cracked=bool(case.crack)))
        healthy = healthy or summary.single_min
        healthy_tip = healthy_tip or tip
        rows.append(Table3Row(case, summary.single_min, summary.single_min / healthy,
                              case.paper / TABLE3[0].paper, case.fem / TABLE3[0].fem, summary,
                              tip, tip / healthy_tip))
    return rows
