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
Cost of a full garbage collection in a packed fleet process, before and after the freeze.

    python bench/bench_gc.py --gearboxes 16

Builds the nodes of ``--gearboxes`` gearboxes of bench_fleet.py's fleet in this process,
as one packed part does before it spins (:meth:`gear_vib_sim.ros.fleet.FleetProcess.add`),
then times ``gc.collect(2)`` (best of 5) with the objects alive at that point tracked,
and again after :func:`gear_vib_sim.ros.process.freeze_startup_objects`.  Prints the
number of objects the collector tracks and the two times.
"""
from __future__ import annotations

import argparse
import gc
import os
from pathlib import Path
import sys
import time

BENCH = Path(__file__).resolve().parent
sys.path.insert(0, str(BENCH))
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

# E402: bench_fleet sets sys.path and the environment (ROS_DOMAIN_ID, BLAS threads).
from bench_fleet import fleet_description  # noqa: E402
import rclpy  # noqa: E402


def full_collection_s(repeat: int = 5) -> float:
    """Return the best time of ``repeat`` full collections."""
    best = float('inf')
    for _ in range(repeat):
        t = time.perf_counter()
        gc.collect(2)
        best = min(best, time.perf_counter() - t)
    return best


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--gearboxes', type=int, default=16)
    args = ap.parse_args()
    from gear_vib_sim.ros.fleet import FleetProcess
    from gear_vib_sim.ros.fleet_config import parse_fleet
    from gear_vib_sim.ros.process import freeze_startup_objects
    rclpy.init()
    fleet = FleetProcess()
    try:
        fleet.add(parse_fleet(fleet_description(args.gearboxes)).gearboxes)
        tracked = len(gc.get_objects())
        before = full_collection_s()
        frozen = freeze_startup_objects()
        after = full_collection_s()
        print(f'bench_gc: {args.gearboxes} gearboxes in one process: {tracked} objects '
              f'tracked; a full collection {before * 1e3:.1f} ms; after the freeze '
              f'({frozen} frozen, {len(gc.get_objects())} tracked) {after * 1e3:.2f} ms')
    finally:
        fleet.destroy()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
