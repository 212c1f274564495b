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
Benchmark: convergence and cost of the FE check of the mesh stiffness (docs/fem.md).

    python bench/bench_fem.py

Prints, for the paper's pair at the five contact positions: the pair stiffness against
the element size (healthy and crack 2 of Table 3), the pinion compliance against the
number of teeth of the sector (the whole gear last), the notch width, where on the load
line the displacement is read, a crack along the width (Eqs. 15-16 over FE slices), and
the time per solve and per position beside the analytical model's, run side by side in
this process (one BLAS thread).
"""
import math
import os
import time

for _var in ('OMP_NUM_THREADS', 'OPENBLAS_NUM_THREADS', 'MKL_NUM_THREADS'):
    os.environ.setdefault(_var, '1')

# E402: numpy must be imported after the BLAS thread variables above are set.
from gear_vib_sim.physics import fem  # noqa: E402
from gear_vib_sim.physics.geometry import GearPair  # noqa: E402
from gear_vib_sim.physics.stiffness import Crack, MeshStiffness  # noqa: E402
import numpy as np  # noqa: E402

PAIR = GearPair.from_params()
E, NU, W = PAIR.youngs_modulus, PAIR.poisson_ratio, PAIR.face_width
S = np.array(list(fem.contact_positions(PAIR).values()))
T1, _ = PAIR.roll_angles(S)
CRACK2 = Crack(depth=0.66e-3, depth_end=0.66e-3, length=W, angle=math.radians(70))


def fmt(a, scale=1.0):
    return ' '.join(f'{x / scale:8.4f}' for x in a)


def refinement() -> None:
    print('pair stiffness (1e8 N/m) at start, lowest single, pitch, highest single, end')
    for crack, label in ((None, 'healthy'), (CRACK2, 'crack 2')):
        ref = fem.pair_stiffness_fe(PAIR, S, crack, fem.FeSettings(size=0.04))[0]
        for size in (0.2, 0.14, 0.1, 0.07, 0.04):
            t0 = time.perf_counter()
            k = fem.pair_stiffness_fe(PAIR, S, crack, fem.FeSettings(size=size))[0]
            dt = time.perf_counter() - t0
            print(f'  {label:8s} size {size:4.2f} m: {fmt(k, 1e8)}   max |k/k(0.04) - 1| '
                  f'{np.max(np.abs(k / ref - 1)) * 100:6.3f} %   {dt:5.1f} s')


def teeth() -> None:
    print('pinion compliance (1e-9 m/N) against the teeth of the sector (bore fixed, cut '
          'edges free)')
    for n in (5, 9, 15, 21, 25, 0):
        c = fem.tooth_compliance(PAIR.pinion, E, NU, T1,
                                 settings=fem.FeSettings(n_teeth=n)).compliance / W
        print(f"  {'whole gear' if n == 0 else f'{n} teeth':10s} {fmt(c, 1e-9)}")


def notch_and_read_point() -> None:
    print('pinion compliance (1e-9 m/N), crack 2, slit vs notch of width w')
    slit = fem.tooth_compliance(PAIR.pinion, E, NU, T1, CRACK2, CRACK2.depth).compliance
    for w in (5e-6, 10e-6, 20e-6, 40e-6):
        c = fem.tooth_compliance(PAIR.pinion, E, NU, T1, CRACK2, CRACK2.depth,
                                 fem.FeSettings(notch_width=w)).compliance
        print(f'  w {w * 1e6:4.0f} um: {fmt(c / W, 1e-9)}   max |c/c(slit) - 1| '
              f'{np.max(np.abs(c / slit - 1)) * 100:.3f} %')
    print(f'  slit     : {fmt(slit / W, 1e-9)}')
    print('healthy pinion compliance (1e-9 m/N) read at a fraction of the way from the '
          'contact point to the centre line')
    for r in (0.25, 0.5, 0.75, 1.0):
        c = fem.tooth_compliance(PAIR.pinion, E, NU, T1,
                                 settings=fem.FeSettings(read_at=r)).compliance / W
        print(f'  {r:4.2f}: {fmt(c, 1e-9)}')


def along_width() -> None:
    print('crack along the width (q0 1 mm, 60 deg, Wc 12 mm): pinion compliance (1e-9 m/N), '
          'FE slices (Eqs. 15-16) vs analytical, by Gauss slices')
    crack = Crack(depth=1e-3, length=12e-3, angle=math.radians(60))
    model = MeshStiffness(PAIR, crack)
    an = fem.analytical_parts(model, S)['pinion']
    for n in (2, 4, 6):
        c = fem.pair_stiffness_fe(PAIR, S, crack, n_width=n)[1]
        print(f'  {n} slices: {fmt(c, 1e-9)}   analytical {fmt(an, 1e-9)}')


def cost() -> None:
    print('cost (one BLAS thread)')
    for npos in (1, 5):
        t0 = time.perf_counter()
        r = fem.tooth_compliance(PAIR.pinion, E, NU, T1[:npos])
        dt = time.perf_counter() - t0
        print(f'  FE pinion, {npos} position(s) in one mesh: {dt:5.2f} s '
              f'({dt / npos:5.2f} s per position; {r.n_nodes} vertices, {r.n_elements} '
              'triangles)')
    model = MeshStiffness(PAIR)
    t0 = time.perf_counter()
    for _ in range(100):
        model.pair_stiffness(S)
    dt_an = (time.perf_counter() - t0) / 100
    print(f'  analytical pair, 5 positions: {dt_an * 1e3:.3f} ms; FE/analytical per '
          f'position {(dt / 5) / (dt_an / 5):.0f}x')


if __name__ == '__main__':
    refinement()
    teeth()
    notch_and_read_point()
    along_width()
    cost()
