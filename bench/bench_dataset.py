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
Benchmark: a 40-run ``gear-vib dataset`` sweep on a 2-worker LocalCluster against serial.

    python bench/bench_dataset.py [--duration 1.0] [--workers 2]

Writes one spec of 40 runs (5 cracks x 2 speeds x 4 seeded draws of noise seed and load;
the simulator node's 8 channels at 51.2 kHz, HDF5 in float32) and runs it twice in the
same invocation, each time as a user would, the whole ``gear-vib dataset`` process timed:
serially (``--workers 0``, the baseline) and on a LocalCluster of ``--workers`` worker
processes.  Prints per sweep the wall time and the speed-up, the CPU seconds of the whole
process tree, the mean wall and CPU seconds of one run where it ran (the manifest's
``elapsed_s`` and ``cpu_s``), and two overheads per run: the CPU seconds the sweep spends
beyond its runs (process and cluster start-up, imports, scheduling) and the core-seconds
it holds beyond them (the same plus cores idle while the last runs end), each divided by
the number of runs.  Checks that both sweeps wrote the same bytes.
"""
import argparse
import hashlib
import os
from pathlib import Path
import resource
import subprocess
import sys
import tempfile
import time

import pyarrow.parquet as pq
import yaml

ROOT = Path(__file__).resolve().parents[1]


def spec(duration_s: float) -> dict:
    return {
        'name': 'bench', 'seed': 1, 'formats': ['h5'], 'dtype': 'float32',
        'params': {'duration_s': duration_s, 'noise_accel_mps2': 5.0},
        'grid': {'crack_length_m,crack_depth_m': [[0.0, 0.0], [0.005, 0.001], [0.01, 0.001],
                                                  [0.02, 0.001], [0.02, 0.0015]],
                 'pinion_speed_rpm': [2000.0, 3000.0]},
        'random': {'draws': 4, 'params': {'noise_seed': {'integers': [0, 2**31 - 1]},
                                          'load_torque_nm': {'uniform': [40.0, 80.0]}}},
    }


def sweep(spec_path: Path, out: Path, workers: int) -> dict:
    """Run one whole gear-vib dataset process; return its times (see the module docstring)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.monotonic()
    subprocess.run([sys.executable, '-m', 'gear_vib_sim.apps.cli', 'dataset', str(spec_path),
                    '--out', str(out), '--workers', str(workers), '--quiet'], cwd=ROOT,
                   check=True, env=dict(os.environ, PYTHONPATH=str(ROOT)))
    wall = time.monotonic() - t
    after = resource.getrusage(resource.RUSAGE_CHILDREN)    # the workers are waited for
    rows = pq.read_table(out / 'manifest.parquet').to_pylist()
    assert all(r['status'] == 'ok' for r in rows)
    return {'wall': wall, 'runs': len(rows),
            'cpu': after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime,
            'run_wall': sum(r['elapsed_s'] for r in rows),
            'run_cpu': sum(r['cpu_s'] for r in rows)}


def digest(out: Path) -> str:
    h = hashlib.sha256()
    for p in sorted((out / 'runs').glob('*.h5')):
        h.update(p.read_bytes())
    return h.hexdigest()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--duration', type=float, default=1.0, help='simulated s per run')
    ap.add_argument('--workers', type=int, default=2, help='worker processes (default 2)')
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        path = d / 'bench.yaml'
        path.write_text(yaml.safe_dump(spec(args.duration), sort_keys=False))
        serial = sweep(path, d / 'serial', 0)
        cluster = sweep(path, d / 'cluster', args.workers)
        same = digest(d / 'serial') == digest(d / 'cluster')
    n = serial['runs']
    print(f'{n} runs of {args.duration:g} simulated s, 8 channels at 51.2 kHz, HDF5 float32')
    print(f"{'sweep':26s} {'wall s':>6s} {'speed-up':>8s} {'CPU s':>6s} {'run wall s':>10s} "
          f"{'run CPU s':>9s} {'overhead CPU s/run':>18s} {'core-s/run':>10s}")
    for name, r, cores in (('serial (--workers 0)', serial, 1),
                           (f'LocalCluster, {args.workers} workers', cluster, args.workers)):
        print(f"{name:26s} {r['wall']:6.1f} {serial['wall'] / r['wall']:8.2f} "
              f"{r['cpu']:6.1f} {r['run_wall'] / n:10.3f} {r['run_cpu'] / n:9.3f} "
              f"{(r['cpu'] - r['run_cpu']) / n:18.3f} "
              f"{(cores * r['wall'] - r['run_wall']) / n:10.3f}")
    print(f'same bytes in both: {same}')
    return 0 if same else 1


if __name__ == '__main__':
    sys.exit(main())
