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
Run the parameter fuzz of ``test/test_fuzz.py`` at core level; report diverging stepping.

    python bench/fuzz_stepping.py [--seeds 1-20] [--updates 250] [--out found.json]

The updates are drawn as the ROS fuzz draws them (valid, boundary, invalid, wrongly typed,
joint and atomic ones), each checked as the simulator node's on-set callback checks it
(``check_changes``, ``check_consistency``, ``check_channels``, ``check_buildable``); the
accepted ones are applied cumulatively to a core :class:`Simulator` (several coalesced
into one build at random, as the node's pending changes are), a build refused by the
model itself is set back, and a finished speed profile ends at its last speed as the node
ends it.  Between two updates the simulator runs a random 0.05-1 s.  Every
``UnstableModel`` of a stepped stream is printed with the full parameter set and the
updates since the last one, and written to ``--out`` as JSON.
"""
import argparse
import json
import math
import os
from pathlib import Path
import random
import sys
import time

os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')      # as the nodes run it
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

# E402: these imports need the sys.path entry and the environment set above.
from gear_vib_sim.physics.equations import CHANNELS  # noqa: E402
from gear_vib_sim.physics.params import ALL_SPECS, ParameterError, SPECS  # noqa: E402
from gear_vib_sim.physics.propagation import UnstableModel  # noqa: E402
from gear_vib_sim.physics.simulator import Simulator  # noqa: E402
from gear_vib_sim.physics.validation import (check_buildable, check_channels,  # noqa: E402
                                             check_consistency)

# the updates are drawn by the ROS fuzz's own functions (the same rng sequence per seed)
sys.path.insert(0, str(ROOT / 'test'))
from test_fuzz import _update, FUZZED  # noqa: E402,I100


def _coerce(name, value):
    """Coerce as the node's pre-set callback: an int for a float, a whole float for an int."""
    kind = ALL_SPECS[name].kind
    if kind is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if (kind is int and isinstance(value, float) and math.isfinite(value)
            and value.is_integer()):
        return int(value)
    return value


def _check(values, changes):
    """Check ``changes`` against ``values`` as the node's on-set callback; ParameterError."""
    from gear_vib_sim.physics.params import check_value
    checked = {k: check_value(k, _coerce(k, v)) for k, v in changes.items()}
    new = {**values, **checked}
    check_consistency(new, set(checked))
    if 'channels' in checked:
        check_channels(checked['channels'], CHANNELS)
    check_buildable(new, set(checked), len(new['channels']) + 2)
    return checked


class Run:
    """One seed: the node's values, the simulator, the pending changes."""

    def __init__(self, seed, verbose=False, budget=None):
        self.rng = random.Random(seed)              # the updates: as test_fuzz draws them
        self.timing = random.Random(seed + 7919)    # coalescing and run times
        self.told = None                            # the accepted values, as test_fuzz keeps
        self.seed = seed
        self.values = {k: (list(s.default) if isinstance(s.default, list) else s.default)
                       for k, s in ALL_SPECS.items()}
        if budget is not None:
            self.values['build_memory_mb'], self.values['build_time_s'] = budget
        self.sim = Simulator({k: self.values[k] for k in SPECS},
                             channels=['pinion_angle', *self.values['channels']],
                             build_memory_mb=self.values['build_memory_mb'],
                             build_time_s=self.values['build_time_s'])
        self.pending = {}
        self.history = []
        self.found = []
        self.stepped_s = 0.0
        self.verbose = verbose
        self.wall_limit_s = 3.0
        self.slow_told = False
        self.snaps = []          # (block start sample, its state, the profile, n0) per chunk

    def state(self):
        if self.told is None:
            self.told = {n: self.values[n] for n in FUZZED}
        return self.told

    def apply_pending(self):
        if not self.pending:
            return
        changes, self.pending = self.pending, {}
        channels = changes.pop('__channels__', None)
        try:
            prepared = self.sim.prepare(changes, None, None if channels is None
                                        else ['pinion_angle', *channels])
            self.sim.apply(prepared)
            self.history.append(('applied', dict(changes, **(
                {'channels': channels} if channels else {}))))
        except ParameterError as err:        # set back to the values in use
            self.history.append(('refused', str(err)[:200]))
            now = self.sim.params
            for k in changes:
                self.values[k] = now[k]
            if channels is not None:
                self.values['channels'] = [c for c in self.sim.channels
                                           if c not in ('time_s', 'pinion_angle')]

    def set_parameters(self, changes, atomic):
        groups = [changes] if atomic else [{k: v} for k, v in changes.items()]
        for g in groups:
            try:
                checked = _check(self.values, g)
            except ParameterError:
                continue
            self.values.update(checked)
            self.state().update(g)
            for k, v in checked.items():
                if k in SPECS:
                    self.pending[k] = v
                elif k == 'channels':
                    self.pending['__channels__'] = list(v)

    def end_profile(self):
        sim = self.sim
        if not sim.profile_done or 'speed_profile' in self.pending:
            return
        change = {'speed_profile': [], 'pinion_speed_rpm': float(sim.profile_end_rpm)}
        try:
            checked = _check(self.values, change)
        except ParameterError:
            return
        self.values.update(checked)
        self.pending.update(checked)
        self.apply_pending()

    def run_for(self, seconds):
        sim = self.sim
        n_total = int(seconds * sim.sample_rate)
        chunk = int(0.02 * sim.sample_rate)
        done = 0
        t_wall = time.perf_counter()
        while done < n_total:
            if time.perf_counter() - t_wall > self.wall_limit_s:
                if not self.slow_told:         # slower than real time: say so once
                    self.slow_told = True
                    print(f'  seed {self.seed}: slow stepping, {json.dumps(sim.params)}',
                          flush=True)
                break
            if not sim.stepping:
                sim.step(n_total - done)      # a table cannot diverge: no need to chunk
                break
            st = sim._stream
            self.snaps.append((st._k, st._z.tolist(), st.profile.t_start, st.profile.rpm_start,
                               st.profile.points, st.profile.phi_start, st.n0))
            del self.snaps[:-400]
            try:
                sim.step(chunk)
            except UnstableModel as err:
                self.report(err)
                return
            done += chunk
            self.stepped_s += chunk / sim.sample_rate
            self.end_profile()

    def report(self, err):
        sim = self.sim
        plan = sim.model.plan
        rec = {'seed': self.seed, 'error': str(err), 't': sim.time_s,
               'plan': f'{plan.path}: {plan.reason}', 'substeps': sim.model.substeps,
               'values': sim.params, 'history': self.history[-12:], 'snaps': self.snaps[:]}
        self.found.append(rec)
        print(json.dumps({k: v for k, v in rec.items() if k != 'snaps'}, default=str),
              flush=True)
        self.history.append(('diverged', str(err)))

    def go(self, updates):
        for i in range(updates):
            t = time.perf_counter()
            kind, change = _update(self.rng, self.state())
            atomic = kind == 'atomic' or len(change) > 1 and self.rng.random() < 0.5
            self.set_parameters(change, atomic)
            if self.pending and self.timing.random() < 0.6:
                self.apply_pending()
            self.run_for(self.timing.uniform(0.05, 1.0))
            took = time.perf_counter() - t
            if took > 5.0 or self.verbose:
                plan = self.sim.model.plan
                print(f'  seed {self.seed} update {i} {kind} {str(change)[:120]}: {took:.1f} s'
                      f' ({plan.path}, {plan.substeps} substeps)', flush=True)
        self.apply_pending()
        self.run_for(2.0)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    ap.add_argument('--seeds', default='1-10', help='a range a-b or a list a,b,c')
    ap.add_argument('--updates', type=int, default=250)
    ap.add_argument('--out', default='')
    ap.add_argument('--stepping', action='store_true',
                    help='build budgets at their minimum: (nearly) every model is stepped')
    ap.add_argument('--verbose', action='store_true')
    ap.add_argument('--wall-limit', type=float, default=3.0,
                    help='wall seconds of stepping per update at most')
    args = ap.parse_args()
    if '-' in args.seeds:
        a, b = args.seeds.split('-')
        seeds = range(int(a), int(b) + 1)
    else:
        seeds = [int(s) for s in args.seeds.split(',')]
    found = []
    for seed in seeds:
        t = time.perf_counter()
        run = Run(seed, args.verbose, (16.0, 0.1) if args.stepping else None)
        run.wall_limit_s = args.wall_limit
        try:
            run.go(args.updates)
        except Exception as err:            # noqa: BLE001 - report and go on
            print(f'seed {seed}: {err!r}', flush=True)
        found += run.found
        if args.out:
            Path(args.out).write_text(json.dumps(found, default=str))
        print(f'seed {seed}: {len(run.found)} diverged, {run.stepped_s:.1f} s stepped, '
              f'{time.perf_counter() - t:.0f} s wall', flush=True)
    if args.out:
        Path(args.out).write_text(json.dumps(found, default=str, indent=1))
    print(f'{len(found)} diverged in {len(seeds)} seeds')


if __name__ == '__main__':
    main()
