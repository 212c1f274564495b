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
Benchmark: one revolution of mesh stiffness for the paper's pair, against quad.

Benchmark: one revolution of mesh stiffness for the paper's pair with a crack along the
width, against a straightforward scipy.integrate.quad evaluation of the same equations.

    python bench/bench_stiffness.py

Prints the time of one full revolution at 64 points per mesh period (on one core: BLAS
threads are pinned to 1), the convergence against a high-resolution evaluation of the same
model, and the speed ratio to the quad baseline, run side by side in this process.
"""
import math
import os
import time

for _var in ('OMP_NUM_THREADS', 'OPENBLAS_NUM_THREADS', 'MKL_NUM_THREADS'):
    os.environ.setdefault(_var, '1')

# E402: numpy must be imported after the BLAS thread variables above are set.
from gear_vib_sim.physics.params import resolve  # noqa: E402
from gear_vib_sim.physics.stiffness import fillet_compliance, MeshStiffness  # noqa: E402
import numpy as np  # noqa: E402
from scipy.integrate import quad  # noqa: E402

CRACK = {'crack_depth_m': 1.0e-3, 'crack_length_m': 12e-3, 'crack_angle_deg': 60.0}


def best_of(fn, repeat=15):
    times = []
    for _ in range(repeat):
        t = time.process_time()
        fn()
        times.append(time.process_time() - t)
    return min(times), float(np.median(times))


def quad_pair_stiffness(model: MeshStiffness, s: float, n_slices: int = 20) -> float:
    """Baseline: Eqs. 4-8 by adaptive quad per width slice (midpoint slices, Eq. 16)."""
    pr = model.pair
    e, nu, w = pr.youngs_modulus, pr.poisson_ratio, pr.face_width
    g_mod = e / (2 * (1 + nu))
    t1, t2 = (float(v) for v in pr.roll_angles(s))

    def tooth(gear, t_c, q):
        cs = model._crack_sections(np.array([q])) if q > 0 else None
        a1 = t_c - gear.alpha2
        y_c, h_c = (float(v) for v in gear.involute_point(t_c))

        def f(t, part):
            if part == 'flank':
                y = t
                h = float(gear.flank_half_thickness(y))
                dy = 1.0
            else:
                y, h = (float(v) for v in gear.involute_point(t))
                dy = gear.base_radius * t * math.cos(gear.alpha2 - t)
            he = 2 * h if cs is None else float(cs.h_eff(np.array(y), np.array(h))[0])
            arm = (y_c - y) * math.cos(a1) - h_c * math.sin(a1)
            return (12 * arm ** 2 / (e * he ** 3) + (1.2 * math.cos(a1) ** 2 / g_mod
                                                     + math.sin(a1) ** 2 / e) / he) * dy

        c = quad(f, gear.y_root, gear.y_base, args=('flank',))[0]
        c += quad(f, gear.roll_start, t_c, args=('involute',), limit=100)[0]
        return c

    xs = (np.arange(n_slices) + 0.5) / n_slices * w
    qs = model.crack.depth_profile(xs, w)
    kt1 = sum(w / n_slices / tooth(pr.pinion, t1, q) for q in qs)
    kt2 = w / tooth(pr.gear, t2, 0.0)
    c = (1 / kt1 + fillet_compliance(pr.pinion, w, e, t1 - pr.pinion.alpha2) + 1 / kt2
         + fillet_compliance(pr.gear, w, e, t2 - pr.gear.alpha2) + 1 / model.hertz)
    return 1 / c


def main() -> None:
    values = resolve(CRACK)
    ppm = 64

    def one_revolution():
        return MeshStiffness.from_params(values).curve(ppm)

    best, median = best_of(one_revolution)
    curve = one_revolution()
    fine = MeshStiffness.from_params(values, n_profile=160, n_width=128).curve(ppm)
    err = np.max(np.abs(curve.total / fine.total - 1))
    n_points = curve.total.size
    print(f'mesh stiffness, paper pair, crack q0 = 1 mm along Wc = 12 mm, {ppm} points per '
          f'mesh period ({n_points} angles per revolution)')
    print(f'  one revolution (model build + curve): best {best * 1e3:.2f} ms, median '
          f'{median * 1e3:.2f} ms   [issue limit: 20 ms]')
    print(f'  mean / min / max: {curve.total.mean():.6e} / {curve.total.min():.6e} / '
          f'{curve.total.max():.6e} N/m (default resolution)')
    print(f'  mean / min / max: {fine.total.mean():.6e} / {fine.total.min():.6e} / '
          f'{fine.total.max():.6e} N/m (high resolution: 160 profile, 128 width points)')
    print(f'  largest relative difference over the revolution: {err:.2e}   [limit: 1e-3]')

    model = MeshStiffness.from_params(values)
    s_test = np.linspace(model.pair.s_start, model.pair.s_end, 7)
    t = time.process_time()
    k_quad = np.array([quad_pair_stiffness(model, s) for s in s_test])
    t_quad = (time.process_time() - t) / len(s_test)
    k_ours = model.pair_stiffness(s_test, cracked=True)
    per_point = best / (2 * math.floor(model.pair.contact_angle / (model.pair.mesh_period_angle
                                                                   / ppm)) + 2)
    print(f'  baseline: adaptive quad, 20 width slices: {t_quad * 1e3:.1f} ms per cracked pair '
          f'point; ours {per_point * 1e6:.1f} us per point (both curves, build included): '
          f'ratio {t_quad / per_point:.0f}x')
    print(f'  ours vs quad baseline, largest relative difference: '
          f'{np.max(np.abs(k_ours / k_quad - 1)):.1e} (the baseline slices the width '
          f'coarsely)')


if __name__ == '__main__':
    main()
