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
A seeded fuzz of parameter updates against a running simulator node (real DDS).

Valid, boundary, out-of-range, non-finite, wrongly typed and jointly invalid updates, one
by one and atomically, to a node whose process tree has a memory cap.  What must hold: the
node never dies, every call is answered, nothing accepted fails to build, the stream goes
on without a lost sample, and in the end ``get_parameters`` and ``fault_state`` tell what
was accepted.  ``bench/bench_robustness.py`` runs the same fuzz longer.
"""
import math
import os
import random
import time

from gear_vib_sim.physics.params import ALL_SPECS
import numpy as np
import pytest
from rcl_interfaces.msg import ParameterEvent
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.qos import qos_profile_parameter_events as PARAMETER_EVENTS

from rosutil import (block_of, doubles, from_value, LATCHED, NodeProcess, Probe,
                     tree_rss_bytes)

pytestmark = pytest.mark.timeout(600)
RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                      history=HistoryPolicy.KEEP_LAST)
NS = '/t_fuzz'
NODE = f'{NS}/simulator'
UPDATES = int(os.environ.get('GEAR_VIB_FUZZ_UPDATES', '250'))
SEED = int(os.environ.get('GEAR_VIB_FUZZ_SEED', '20261215'))
MEMORY_CAP = 3 << 30              # RLIMIT_DATA of the node and its worker
RSS_LIMIT = 1.5e9                 # the tree's resident memory, sampled
# the parameters fuzzed: the model's and the simulator's run-time ones, except the pacing
# ones (they set how much CPU the test itself needs) and the crack growth (it changes the
# crack by itself)
SKIP = {'real_time_factor', 'publish_period_s', 'produce_ahead_s', 'fault_state_period_s',
        'crack_growth_rate_mps', 'crack_depth_growth_rate_mps', 'crack_growth_step_s',
        'build_memory_mb', 'build_time_s', 'reliable', 'sample_rate_hz'}
FUZZED = [n for n, s in ALL_SPECS.items() if n not in SKIP]
FAULT_FIELDS = ('crack_length_m', 'crack_depth_m', 'crack_depth_end_m', 'crack_angle_deg',
                'cracked_tooth', 'pinion_speed_rpm', 'load_torque_nm', 'face_width_m',
                'pinion_teeth', 'gear_teeth')
CHANNEL_SETS = [['pinion_y_accel'], ['pinion_y_accel', 'gear_y_accel', 'pinion_y_disp'],
                ['pinion_x_accel', 'pinion_y_accel', 'gear_x_accel', 'gear_y_accel',
                 'pinion_x_disp', 'pinion_y_disp', 'gear_x_disp', 'gear_y_disp']]


def _valid(rng, name, state):
    spec = ALL_SPECS[name]
    if name == 'channels':
        return rng.choice(CHANNEL_SETS)
    if name == 'speed_profile':
        return doubles(*rng.choice([[], [0.5, rng.uniform(200, 3000)],
                                    [0.0, rng.uniform(1, 50), 0.6, rng.uniform(100, 2500)]]))
    if spec.choices:
        return rng.choice(spec.choices)
    if spec.kind is bool:
        return rng.random() < 0.5
    lo, hi = spec.low, spec.high
    if spec.kind is int:
        near = state[name]                       # mostly near the current value
        return int(min(hi, max(lo, near + rng.randint(-5, 5))))
    if name.startswith('crack_') and name.endswith('_m'):
        return rng.choice([0.0, rng.uniform(0.0, 2e-3), rng.uniform(0.0, 0.02)])
    if lo > 0 and hi / lo > 100:                 # wide ranges: log-uniform around the value
        x = math.log(state[name]) + rng.gauss(0.0, 1.5)
        return float(min(hi, max(lo, math.exp(x))))
    return rng.uniform(lo, hi)


def _update(rng, state):
    """Return (kind, {name: value}) of one random update."""
    kind = rng.choices(['valid', 'boundary', 'invalid', 'type', 'joint', 'atomic'],
                       [40, 10, 15, 10, 10, 15])[0]
    name = rng.choice(FUZZED)
    spec = ALL_SPECS[name]
    if kind == 'valid':
        return kind, {name: _valid(rng, name, state)}
    if kind == 'boundary' and spec.low is not None:
        return kind, {name: rng.choice([spec.low, spec.high])}
    if kind in ('boundary', 'invalid'):
        if spec.low is not None and spec.kind is float:
            bad = rng.choice([spec.low - abs(spec.low) * 0.5 - 1e-3, spec.high * 10.0 + 1.0,
                              float('nan'), float('inf'), -float('inf')])
        elif spec.kind is int and spec.low is not None:
            bad = rng.choice([spec.low - 1, spec.high + 1])
        elif name == 'channels':
            bad = rng.choice([['bogus'], [], ['time_s'], ['pinion_angle', 'pinion_y_accel'],
                              ['pinion_y_accel', 'pinion_y_accel']])
        elif name == 'speed_profile':
            bad = doubles(*rng.choice([[1.0], [1.0, 100.0, 0.5, 200.0], [-1.0, 100.0],
                                       [1.0, 0.5], [1.0, 50000.0], [float('nan'), 10.0]]))
        else:
            bad = 'nonsense'
        return 'invalid', {name: bad}
    if kind == 'type':
        wrong = {float: ['12', True, [1.0, 2.0]], int: [2.5, 'x', False],
                 str: [3.0, 7], bool: ['yes', 1.0], list: [1.5, 'pinion_y_accel']}
        return kind, {name: rng.choice(wrong.get(spec.kind, ['x']))}
    if kind == 'joint':
        return kind, rng.choice([
            {'crack_length_m': state['face_width_m'] + 0.005, 'crack_depth_m': 1e-3},
            {'crack_depth_end_m': state['crack_depth_m'] + 1e-3},
            {'face_width_m': max(1e-4, state['crack_length_m'] - 1e-3)},
            {'anti_alias_cutoff_hz': 30000.0},
            {'pinion_teeth': 200, 'cracked_tooth': 250},
            {'pinion_bore_radius_m': 0.5},
        ])
    # atomic: two or three valid values at once
    names = rng.sample(FUZZED, rng.randint(2, 3))
    return kind, {n: _valid(rng, n, state) for n in names}


def _last_told(events, name, default):
    """Return the last value of parameter ``name`` in the node's parameter events."""
    value = default
    for ev in events:
        if ev.node == NODE:
            for p in [*ev.new_parameters, *ev.changed_parameters]:
                if p.name == name:
                    value = _plain_event(p.value)
    return value


