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
Speed of the dynamics simulator against solve_ivp on the same model; prints ratios.

    python bench/bench_dynamics.py [--quick]

"x real time" = seconds of signal at 51.2 kHz per second of one core.  The machine is
shared and noisy: compare ratios measured side by side, not absolute times.  The
solve_ivp baseline is a straightforward RK45 (rtol 1e-6) over the same equations
(:func:`gear_vib_sim.physics.solve_reference` without restarts at the discontinuities),
with its output evaluated at the 51.2 kHz sample times.
"""
from __future__ import annotations

import argparse
import os
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(__file__), '..'))

# E402: these imports need the sys.path entry above.
from gear_vib_sim.physics.params import DEFAULT_CHANNELS  # noqa: E402
from gear_vib_sim.physics.reference import solve_reference  # noqa: E402
from gear_vib_sim.physics.simulator import Simulator  # noqa: E402
import numpy as np  # noqa: E402

FS = 51200.0
SETS = {'1 channel (pinion_y_accel)': ['pinion_y_accel'],
        '4 accelerations': ['pinion_x_accel', 'pinion_y_accel', 'gear_x_accel',
                            'gear_y_accel'],
        'all 19 channels': None}


def throughput(sim: Simulator, chunk: int, seconds: float) -> float:
    """Signal seconds per wall second for repeated step(chunk)."""
    n = 0
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        sim.step(chunk)
        n += chunk
    return n / FS / (time.perf_counter() - t0)


def baseline(values: dict, revs: float, method='RK45', rtol=1e-6) -> float:
    sim = Simulator(values, ['pinion_y_accel'])
    n = int(revs * FS * 60 / values.get('pinion_speed_rpm', 2000.0))
    times = np.arange(n) / FS
    t0 = time.perf_counter()
    solve_reference(sim.model.dyn, sim.state, 0.0, times, method=method, rtol=rtol,
                    restart_at_discontinuities=False)
    return n / FS / (time.perf_counter() - t0)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--quick', action='store_true', help='shorter measurements')
    args = parser.parse_args()
    dur = 0.3 if args.quick else 1.0
    cases = [('2000 rpm (1536 samples/rev: table replay)', {}),
             ('2137 rpm (non-integer samples/rev: Hermite)', {'pinion_speed_rpm': 2137.0})]
    for label, values in cases:
        print(f'== {label}')
        t0 = time.perf_counter()
        Simulator(values, ['pinion_y_accel'])
        print(f'   build (stiffness + propagators + periodic orbit): '
              f'{time.perf_counter() - t0:.2f} s')
        base = baseline(values, 0.5 if args.quick else 1.0)
        print(f'   solve_ivp RK45 rtol 1e-6, same model:   {base:10.4f} x real time '
              f'(1/{1 / base:.0f})')
        for name, chans in SETS.items():
            sim = Simulator(values, chans)
            sim.step(int(FS))
            for chunk in (1024, 51200):
                r = throughput(sim, chunk, dur)
                print(f'   steady, {name:27s} step({chunk:5d}): {r:9.0f} x real time   '
                      f'{r / base:9.0f} x solve_ivp')
        sim = Simulator(values, SETS['4 accelerations'])
        sim.step(1024)
        t0 = time.perf_counter()
        prep = sim.prepare({'load_torque_nm': 30.0})
        t_prep = time.perf_counter() - t0
        t0 = time.perf_counter()
        sim.apply(prep)
        t_apply = time.perf_counter() - t0
        n = 0
        t0 = time.perf_counter()
        while sim._e is not None or sim._block is not None:
            sim.step(1024)
            n += 1024
        dt = time.perf_counter() - t0
        print(f'   update(load 60 -> 30 N m): prepare {t_prep:.2f} s, '
              f'apply {t_apply * 1e3:.1f} ms; transient of {n / FS:.2f} s (until dropped) '
              f'at {n / FS / dt:.0f} x real time')
    print('== anti-alias filter (anti_alias_cutoff_hz 20480 = default, against 0 = off)')
    filter_sets = {'4 accelerations': SETS['4 accelerations'],
                   '8 node defaults': DEFAULT_CHANNELS, 'all 19 channels': None}
    for label, values in cases:
        for name, chans in filter_sets.items():
            rates, builds = {}, {}
            for cutoff in (0.0, 20480.0):
                v = dict(values, anti_alias_cutoff_hz=cutoff)
                sim = Simulator(v, chans)
                sim.step(int(FS))
                t0 = time.perf_counter()
                sim.prepare({'load_torque_nm': 30.0})
                builds[cutoff] = time.perf_counter() - t0
                rates[cutoff] = [throughput(sim, chunk, dur) for chunk in (1024, 51200)]
            on, off = rates[20480.0], rates[0.0]
            print(f'   {label.split(" (")[0]}, {name:15s}: filter on {on[0]:6.0f} / {on[1]:6.0f}, '
                  f'off {off[0]:6.0f} / {off[1]:6.0f} x real time (step 1024 / 51200); '
                  f'prepare {builds[20480.0]:.2f} s on, {builds[0.0]:.2f} s off '
                  f'(+{builds[20480.0] - builds[0.0]:.2f} s)')
    print('== contact loss: 9800 rpm (mesh frequency on the 4.9 kHz mode), nonlinear path')
    values = {'pinion_speed_rpm': 9800.0}
    sim = Simulator(values, ['pinion_y_accel'])
    r = throughput(sim, 1024, dur)
    base = baseline(values, 1.0)
    print(f'   piecewise contact/free-flight integration: {r:.2f} x real time; solve_ivp RK45 '
          f'{base:.4f} x real time; ratio {r / base:.0f}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
