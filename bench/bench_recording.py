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
                                    [--baseline-tree DIR] [--repeat N]
    python bench/bench_recording.py --deflate

Runs each case in its own process (imports, model build and file writing included) with
the simulator node's 8 default channels (plus time_s and pinion_angle) at 51.2 kHz and
2000 rpm, and prints simulated seconds per wall second (x real time), simulated seconds
per CPU second of the process (x real time per core: user + system time, which the other
work on a shared machine inflates far less than the wall time), peak RSS and the size on
disk, side by side with the ``.npz`` baseline (the whole run held in memory, so it runs
only for the shorter durations).  Cases: a ROS 2 bag (MCAP), an HDF5 file in float32, and
both written from one run.

With ``--baseline-tree DIR`` (another checkout of the package, e.g. a ``git worktree``
of an older commit) each case runs from that tree and from this one alternately,
``--repeat`` times each, with the same interpreter and invocation; the medians are
printed with their ratio (this tree over the baseline).

With ``--deflate``: the HDF5 writer's compression choice, one simulated second of the
same channels (float32, ``time_s`` and ``pinion_angle`` float64) shuffled as HDF5 does,
deflated by zlib and ISA-L at their fast levels, without and with measurement noise:
CPU ms per simulated second (best of 5) and bytes per simulated second.
"""
import argparse
import os
from pathlib import Path
import resource
import statistics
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


def run_case(tree: Path, outs, seconds: float, extra=()) -> tuple[float, float, float, int]:
    """Return (x real time, x real time per CPU s, peak RSS MB, bytes on disk) of one run."""
    args = ['simulate', '--duration', str(seconds), '--quiet', *extra]
    for o in outs:
        args += ['--out', str(o)]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.monotonic()
    proc = subprocess.run([sys.executable, '-c', PEAK, *args], cwd=tree, capture_output=True,
                          text=True, check=True, env=dict(os.environ, PYTHONPATH=str(tree)))
    wall = time.monotonic() - t
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    peak = int(proc.stdout.split('PEAK_KB')[1]) / 1024
    size = sum(size_of(o) for o in outs)
    for o in outs:
        subprocess.run(['rm', '-rf', str(o)], check=True)
    return seconds / wall, seconds / cpu, peak, size


def cases(d: Path, m: float, npz: bool):
    """Return the (name, outputs, extra arguments) of the cases of m simulated minutes."""
    out = [('bag (MCAP)', [d / f'bag{m}'], ()),
           ('HDF5 float32', [d / f'{m}.h5'], ('--dtype', 'float32')),
           ('bag + HDF5 float32', [d / f'both{m}', d / f'both{m}.h5'],
            ('--dtype', 'float32'))]
    if npz:
        out.insert(0, ('.npz (baseline)', [d / f'{m}.npz'],
                       ('--channels', 'pinion_x_accel,pinion_y_accel,gear_x_accel,'
                        'gear_y_accel,pinion_x_disp,pinion_y_disp,gear_x_disp,gear_y_disp')))
    return out


def deflate_table() -> None:
    """Print the deflate speed and size of one simulated second (``--deflate``)."""
    import zlib

    import numpy as np

    from gear_vib_sim.apps.hdf5 import encode_chunk
    from gear_vib_sim.physics.params import DEFAULT_CHANNELS, resolve
    from gear_vib_sim.physics.simulator import Simulator
    coders = [('zlib', zlib.compress, lv) for lv in (1, 2, 6)]
    try:
        from isal import isal_zlib
        coders += [('isal', isal_zlib.compress, lv) for lv in (0, 1, 2, 3)]
    except ImportError:
        print('(isal is not installed: zlib only)')
    print(f"{'noise m/s^2':>11s} {'deflate':>8s} {'level':>5s} {'CPU ms/s':>8s} "
          f"{'MB/s':>6s}")
    for noise in (0.0, 3.0):
        sim = Simulator(resolve({'noise_accel_mps2': noise}),
                        channels=['time_s', 'pinion_angle', *DEFAULT_CHANNELS])
        block = sim.step(int(sim.sample_rate))
        cols = [v.astype(np.float64 if c in ('time_s', 'pinion_angle') else np.float32)
                for c, v in block.items()]
        print(f"{noise:11g} {'none':>8s} {'':>5s} {'':>8s} "
              f'{sum(c.nbytes for c in cols) / 1e6:6.3f}')
        for name, fn, level in coders:
            best, size = float('inf'), 0
            for _ in range(5):
                t = time.process_time()
                size = sum(len(encode_chunk(c, lambda raw: fn(raw, level))) for c in cols)
                best = min(best, time.process_time() - t)
            print(f'{noise:11g} {name:>8s} {level:5d} {best * 1e3:8.1f} {size / 1e6:6.3f}')


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--minutes', default='1,10', help='simulated minutes, comma separated')
    ap.add_argument('--npz-minutes', default='1', help='durations for the .npz baseline')
    ap.add_argument('--baseline-tree', type=Path, default=None, metavar='DIR',
                    help='another checkout of the package to run side by side')
    ap.add_argument('--repeat', type=int, default=1, metavar='N',
                    help='runs of each case (and tree), medians printed (default 1)')
    ap.add_argument('--deflate', action='store_true',
                    help="print the HDF5 writer's deflate choices instead")
    args = ap.parse_args()
    if args.deflate:
        deflate_table()
        return 0
    minutes = [float(m) for m in args.minutes.split(',')]
    npz_minutes = {float(m) for m in args.npz_minutes.split(',') if m}
    trees = [('this', ROOT)]
    if args.baseline_tree is not None:
        trees.insert(0, ('baseline', args.baseline_tree.resolve()))
    print(f"{'case':22s} {'tree':8s} {'minutes':>7s} {'x real time':>11s} {'per CPU s':>9s} "
          f"{'peak RSS MB':>11s} {'disk MB':>8s}")
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        for m in minutes:
            for name, outs, extra in cases(d, m, m in npz_minutes):
                runs = {t: [] for t, _ in trees}
                for _ in range(max(1, args.repeat)):
                    for t, tree in trees:          # alternating: the same load on both
                        runs[t].append(run_case(tree, outs, 60 * m, extra))
                med = {}
                for t, _ in trees:
                    xrt, xcpu, peak, size = (statistics.median(v) for v in zip(*runs[t]))
                    med[t] = (xrt, xcpu)
                    print(f'{name:22s} {t:8s} {m:7g} {xrt:11.1f} {xcpu:9.1f} {peak:11.0f} '
                          f'{size / 1e6:8.0f}', flush=True)
                if len(trees) > 1:
                    print(f"{name:22s} {'ratio':8s} {m:7g} "
                          f"{med['this'][0] / med['baseline'][0]:10.2f}x "
                          f"{med['this'][1] / med['baseline'][1]:8.2f}x", flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