def _speed_told(events, state):
    """
    Return the speed the node's parameter events say the stream runs at, rpm.

    pinion_speed_rpm, or the end of a speed profile still set (a profile whose end speed
    could not be built is held at its end).
    """
    profile = _last_told(events, 'speed_profile', state['speed_profile'])
    return profile[-1] if profile else _last_told(events, 'pinion_speed_rpm',
                                                  state['pinion_speed_rpm'])


def _plain_event(v):
    value = from_value(v)
    return list(value) if isinstance(value, (list, tuple)) or hasattr(value, 'tolist') \
        else value


def _plain(v):
    return list(v.double_array_value) if hasattr(v, 'double_array_value') else v


def _same(a, b):
    if isinstance(a, float) and isinstance(b, float):
        return a == b or (math.isnan(a) and math.isnan(b))
    return a == b


def _report(faults, events, state, node):
    """Return the failure text of the settling check: what was told, and the node's log."""
    last = fields(faults[-1])
    told = _speed_told(events, state)
    return (f"fault_state: build_pending {last['build_pending']}, pinion_speed_rpm "
            f"{last['pinion_speed_rpm']!r}; parameter events: pinion_speed_rpm {told!r}\n"
            f"the node's log (end):\n{node.err()[-6000:]}")


def test_fuzzed_parameter_updates_never_break_the_node():
    rng = random.Random(SEED)
    probe = Probe('fuzz_probe')
    node = NodeProcess('simulator_node', '-r', f'__ns:={NS}', '-p', 'reliable:=true',
                       data_limit_bytes=MEMORY_CAP)
    try:
        events = probe.listen('/parameter_events', PARAMETER_EVENTS, ParameterEvent)
        vib = probe.listen(f'{NS}/vibration', RELIABLE)
        faults = probe.listen(f'{NS}/fault_state', LATCHED)
        assert probe.spin_until(lambda: len(vib) > 5 and faults, 30)
        state = dict(zip(FUZZED, probe.get_parameters(NODE, *FUZZED)))
        counts = {'accepted': 0, 'rejected': 0}
        peak_rss = 0
        slowest = (0.0, -1, '')
        for i in range(UPDATES):
            kind, change = _update(rng, state)
            t_call = time.monotonic()
            if kind == 'atomic' or len(change) > 1 and rng.random() < 0.5:
                res = probe.set_parameters_atomically(NODE, **change)
                results = [res] * len(change)
            else:
                results = probe.set_parameters(NODE, **change)
            took = time.monotonic() - t_call
            slowest = max(slowest, (took, i, str(change)[:200]))
            for (name, value), r in zip(change.items(), results):
                counts['accepted' if r.successful else 'rejected'] += 1
                if r.successful:
                    state[name] = _plain(value)
                else:
                    assert r.reason, (name, value)
            assert node.proc.poll() is None, f'the node died at update {i}: {change}'
            if kind == 'valid' and 'speed_profile' in change:
                probe.spin_for(0.3)
            probe.spin_for(0.02)
            if i % 10 == 0:
                peak_rss = max(peak_rss, tree_rss_bytes(node.proc.pid))
        # quiet: any profile ends, the last build lands
        res = probe.set_parameters_atomically(NODE, speed_profile=doubles(),
                                              pinion_speed_rpm=1234.0)
        if res.successful:
            state['speed_profile'], state['pinion_speed_rpm'] = [], 1234.0
        else:                               # 1234 rpm may not fit the fuzzed model
            assert 'pinion_speed_rpm' in res.reason, res.reason
        # settled: nothing being built, and fault_state tells the speed the node's own
        # parameter events last said (the quiet set, or a set back of it)
        assert probe.spin_until(
            lambda: fields(faults[-1])['build_pending'] == 0.0
            and fields(faults[-1])['pinion_speed_rpm'] == _speed_told(events, state), 60), \
            _report(faults, events, state, node)
        got = dict(zip(FUZZED, probe.get_parameters(NODE, *FUZZED)))
        # the node's own account: its parameter events, set backs included
        probe.spin_for(0.5)
        told = {name: _last_told(events, name, state[name]) for name in FUZZED}
        set_back = {name for name in FUZZED if not _same(told[name], state[name])}
        for name in FUZZED:
            assert _same(got[name], told[name]), (name, got[name], told[name])
        last = fields(faults[-1])
        for name in FAULT_FIELDS:
            want = _speed_told(events, state) if name == 'pinion_speed_rpm' else told[name]
            assert last[name] == pytest.approx(float(want), rel=1e-12), name
        n0 = len(vib)
        assert probe.spin_until(lambda: len(vib) > n0 + 20, 20), \
            ('the stream stopped', fields(faults[-1]), node.err()[-4000:])
        peak_rss = max(peak_rss, tree_rss_bytes(node.proc.pid))
    finally:
        probe.close()
        code, _, err = node.stop(timeout=15)
    assert code == 0, err[-3000:]
    for bad in ('Traceback', 'could not apply', 'could not set the parameters back',
                'producing samples failed', 'MemoryError', 'the build worker failed'):
        assert bad not in err, err[-3000:]
    # a change found unbuildable by the build itself (no stable steady state) is set back
    failed = [line for line in err.splitlines() if 'could not build' in line]
    assert all(line.endswith('set back to the values in use') for line in failed), failed
    # a stepped motion that diverged is restarted and its change set back, named
    diverged = [line for line in err.splitlines() if 'stepped motion diverges' in line]
    # changes accepted after one that could not be built, set back with it when they do
    # not fit the values in use, named in their own line
    also = [line for line in err.splitlines() if 'set back too, accepted after' in line]
    named = ' '.join(failed + diverged + also).replace('__channels__', 'channels')
    # the node sets the speed itself where a profile ends
    assert all(name in named for name in set_back - {'pinion_speed_rpm', 'speed_profile'}), \
        (set_back, failed, diverged)
    assert counts['accepted'] > 0.3 * UPDATES and counts['rejected'] > 0.2 * UPDATES, counts
    assert peak_rss < RSS_LIMIT, peak_rss
    # not a sample lost or repeated (reliable on both sides)
    stamps = [block_of(m).stamp for m in vib]
    sizes = [m.layout.dim[0].size for m in vib]
    assert all(b.first_index == a.first_index + n
               for a, b, n in zip(stamps, stamps[1:], sizes)), 'the stream is not contiguous'
    gaps = np.diff(probe.stamps[f'{NS}/vibration'])
    print(f'fuzz: {UPDATES} updates, {counts}, peak RSS {peak_rss / 1e6:.0f} MB, '
          f'{len(vib)} messages, longest gap {gaps.max():.2f} s; slowest answer {slowest}')


def fields(msg):
    b = block_of(msg)
    return dict(zip(b.labels, b.data[0]))
