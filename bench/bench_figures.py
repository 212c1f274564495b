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
Benchmark: ``gear-vib figures`` on one core, against ``gear-vib stiffness --table3``.

    python bench/bench_figures.py [--repeat 2]

Runs the whole command as a user does (a fresh process, pinned to one CPU with
``os.sched_setaffinity`` where the system has it, BLAS threads pinned to 1) into a
temporary directory, ``--repeat`` times, alternating with the baseline
``gear-vib stiffness --table3`` (interpreter start, imports and six stiffness models) run
the same way.  Prints the wall-clock and CPU time (user + system of the child) of each run
and the ratio of the two commands' CPU times.  Exits with code 1 when a figures run takes
more than 120 s of CPU (the limit the command is held to).
"""
import argparse
import os
from pathlib import Path
import resource
import subprocess
import sys
import tempfile
import time

LIMIT_S = 120.0
ROOT = Path(__file__).resolve().parents[1]


def _pin():
    if hasattr(os, 'sched_setaffinity'):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})


def run(args):
    """Return (wall s, CPU s) of one ``gear-vib`` run in a fresh process on one core."""
    env = dict(os.environ, OMP_NUM_THREADS='1', OPENBLAS_NUM_THREADS='1', MKL_NUM_THREADS='1',
               PYTHONPATH=str(ROOT))
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    subprocess.run([sys.executable, '-m', 'gear_vib_sim.apps.cli', *args], cwd=ROOT, env=env,
                   check=True, stdout=subprocess.DEVNULL, preexec_fn=_pin)
    wall = time.perf_counter() - t
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--repeat', type=int, default=2)
    args = parser.parse_args()
    figures, baseline = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.repeat):
            baseline.append(run(['stiffness', '--table3']))
            figures.append(run(['figures', '--out', str(Path(tmp) / f'run{i}'), '--quiet']))
            print(f'run {i + 1}: figures {figures[-1][0]:6.1f} s wall {figures[-1][1]:6.1f} s '
                  f'CPU   baseline {baseline[-1][0]:5.1f} s wall {baseline[-1][1]:5.1f} s CPU   '
                  f'ratio (CPU) {figures[-1][1] / baseline[-1][1]:5.1f}', flush=True)
    worst = max(cpu for _, cpu in figures)
    print(f'gear-vib figures on one core: best {min(c for _, c in figures):.1f} s, worst '
          f'{worst:.1f} s of CPU (limit {LIMIT_S:g} s); '
          f'{min(f[1] / b[1] for f, b in zip(figures, baseline)):.1f}-'
          f'{max(f[1] / b[1] for f, b in zip(figures, baseline)):.1f}x the baseline')
    return 1 if worst > LIMIT_S else 0


if __name__ == '__main__':
    sys.exit(main())
