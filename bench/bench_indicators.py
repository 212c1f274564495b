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
Benchmark: CPU time of the full indicator set per second of 51.2 kHz vibration.

Runs :class:`gear_vib_sim.signal_processing.indicators.IndicatorPipeline` (defaults: blocks
of 1024 samples, rolling windows of 10 revolutions of the pinion at 2000 rpm = 33.3 Hz, TSA
of 2048 points per revolution, 4 mesh harmonics with 6 sidebands a side) on a synthetic gear
signal with a slowly varying speed, after one second of warm-up so that every window is
full, and prints the CPU time (``time.process_time``: all threads of this process) for one
second of signal and its ratio to real time, then the same for each part alone, with the
band-limited TSA resampling side by side with the interpolating spline (``method='cubic'``)
on the same blocks.

Plain script: ``python bench/bench_indicators.py``.
"""
from __future__ import annotations

import os
import statistics
import sys
import time

# BLAS worker threads busy-wait between calls and process_time() counts that as CPU time
# (10x the real work for the line matrix product here); the matrix-vector products are too
# small to gain from threads, so a monitor should run BLAS single-threaded.  Set the
# variable yourself to measure another configuration.
for _var in ('OPENBLAS_NUM_THREADS', 'OMP_NUM_THREADS', 'MKL_NUM_THREADS'):
    os.environ.setdefault(_var, '1')

import numpy as np  # noqa: E402

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..'))

from gear_vib_sim.signal_processing import indicators as ind  # noqa: E402,I100

REPEATS = 5


def make_signal(cfg: ind.PipelineConfig, seconds: float, ripple_rad: float = 0.0,
                seed: int = 0):
    """
    Mesh harmonics, a once-per-revolution impulse and noise, and the pinion angle.

    ``ripple_rad``: amplitude of a 2 Hz angle ripple (0.02 rad = 0.12 % speed ripple).
    """
    n = int(seconds * cfg.sample_rate_hz)
    t = np.arange(n) / cfg.sample_rate_hz
    theta = 2 * np.pi * cfg.shaft_hz * t + ripple_rad * np.sin(2 * np.pi * 2.0 * t)
    mesh = ((1, 1.0), (2, 0.5), (3, 0.3), (4, 0.2))
    x = sum(a * np.cos(h * cfg.teeth * theta + h) for h, a in mesh)
    lag = np.mod(theta - 1.0 + np.pi, 2 * np.pi) - np.pi
    x = x + 0.3 * np.exp(-0.5 * (lag / (2 * np.pi * cfg.shaft_hz * 50e-6)) ** 2)
    x = x + np.random.default_rng(seed).normal(0.0, 0.05, n)
    return x, theta


def blocks(x: np.ndarray, theta: np.ndarray, size: int, start: int, stop: int):
    for i in range(start, stop, size):
        yield x[i:i + size], theta[i:i + size]


def tsa_indicators(cfg: ind.PipelineConfig, sig: np.ndarray) -> list[float]:
    parts = ind.decompose_tsa(sig, cfg.teeth, cfg.n_shaft_orders)
    return [ind.fm0(sig, cfg.teeth), ind.fm4(parts.difference), ind.m6a(parts.difference),
            ind.m8a(parts.difference), ind.NA4History().update(parts.residual),
            ind.energy_ratio(parts.difference, parts.regular),
            ind.tsa_sideband_energy_ratio(parts.amplitudes, cfg.teeth),
            ind.sideband_amplitudes(parts.amplitudes, cfg.teeth, cfg.harmonics,
                                    cfg.n_sidebands)]


def cpu(fn) -> float:
    t0 = time.process_time()
    fn()
    return time.process_time() - t0


def main() -> None:
    cfg = ind.PipelineConfig()
    fs = int(cfg.sample_rate_hz)
    bs = cfg.block_size
    n_blocks = fs // bs
    print(f'signal: {fs} Hz, blocks of {bs} ({n_blocks} per second), shaft '
          f'{cfg.shaft_hz:.2f} Hz, window {cfg.window_revs} revolutions = '
          f'{cfg.window_samples} samples = {cfg.rolling_blocks} blocks, TSA '
          f'{cfg.points_per_rev} points/rev, lines {len(cfg.harmonics)} x '
          f'{2 * cfg.n_sidebands + 1}')

    for ripple, label in ((0.0, 'constant speed'), (0.02, '0.12 % speed ripple at 2 Hz')):
        x, theta = make_signal(cfg, 2.0, ripple)
        full = []
        for _ in range(REPEATS):
            pipe = ind.IndicatorPipeline(cfg)
            for xb, ab in blocks(x, theta, bs, 0, fs):          # warm-up second
                pipe.push(xb, ab)
            counts = []

            def run(pipe=pipe, counts=counts):
                for xb, ab in blocks(x, theta, bs, fs, 2 * fs):
                    counts.append(pipe.push(xb, ab).tsa_updated)
            full.append(cpu(run))
        med = statistics.median(full)
        print(f'full indicator set, 1 s of signal, {label} ({sum(counts)} TSA updates): CPU '
              f'{med * 1e3:.1f} ms (min {min(full) * 1e3:.1f} ms of {REPEATS}), '
              f'{med:.4f} x real time ({1 / med:.0f} x faster than real time)')

    # parts alone, same blocks (the rippled signal)
    seg = x[fs:2 * fs]
    win = x[:cfg.window_samples]
    table = ind.sideband_frequencies(cfg.mesh_hz, cfg.shaft_hz, cfg.harmonics,
                                     cfg.n_sidebands)
    lines = ind.LineAmplitudes(table, cfg.sample_rate_hz, cfg.window_samples)
    roll = ind.RollingMoments(cfg.rolling_blocks)
    tsa = ind.RollingTSA(cfg.points_per_rev, cfg.window_revs)
    spline = ind.RollingTSA(cfg.points_per_rev, cfg.window_revs, method='cubic', angle='shaft')
    for xb, ab in blocks(x, theta, bs, 0, fs):
        tsa.push(xb, ab)
        spline.push(xb, ab)
    sig = tsa.tsa().signal
    parts = {
        'block rms/kurtosis/crest': lambda: [
            (ind.rms(b), ind.kurtosis(b), ind.crest_factor(b))
            for b in seg.reshape(-1, bs)],
        'rolling moments (push)': lambda: [roll.push(b) for b in seg.reshape(-1, bs)],
        'flat-top lines (52 lines x 15360 samples)': lambda: [
            lines.amplitudes(win) for _ in range(n_blocks)],
        'TSA resampling (RollingTSA.push)': lambda: [
            tsa.push(xb, ab) for xb, ab in blocks(x, theta, bs, fs, 2 * fs)],
        'TSA resampling, interpolating spline': lambda: [
            spline.push(xb, ab) for xb, ab in blocks(x, theta, bs, fs, 2 * fs)],
        'TSA indicators, one update': lambda: tsa_indicators(cfg, sig),
        'line matrix rebuild (new speed)': lambda: ind.LineAmplitudes(
            table * 1.001, cfg.sample_rate_hz, cfg.window_samples),
    }
    medians = {}
    for name, fn in parts.items():
        times = []
        for _ in range(REPEATS):
            if name.startswith('TSA resampling'):
                for r in (tsa, spline):
                    r.reset()
                    for xb, ab in blocks(x, theta, bs, 0, fs):
                        r.push(xb, ab)
            times.append(cpu(fn))
        medians[name] = statistics.median(times)
        print(f'  {name:45s} {medians[name] * 1e3:8.2f} ms')
    ratio = (medians['TSA resampling (RollingTSA.push)']
             / medians['TSA resampling, interpolating spline'])
    print(f'  band-limited TSA resampling / interpolating spline: {ratio:.2f}')
    print(f'threads: OPENBLAS_NUM_THREADS={os.environ.get("OPENBLAS_NUM_THREADS", "unset")}, '
          f'CPUs {os.cpu_count()}')


if __name__ == '__main__':
    main()
