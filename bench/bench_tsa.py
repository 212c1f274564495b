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
The monitor's TSA on the simulator's signal: spectrum floor, indicators, cost per update.

Simulates 1.5 s (after 0.5 s of start-up) of ``pinion_y_accel`` at 2000 rpm for a healthy,
a partially cracked (q0 = 1.5 mm, Wc = 10 mm) and a through-width cracked pinion
(q0 = q2 = 1.5 mm), and for each, without and with 20 m/s^2 of measurement noise, the
10-revolution TSA of the same samples three ways: band-limited on the once-per-revolution
angle (the default), band-limited on the shaft angle of every sample, and the interpolating
cubic spline on the shaft angle.  Prints, per case: the largest non-mesh order in dB below
the largest mesh line, A(28) and A(32), the residual RMS as a fraction of the TSA's, FM4,
the residual kurtosis, and SER of mesh harmonics 1 and 12; then the CPU time of the TSA
resampling per update (5 revolutions, as the monitor does it) for the band-limited TSA and
the spline, side by side on the same samples, and their ratio.

Plain script: ``python bench/bench_tsa.py``.
"""
from __future__ import annotations

import os
from pathlib import Path
import statistics
import sys
import time

for _var in ('OPENBLAS_NUM_THREADS', 'OMP_NUM_THREADS', 'MKL_NUM_THREADS'):
    os.environ.setdefault(_var, '1')

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

# E402: these imports need the sys.path entry and the environment set above.
from gear_vib_sim.physics.simulator import Simulator  # noqa: E402
from gear_vib_sim.signal_processing import indicators as ind  # noqa: E402
import numpy as np  # noqa: E402

FS = 51200
CASES = {'healthy': {}, 'partial': {'crack_depth_m': 1.5e-3, 'crack_length_m': 0.01},
         'through': {'crack_depth_m': 1.5e-3, 'crack_length_m': 0.02,
                     'crack_depth_end_m': 1.5e-3}}
METHODS = {'band-limited, once_per_rev': ('band_limited', 'once_per_rev'),
           'band-limited, shaft': ('band_limited', 'shaft'),
           'spline, shaft': ('cubic', 'shaft')}


def simulate(params: dict) -> tuple[np.ndarray, np.ndarray]:
    sim = Simulator(params, channels=['time_s', 'pinion_angle', 'pinion_y_accel'])
    sim.step(FS // 2)
    b = sim.step(3 * FS // 2)
    return b['pinion_y_accel'], b['pinion_angle']


def report(x: np.ndarray, a: np.ndarray) -> None:
    for name, (method, angle) in METHODS.items():
        revs, first = ind.resample_revolutions(x, a, 2048, method, angle=angle)
        tsa = revs[2:12].mean(axis=0)            # the same 10 revolutions for every method
        got = ind.tsa_indicators(tsa, 30, [1], 6, 1)
        amp = got.parts.amplitudes
        orders = np.arange(amp.size)
        mesh = (orders % 30 == 0) & (orders > 0)
        other = np.where(mesh | (orders == 0), 0.0, amp)
        floor_db = 20 * np.log10(other.max() / amp[mesh].max())
        v = got.values
        ser12 = ind.tsa_sideband_energy_ratio(amp, 30, 12, 6)
        print(f'  {name:27s} non-mesh {floor_db:7.1f} dB at order {int(other.argmax()):4d}  '
              f'A28 {amp[28]:.2e} A32 {amp[32]:.2e}  residual/TSA '
              f'{v["residual_rms"] / ind.rms(tsa):.1e}  FM4 {v["fm4"]:7.3f}  '
              f'res.kurt {v["residual_kurtosis"]:7.3f}  SER h1 {v["ser"]:.2e}  h12 {ser12:.2e}')


def cost(x: np.ndarray, a: np.ndarray, repeats: int = 7) -> None:
    """CPU time of resampling 5 revolutions from a stream buffer (one monitor update)."""
    out = {}
    m = ind.band_limited_margin()
    lo = int(np.searchsorted(a, 2 * np.pi * (np.ceil(a[0] / (2 * np.pi)) + 1))) - 2 * m
    seg = slice(lo, lo + 7 * 1536)
    r0 = int(np.ceil(a[seg][0] / (2 * np.pi))) + 1
    for name, (method, angle) in METHODS.items():
        times = []
        for _ in range(repeats):
            t = time.process_time()
            for _ in range(20):
                ind._resample(x[seg], a[seg], r0, r0 + 5, 2048, method, angle=angle)
            times.append((time.process_time() - t) / 20)
        out[name] = statistics.median(times)
        print(f'  {name:27s} {out[name] * 1e3:6.2f} ms per update (5 revolutions)')
    for name in list(METHODS)[:2]:
        print(f'  {name} / spline: {out[name] / out["spline, shaft"]:.2f}')


def main() -> None:
    rng = np.random.default_rng(1)
    data = {}
    for case, params in CASES.items():
        data[case] = simulate(params)
        for noise in (0.0, 20.0):
            x, a = data[case]
            if noise:
                x = x + rng.normal(0.0, noise, x.size)
            print(f'{case}, noise {noise:g} m/s^2:')
            report(x, a)
    print('TSA resampling, CPU per monitor update:')
    cost(*data['healthy'])


if __name__ == '__main__':
    main()
