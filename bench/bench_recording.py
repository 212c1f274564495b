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
Benchmark: ``gear-vib simulate`` to disk, whole process, against the .npz baseline.

    python bench/bench_recording.py [--minutes 1,10] [--npz-minutes 1]

Runs each case in its own process (imports, model build and file writing included) with
the simulator node's 8 default channels (plus time_s and pinion_angle) at 51.2 kHz and
2000 rpm, and prints simulated seconds per wall second (x real time), peak RSS and the
size on disk, side by side with the ``.npz`` baseline (the whole run held in memory, so
it runs only for the shorter durations).  Cases: a ROS 2 bag (MCAP), an HDF5 file in
float32, and both written from one run.
"""
import argparse
from pathlib import Path
import subprocess
import sys
import tempfile
import time

ROOT = Path(__file__).resolve().parents[1]
PEAK = ('import resource, sys\nfrom gear_vib_sim.apps.cli import main\nrc = main(sys.argv[1:])\n'
        "print('PEAK_KB', resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)\nsys.exit(rc)\n")


def size_of(path: Path) -> int:
    return sum(p.stat().st_size for p in path.rglob('*')) if path.is_dir() else \
        path.stat().st_size


def run_case(outs, seconds: float, extra=()) -> tuple[float, float, int]:
    """Return (x real time, peak RSS MB, bytes on disk) of one simulate run."""
    args = ['simulate', '--duration', str(seconds), '--quiet', *extra]
    for o in outs:
        args += ['--out', str(o)]
    t = time.monotonic()
    proc = subprocess.run([sys.executable, '-c', PEAK, *args], cwd=ROOT, capture_output=True,
                          text=True, check=True)
    wall = time.monotonic() - t
    peak = int(proc.stdout.split('PEAK_KB')[1]) / 1024
    return seconds / wall, peak, sum(size_of(o) for o in outs)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--minutes', default='1,10', help='simulated minutes, comma separated')
    ap.add_argument('--npz-minutes', default='1', help='durations for the .npz baseline')
    args = ap.parse_args()
    minutes = [float(m) for m in args.minutes.split(',')]
    npz_minutes = {float(m) for m in args.npz_minutes.split(',') if m}
    print(f"{'case':22s} {'minutes':>7s} {'x real time':>11s} {'peak RSS MB':>11s} "
          f"{'disk MB':>8s}")
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        for m in minutes:
            cases = [('bag (MCAP)', [d / f'bag{m}'], ()),
                     ('HDF5 float32', [d / f'{m}.h5'], ('--dtype', 'float32')),
                     ('bag + HDF5 float32', [d / f'both{m}', d / f'both{m}.h5'],
                      ('--dtype', 'float32'))]
            if m in npz_minutes:
                cases.insert(0, ('.npz (baseline)', [d / f'{m}.npz'],
                                 ('--channels', 'pinion_x_accel,pinion_y_accel,gear_x_accel,'
                                  'gear_y_accel,pinion_x_disp,pinion_y_disp,gear_x_disp,'
                                  'gear_y_disp')))
            for name, outs, extra in cases:
                xrt, peak, size = run_case(outs, 60 * m, extra)
                print(f'{name:22s} {m:7g} {xrt:11.1f} {peak:11.0f} {size / 1e6:8.0f}',
                      flush=True)
                for o in outs:
                    subprocess.run(['rm', '-rf', str(o)], check=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
