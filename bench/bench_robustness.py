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
Benchmark: what each path of the simulator costs across the parameter box.

    python bench/bench_robustness.py [--seconds 2] [--trials 3]

For each case, side by side with the baseline (the default model on the tabulated path,
2000 rpm), interleaved trial by trial so that this machine's load falls on both alike:
the path the cost plan chose and why, the build (wall s and peak traced MB, with the
plan's estimate) and the CPU seconds per simulated second of streaming, as a ratio to the
baseline's.  Cases: low speeds (tabulated up to the budget, stepped below), a speed
profile (run-up), a contact-losing steady state (9800 rpm), a stiff and a heavy corner.

The longer parameter fuzz against a running node is the test itself with more updates:

    GEAR_VIB_FUZZ_UPDATES=2000 GEAR_VIB_FUZZ_SEED=1 .venv/bin/python -m pytest -q \
        test/test_fuzz.py
"""
import argparse
import os
from pathlib import Path
import statistics
import sys
import time
import tracemalloc

os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')      # as the nodes run it
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

# E402: these imports need the sys.path entry and the environment set above.
from gear_vib_sim.physics import Simulator  # noqa: E402
from gear_vib_sim.physics.stepping import warm_up  # noqa: E402

CHANNELS = ['pinion_y_accel', 'pinion_y_disp', 'gear_y_accel']
CASES = {
    'baseline 2000 rpm': {},
    '500 rpm': {'pinion_speed_rpm': 500.0},
    '100 rpm': {'pinion_speed_rpm': 100.0},
    '1 rpm': {'pinion_speed_rpm': 1.0},
    'run-up 300 -> 3000 rpm': {'pinion_speed_rpm': 300.0, 'speed_profile': [5.0, 3000.0]},
    'contact loss 9800 rpm': {'pinion_speed_rpm': 9800.0},
    'stiff bearings 1e10 N/m': {'pinion_bearing_stiffness_n_per_m': 1e10,
                                'gear_bearing_stiffness_n_per_m': 1e10},
    '200 teeth at 300 rpm': {'pinion_teeth': 200, 'gear_teeth': 203,
                             'pinion_speed_rpm': 300.0},
}


def _one(values: dict, seconds: float) -> tuple[float, float, float, str]:
    """Return (build wall s, build peak MB, CPU s per simulated s, plan) of one case."""
    tracemalloc.start()
    t = time.perf_counter()
    sim = Simulator(values, channels=CHANNELS)
    build = time.perf_counter() - t
    peak = tracemalloc.get_traced_memory()[1] / 1e6
    tracemalloc.stop()
    n = int(sim.sample_rate * 0.05)
    sim.step(n)                                 # past the start
    chunks = max(1, int(seconds / 0.05))
    c = time.process_time()
    for _ in range(chunks):
        sim.step(n)
    cpu = (time.process_time() - c) / (chunks * 0.05)
    plan = sim.model.plan
    return build, peak, cpu, f'{plan.path}: {plan.reason}'


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--seconds', type=float, default=2.0, help='simulated s per trial')
    ap.add_argument('--trials', type=int, default=3)
    args = ap.parse_args()
    warm_up()
    runs = {name: [] for name in CASES}
    for _ in range(args.trials):                # interleaved: the baseline in every round
        for name, values in CASES.items():
            runs[name].append(_one(values, args.seconds))
    base_cpu = statistics.median(r[2] for r in runs['baseline 2000 rpm'])
    print(f'{args.trials} trials of {args.seconds:g} simulated s each, 3 channels; '
          f'medians; CPU ratio against the baseline in the same rounds')
    print(f'{"case":28s} {"build s":>8s} {"peak MB":>8s} {"CPU s/s":>8s} {"ratio":>6s}  plan')
    for name, rs in runs.items():
        build = statistics.median(r[0] for r in rs)
        peak = statistics.median(r[1] for r in rs)
        cpu = statistics.median(r[2] for r in rs)
        print(f'{name:28s} {build:8.2f} {peak:8.0f} {cpu:8.3f} {cpu / base_cpu:6.2f}  '
              f'{rs[-1][3]}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
