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
The analytical mesh stiffness beside the finite-element check (docs/fem.md).

:func:`five_positions` compares, at the start, the lowest and highest points of single
contact, the pitch point and the end of contact, the FE and the analytical compliances of
each tooth with its body (bending + shear + axial + fillet foundation, Eqs. 4-8, 11-13) and
the pair stiffness (both with Hertz, Eq. 10, added in series as Eq. 14 does).
:func:`table3_fe` puts the paper's Table 3 beside both, with the statistic of
:mod:`.paper` (the minimum over the single-tooth-contact zone).

Pure module: no ROS import.  Needs the ``fem`` extra.
"""
from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from . import fem
from .geometry import GearPair
from .paper import TABLE3
from .params import resolve
from .stiffness import hertz_stiffness, MeshStiffness

__all__ = ['five_positions', 'table3_fe', 'table3_values', 'ZONE_POINTS']

ZONE_POINTS = 9  # FE positions across the single-contact zone (its ends included)


def _positions(pair: GearPair) -> tuple[list[str], np.ndarray]:
    """Return the five named positions, then ZONE_POINTS across the single-contact zone."""
    named = fem.contact_positions(pair)
    lo, hi = named['lowest single'], named['highest single']
    s = np.concatenate([list(named.values()), np.linspace(lo, hi, ZONE_POINTS)])
    return list(named), s


def five_positions(values: Mapping[str, Any] | None = None,
                   settings: fem.FeSettings = fem.FeSettings(),
                   decompose: bool = True) -> dict[str, Any]:
    """
    FE vs analytical compliances and pair stiffness at the five positions of the path.

    The crack of ``values`` (if any) is in the pinion tooth.  Returns a dict of lists (one
    entry per position; compliances in m/N of the whole face, stiffness in N/m) and the
    single-contact-zone minimum and tip value of the pair stiffness, FE and analytical.
    ``decompose``: also the FE tooth clamped on its root chord (healthy teeth only), which
    splits the FE compliance into tooth and body as Eqs. 4-6 and 11-13 split it.
    """
    v = resolve(values)
    model = MeshStiffness.from_params(v)
    pair, crack = model.pair, model.crack
    names, s = _positions(pair)
    k_fe, c_pin, c_gear = fem.pair_stiffness_fe(pair, s, crack, settings)
    an = fem.analytical_parts(model, s)
    k_an = model.pair_stiffness(s, cracked=not crack.is_healthy)
    n = len(names)
    out = {
        'positions': names, 's_m': s[:n].tolist(), 'hertz_compliance': 1 / hertz_stiffness(pair),
        'fe_pinion': c_pin[:n].tolist(), 'an_pinion': an['pinion'][:n].tolist(),
        'an_pinion_tooth': an['pinion_tooth'][:n].tolist(),
        'an_pinion_foundation': an['pinion_foundation'][:n].tolist(),
        'fe_gear': c_gear[:n].tolist(), 'an_gear': an['gear'][:n].tolist(),
        'an_gear_tooth': an['gear_tooth'][:n].tolist(),
        'an_gear_foundation': an['gear_foundation'][:n].tolist(),
        'fe_pair': k_fe[:n].tolist(), 'an_pair': k_an[:n].tolist(),
        'fe_single_min': float(k_fe[n:].min()), 'an_single_min': float(k_an[n:].min()),
        'fe_tip': float(k_fe[n - 1]), 'an_tip': float(k_an[n - 1]),
        'cracked': not crack.is_healthy, 'plane': settings.plane,
    }
    if decompose:
        t1, t2 = pair.roll_angles(s[:n])
        e, nu, w = pair.youngs_modulus, pair.poisson_ratio, pair.face_width
        if crack.is_healthy:
            out['fe_pinion_tooth'] = (fem.tooth_only_compliance(
                pair.pinion, e, nu, t1, settings).compliance / w).tolist()
        out['fe_gear_tooth'] = (fem.tooth_only_compliance(
            pair.gear, e, nu, t2, settings).compliance / w).tolist()
    return out


def table3_values(values: Mapping[str, Any] | None, case) -> dict[str, Any]:
    """Parameter values of one Table 3 case: the crack through the width, q0 = q2."""
    v = dict(resolve(values))
    for k in ('crack_depth_m', 'crack_depth_end_m', 'crack_length_m'):
        v[k] = 0.0
    v.update(case.crack)
    if case.crack:
        v['crack_length_m'] = v['face_width_m']
    return v


def table3_fe(values: Mapping[str, Any] | None = None,
              settings: fem.FeSettings = fem.FeSettings()) -> list[dict[str, Any]]:
    """
    Table 3 side by side: paper, Chaari's FEM, the analytical model and our FE.

    Statistic: the pair stiffness' minimum over the single-tooth-contact zone (FE on
    ZONE_POINTS positions, its ends included; the minimum lies at an end), and the pair
    with the pinion tooth loaded at its tip.  Each row carries its five-position table.
    """
    rows = []
    for case in TABLE3:
        r = five_positions(table3_values(values, case), settings, decompose=not case.crack)
        rows.append({'case': case.name, 'paper': case.paper, 'fem_chaari': case.fem,
                     'analytical': r['an_single_min'], 'fe': r['fe_single_min'],
                     'analytical_tip': r['an_tip'], 'fe_tip': r['fe_tip'], 'detail': r})
    h = rows[0]
    for r in rows:
        for key in ('paper', 'fem_chaari', 'analytical', 'fe', 'analytical_tip', 'fe_tip'):
            r[key + '_ratio'] = r[key] / h[key]
    return rows
