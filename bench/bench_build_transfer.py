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
Time for a built model to come back from the build worker while the node's Python is busy.

    python bench/bench_build_transfer.py [--mb 64,256] [--repeat 3]

A result of ``--mb`` megabytes (a float64 array, as a tabulated model holds) is computed in
a worker process and returned, while a thread of this process runs pure Python without
pause (as a simulator's producer thread does at high speeds).  Side by side: through the
pool's pipe (a ProcessPoolExecutor's result, the baseline) and through
:class:`gear_vib_sim.ros.build_worker.BuildWorker` (a file for results over 1 MB).  Prints
the median wall time of each and their ratio.
"""
from __future__ import annotations

import argparse
from concurrent.futures import ProcessPoolExecutor
import multiprocessing
from pathlib import Path
import statistics
import sys
import threading
import time

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from gear_vib_sim.ros.build_worker import BuildWorker  # noqa: E402
import numpy as np  # noqa: E402


def make(mb: int) -> np.ndarray:
    """Return an array of ``mb`` megabytes."""
    return np.ones(mb * (1 << 20) // 8)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--mb', default='64,256', help='result sizes, MB (default 64,256)')
    ap.add_argument('--repeat', type=int, default=3, help='runs of each (default 3)')
    args = ap.parse_args()
    stop = threading.Event()

    def busy() -> None:          # pure Python: takes the interpreter lock back each 5 ms
        x = 0
        while not stop.is_set():
            x += 1
    pool = ProcessPoolExecutor(1, mp_context=multiprocessing.get_context('spawn'))
    worker = BuildWorker()
    pool.submit(make, 1).result()
    worker.run(make, 1)
    thread = threading.Thread(target=busy, daemon=True)
    thread.start()
    try:
        for mb in [int(v) for v in args.mb.split(',')]:
            pipe, file = [], []
            for _ in range(args.repeat):
                t = time.perf_counter()
                pool.submit(make, mb).result()
                pipe.append(time.perf_counter() - t)
                t = time.perf_counter()
                worker.run(make, mb)
                file.append(time.perf_counter() - t)
            p, f = statistics.median(pipe), statistics.median(file)
            print(f'{mb:4d} MB with a busy thread: through the pipe {p:6.2f} s, '
                  f'BuildWorker {f:5.2f} s, ratio {p / f:5.1f} (median of {args.repeat})',
                  flush=True)
    finally:
        stop.set()
        thread.join()
        worker.close()
        pool.shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
