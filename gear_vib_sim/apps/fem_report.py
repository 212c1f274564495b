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
``gear-vib stiffness --fem``: the finite-element check printed beside the analytical model.

``--fem``: the five-position table of the configured pair (its crack, if any).
``--table3 --fem``: Table 3 side by side (paper, Chaari's FEM, analytical, our FE) for the
configured pair and three variants (smaller bores, a root fillet, plane stress), each with
its five-position tables (docs/fem.md).
"""
from __future__ import annotations

from typing import Any

__all__ = ['fem_report', 'print_fem_report', 'plot_fem', 'TABLE3_VARIANTS']

# variants of the configured pair printed with --table3 --fem (docs/fem.md)
TABLE3_VARIANTS = (
    ('as configured', {}, 'strain'),
    ('bores 5.7 / 4.7 mm', {'pinion_bore_radius_m': 0.0057, 'gear_bore_radius_m': 0.0047},
     'strain'),
    ('root fillet 0.25 module', {'root_fillet_radius_coeff': 0.25}, 'strain'),
    ('plane stress', {}, 'stress'),
)


def fem_report(values: dict[str, Any], with_table3: bool, plane: str) -> dict[str, Any]:
    """Compute the FE blocks of the stiffness report (JSON-ready)."""
    from ..physics.fem import FeSettings
    from ..physics.fem_table import five_positions, table3_fe

    if not with_table3:
        return {'five_positions': five_positions(values, FeSettings(plane=plane))}
    blocks = []
    for name, change, pl in TABLE3_VARIANTS:
        v = dict(values, **change)
        blocks.append({'variant': name, 'plane': pl, 'changes': change,
                       'rows': table3_fe(v, FeSettings(plane=pl))})
    return {'table3_fe': blocks}


def _print_positions(d: dict[str, Any], title: str) -> None:
    print(f'\n{title}: compliance of each tooth with its body, 1e-9 m/N (FE / analytical '
          f'Eqs. 4-8 + 11-13); pair stiffness with Hertz, 1e8 N/m')
    print(f"{'position':15s} {'s mm':>6s} {'pin FE':>7s} {'pin an':>7s} {'gear FE':>7s} "
          f"{'gear an':>7s} {'pair FE':>8s} {'pair an':>8s} {'FE/an':>6s}")
    for i, name in enumerate(d['positions']):
        print(f"{name:15s} {d['s_m'][i] * 1e3:6.3f} {d['fe_pinion'][i] * 1e9:7.4f} "
              f"{d['an_pinion'][i] * 1e9:7.4f} {d['fe_gear'][i] * 1e9:7.4f} "
              f"{d['an_gear'][i] * 1e9:7.4f} {d['fe_pair'][i] / 1e8:8.4f} "
              f"{d['an_pair'][i] / 1e8:8.4f} {d['fe_pair'][i] / d['an_pair'][i]:6.3f}")
    for gear in ('pinion', 'gear'):
        if f'fe_{gear}_tooth' in d:
            pairs = zip(d[f'fe_{gear}_tooth'], d[f'an_{gear}_tooth'])
            label = f'  {gear} tooth alone (clamped root chord), FE / Eqs. 4-6:'
            print(f'{label:58s}' + ' '.join(f'{a * 1e9:.4f}/{b * 1e9:.4f}' for a, b in pairs))


def print_fem_report(rep: dict[str, Any]) -> None:
    """Print the FE blocks as tables."""
    if 'five_positions' in rep:
        d = rep['five_positions']
        label = 'cracked pinion tooth' if d['cracked'] else 'healthy'
        _print_positions(d, f"FE check ({label}, plane {d['plane']})")
        print(f"single-contact minimum: FE {d['fe_single_min']:.4e}  analytical "
              f"{d['an_single_min']:.4e} N/m;  pinion tip: FE {d['fe_tip']:.4e}  "
              f"analytical {d['an_tip']:.4e} N/m")
        return
    print('\nTable 3 with the FE check: stiffness of one tooth pair, N/m. Statistic: '
          'minimum over the single-tooth-contact zone\n(FE at 9 points of the zone, its ends '
          'included); tip: the pinion tooth loaded at its tip. Ratios to healthy in ().')
    for block in rep['table3_fe']:
        print(f"\n== {block['variant']} (plane {block['plane']}) ==")
        print(f"{'case':34s} {'paper':>15s} {'Chaari FEM':>15s} {'analytical':>15s} "
              f"{'our FE':>15s} {'analyt. tip':>15s} {'FE tip':>15s}")
        for r in block['rows']:
            cells = ' '.join(f"{r[k]:9.3e} ({r[k + '_ratio']:.3f})"
                             for k in ('paper', 'fem_chaari', 'analytical', 'fe',
                                       'analytical_tip', 'fe_tip'))
            print(f"{r['case']:34s} {cells}")
        for r in block['rows']:
            _print_positions(r['detail'], f"  {block['variant']}, {r['case']}")


def plot_fem(values: dict[str, Any], path: str) -> None:
    """
    Draw docs/fem.png: the mesh at the cracked tooth and the pair curves, FE vs analytical.

    (a) the whole-gear mesh of the pinion near tooth 0 with crack 2 of Table 3 as a slit,
    the contact points and read points of the five positions; (b) the pair stiffness over
    the path of contact, healthy and crack 2, analytical (Eqs. 14, 17) and FE (17
    positions, :class:`~gear_vib_sim.physics.fem_calibrated.FeTabulatedStiffness`).
    """
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    import numpy as np

    from ..physics.fem import body_mesh, contact_positions
    from ..physics.fem_calibrated import _nodes, mesh_model
    from ..physics.paper import TABLE3
    from ..physics.fem_table import table3_values

    v2 = table3_values(values, TABLE3[2])
    analytical, fe = mesh_model(v2), mesh_model(v2, 'fem_calibrated')
    pair, crack = analytical.pair, analytical.crack
    s5 = np.array(list(contact_positions(pair).values()))
    t1, _ = pair.roll_angles(s5)
    p, t = body_mesh(pair.pinion, t1, crack, crack.depth)
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4.6), width_ratios=[1, 1.5])
    ax.triplot(p[0] * 1e3, p[1] * 1e3, t.T, lw=0.25, color='0.3')
    y_c, h_c = pair.pinion.involute_point(t1)
    ax.plot(h_c * 1e3, y_c * 1e3, 'o', color='tab:red', ms=4, label='contact points')
    ax.plot(0 * y_c, pair.pinion.base_radius / np.cos(t1 - pair.pinion.alpha2) * 1e3, 's',
            color='tab:blue', ms=3, label='read points (centre line)')
    ax.set(xlim=(-4.5, 4.5), ylim=(24.0, 32.5), aspect='equal', xlabel='x (mm)',
           ylabel='y (mm)', title='(a) pinion mesh, crack 2 as a slit')
    ax.legend(loc='lower left', fontsize=7)
    s = np.linspace(pair.s_start, pair.s_end, 300)
    nodes = _nodes(pair, fe.n_table)
    for cracked, style, name in ((False, '-', 'healthy'), (True, '--', 'crack 2')):
        bx.plot(s * 1e3, analytical.pair_stiffness(s, cracked) / 1e8, style, color='tab:gray',
                label=f'analytical, {name}')
        bx.plot(s * 1e3, fe.pair_stiffness(s, cracked) / 1e8, style, color='tab:green',
                label=f'FE, {name}')
        bx.plot(nodes * 1e3, fe.pair_stiffness(nodes, cracked) / 1e8, '.', color='tab:green')
    lo, hi = analytical.single_contact_zone()
    bx.axvspan(lo * 1e3, hi * 1e3, color='0.92', zorder=0, label='single contact')
    bx.set(xlabel='s, position on the line of action (mm)', ylabel='pair stiffness (1e8 N/m)',
           title='(b) one tooth pair over its path of contact')
    bx.legend(fontsize=7, loc='lower center')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
