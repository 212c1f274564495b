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
The fleet description: defaults and overrides, the nodes' own checks, errors that name.

No ROS here: the description is checked before anything starts.  The packed processes
themselves are tested in test_fleet.py.
"""
from pathlib import Path
import subprocess
import sys
import time

from gear_vib_sim.apps.fleet import fleet_aggregator_config
from gear_vib_sim.physics.params import ALL_SPECS, check_value, ParameterError
from gear_vib_sim.ros.fleet_config import (FleetError, load_fleet, parse_fleet, parse_part,
                                           part_of)
from gear_vib_sim.signal_processing.monitor_config import check_param, MonitorConfig
import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / 'config' / 'fleet_example.yaml'


def example() -> dict:
    return yaml.safe_load(EXAMPLE.read_text())


def test_the_example_merges_defaults_and_overrides_per_gearbox():
    data = example()
    fleet = load_fleet(EXAMPLE)
    assert [g.name for g in fleet.gearboxes] == [g['name'] for g in data['gearboxes']]
    shared_sim = data['defaults']['simulator']
    for gb, entry in zip(fleet.gearboxes, data['gearboxes']):
        assert gb.namespace == entry.get('namespace', '/' + entry['name'])
        own = entry.get('simulator', {})
        for name, value in {**shared_sim, **own}.items():   # every value reaches the node
            expected = check_value(name, value)
            assert gb.simulator.get(name, ALL_SPECS[name].default) == expected, (gb.name,
                                                                                 name)
        # the monitor watches its own gear pair
        for teeth in ('pinion_teeth', 'gear_teeth'):
            if teeth in own:
                assert gb.monitor[teeth] == own[teeth]
        assert gb.monitor['ser_harmonic'] == data['defaults']['monitor']['ser_harmonic']
    third = fleet.gearboxes[2]
    assert third.monitor['alarms.fm4.warn'] == 1.3 and third.monitor['alarms.fm4.error'] == 1.8
    assert 'alarms.fm4.warn' not in fleet.gearboxes[0].monitor
    # the values equal to the node's defaults are not passed at all
    assert 'crack_depth_m' not in fleet.gearboxes[0].simulator


def test_an_override_does_not_leak_into_another_gearbox():
    data = example()
    data['gearboxes'][0]['simulator']['load_torque_nm'] = 10.0
    fleet = parse_fleet(data, buildable=False)
    loads = [g.simulator.get('load_torque_nm', 60.0) for g in fleet.gearboxes]
    assert loads == [10.0, 60.0, 40.0, 60.0, 60.0]


def test_a_gearbox_overrides_a_default():
    data = example()
    data['gearboxes'][1]['simulator']['noise_accel_mps2'] = 5.0
    data['gearboxes'][1]['monitor'] = {'ser_harmonic': 2}
    fleet = parse_fleet(data, buildable=False)
    assert [g.simulator['noise_accel_mps2'] for g in fleet.gearboxes] == [20.0, 5.0, 20.0,
                                                                          20.0, 20.0]
    assert [g.monitor['ser_harmonic'] for g in fleet.gearboxes] == [12, 2, 12, 12, 12]


def _bad(mutate) -> FleetError:
    data = example()
    mutate(data)
    with pytest.raises(FleetError) as info:
        parse_fleet(data)
    return info.value


def _sim(i, **kw):
    def mutate(data):
        data['gearboxes'][i].setdefault('simulator', {}).update(kw)
    return mutate


def _mon(i, **kw):
    def mutate(data):
        data['gearboxes'][i].setdefault('monitor', {}).update(kw)
    return mutate


def _node_reason(name, value, monitor=False):
    """Return the reason the node's own check gives for one value."""
    with pytest.raises(ParameterError) as info:
        (check_param if monitor else check_value)(name, value)
    return info.value.reason


@pytest.mark.parametrize('mutate, gearbox, name', [
    (_sim(1, crack_depth_m=0.5), 'gearbox_2', 'crack_depth_m'),             # range
    (_sim(2, load_torque_nm='heavy'), 'gearbox_3', 'load_torque_nm'),       # type
    (_sim(0, noise_sed=3), 'gearbox_1', 'noise_sed'),                       # misspelled
    (_sim(1, crack_length_m=0.03), 'gearbox_2', 'crack_length_m'),          # > face width
    (_sim(3, pinion_speed_rpm=30000.0), 'gearbox_4', 'pinion_speed_rpm'),   # above Nyquist
    (_sim(0, channels=['pinion_y_accel', 'no_such']), 'gearbox_1', 'channels'),
    (_sim(4, cracked_tooth=40), 'gearbox_5', 'cracked_tooth'),              # 35 teeth
    (_mon(2, update_revs=20), 'gearbox_3', 'update_revs'),                  # > window_revs
    (_mon(1, channel='gear_x_disp'), 'gearbox_2', 'channel'),               # not published
    (_mon(1, pinion_teeth=31), 'gearbox_2', 'pinion_teeth'),                # not the pair's
    (_mon(0, alarms={'fm4': {'mode': 'loud'}}), 'gearbox_1', 'alarms.fm4.mode'),
    (_mon(0, alarms={'fm4': {'warn': 3.0, 'error': 2.0}}), 'gearbox_1', 'alarms.fm4.error'),
    (_mon(0, diagnostic_updater={'use_fqn': False}), 'gearbox_1',
     'diagnostic_updater.use_fqn'),
])
def test_a_bad_entry_names_the_gearbox_and_the_parameter(mutate, gearbox, name):
    err = _bad(mutate)
    assert (err.gearbox, err.name) == (gearbox, name), str(err)
    assert str(err).startswith(f'gearbox {gearbox}: {name}: ')


def test_the_reason_is_the_nodes_own():
    err = _bad(_sim(1, crack_depth_m=0.5))
    assert err.reason == _node_reason('crack_depth_m', 0.5)
    err = _bad(_mon(1, window_revs=0))
    assert err.reason == _node_reason('window_revs', 0, monitor=True)
    with pytest.raises(ParameterError) as info:
        MonitorConfig.from_params({'update_revs': 20}, {'update_revs'})
    assert _bad(_mon(2, update_revs=20)).reason == info.value.reason


def test_a_model_that_cannot_run_in_time_is_refused_before_anything_starts():
    # bearings so stiff that neither a table within the budget nor stepping keeps up: the
    # node's own check_buildable refuses it
    err = _bad(_sim(0, pinion_bearing_stiffness_n_per_m=1e12,
                    gear_bearing_stiffness_n_per_m=1e12, build_memory_mb=16.0,
                    build_time_s=0.1))
    assert err.gearbox == 'gearbox_1'
    assert err.name.endswith('bearing_stiffness_n_per_m') and 'steps per sample' in err.reason
    # stiff bearings that stepping still follows in time are accepted
    ok = _sim(0, pinion_bearing_stiffness_n_per_m=1e10, gear_bearing_stiffness_n_per_m=1e10)
    data = example()
    ok(data)
    assert parse_fleet(data).gearboxes[0].simulator['pinion_bearing_stiffness_n_per_m'] == 1e10


@pytest.mark.parametrize('mutate, gearbox, name', [
    (lambda d: d['gearboxes'][1].update(name='gearbox_1'), 'gearbox_1', 'name'),
    (lambda d: d['gearboxes'][1].update(namespace='/gearbox_1'), 'gearbox_2', 'namespace'),
    (lambda d: d['gearboxes'][1].update(name='2nd'), '#2', 'name'),
    (lambda d: d['gearboxes'][1].update(namespace='relative'), 'gearbox_2', 'namespace'),
    (lambda d: d['gearboxes'][1].update(colour='red'), 'gearbox_2', 'colour'),
    (lambda d: d.update(gearboxes=[]), '', 'gearboxes'),
    (lambda d: d.update(processes=-1), '', 'processes'),
    (lambda d: d.update(extra=1), '', 'extra'),
])
def test_names_and_keys_are_checked(mutate, gearbox, name):
    err = _bad(mutate)
    assert (err.gearbox, err.name) == (gearbox, name), str(err)


def test_a_bad_default_is_reported_for_the_first_gearbox_it_reaches():
    def mutate(data):
        data['defaults']['simulator']['noise_accel_mps2'] = -1.0
    err = _bad(mutate)
    assert (err.gearbox, err.name) == ('gearbox_1', 'noise_accel_mps2')


def test_the_parts_cover_every_gearbox_once():
    names = [f'g{i}' for i in range(11)]
    for k in (1, 2, 3, 4, 11):
        parts = [part_of(names, i, k) for i in range(k)]
        assert sorted(sum(parts, [])) == sorted(names)
        assert max(map(len, parts)) - min(map(len, parts)) <= 1
    assert parse_part('1/3') == (1, 3)
    for bad in ('3/3', '-1/2', 'a/b', '1'):
        with pytest.raises(ValueError):
            parse_part(bad)


def test_process_count():
    fleet = parse_fleet(example(), buildable=False)
    assert fleet.process_count(cores=2) == 2
    assert fleet.process_count(cores=64) == len(fleet.gearboxes)
    data = example()
    data['processes'] = 3
    assert parse_fleet(data, buildable=False).process_count(cores=2) == 3


def test_the_aggregator_config_has_one_group_per_gearbox():
    data = example()
    data['gearboxes'][1].setdefault('monitor', {})['harmonics'] = [1, 2]
    fleet = parse_fleet(data, buildable=False)
    params = fleet_aggregator_config(fleet)['analyzers']['ros__parameters']
    groups = {k: v for k, v in params.items() if isinstance(v, dict)}
    assert len(groups) == len(fleet.gearboxes)
    for gb in fleet.gearboxes:
        key = gb.namespace.strip('/').replace('/', '_')
        g = groups[key]
        assert g['startswith'] == [f'{gb.namespace}/monitor:']
        checks = [e.split(': ', 1)[1] for e in g['expected']]
        harmonics = gb.monitor.get('harmonics', [1, 2, 3, 4])
        assert [c for c in checks if c.startswith('sideband_h')] == [
            f'sideband_h{h}' for h in harmonics]


def test_gear_vib_fleet_refuses_a_bad_file_at_once_and_starts_nothing(tmp_path):
    data = example()
    data['gearboxes'][3]['simulator']['crack_length_m'] = 0.05
    bad = tmp_path / 'bad.yaml'
    bad.write_text(yaml.safe_dump(data))
    start = time.monotonic()
    proc = subprocess.run([sys.executable, '-m', 'gear_vib_sim.apps.cli', 'fleet', str(bad)],
                          capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and 'gearbox gearbox_4: crack_length_m:' in lines[0], proc.stderr
    assert 'processes' not in proc.stdout and time.monotonic() - start < 30


# -- the launch file (launch is not on PyPI: run against stand-ins that record) -----------
class Recorded:
    """Stands in for a launch class: keeps its arguments."""

    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


class Configuration(Recorded):
    """Stands in for LaunchConfiguration: perform() reads the context's values."""

    def perform(self, context):
        return context[self.args[0]]


def test_the_launch_file_starts_the_processes_gear_vib_fleet_starts(monkeypatch):
    import types
    launch_file = ROOT / 'launch' / 'fleet.launch.py'
    mods = {name: types.ModuleType(name) for name in (
        'launch', 'launch.actions', 'launch.substitutions', 'launch_ros',
        'launch_ros.substitutions')}
    for mod, names in {'launch': ['LaunchDescription'],
                       'launch.actions': ['DeclareLaunchArgument', 'ExecuteProcess',
                                          'OpaqueFunction'],
                       'launch.substitutions': ['PathJoinSubstitution'],
                       'launch_ros.substitutions': ['FindPackageShare']}.items():
        for n in names:
            setattr(mods[mod], n, type(n, (Recorded,), {}))
    mods['launch.substitutions'].LaunchConfiguration = Configuration
    for name, mod in mods.items():
        monkeypatch.setitem(sys.modules, name, mod)
    scope = {'__name__': 'launch_file'}
    exec(compile(launch_file.read_text(), str(launch_file), 'exec'), scope)  # noqa: S102
    ld = scope['generate_launch_description']()
    actions = ld.args[0]
    declared = {a.args[0]: a.kwargs['default_value'] for a in actions
                if type(a).__name__ == 'DeclareLaunchArgument'}
    assert declared['fleet'].args[0][1:] == ['config', 'fleet_example.yaml']
    opaque = [a for a in actions if type(a).__name__ == 'OpaqueFunction']
    fn = opaque[0].kwargs['function']
    import os
    for processes, k in (('0', min(os.cpu_count(), 5)), ('3', 3), ('9', 5)):
        procs = fn({'fleet': str(EXAMPLE), 'processes': processes})
        cmds = [p.kwargs['cmd'] for p in procs]
        start = cmds[0][-1]           # one directory shared by the parts, empty
        assert Path(start).is_dir() and not any(Path(start).iterdir())
        assert cmds == [[sys.executable, '-m', 'gear_vib_sim.ros.fleet', str(EXAMPLE),
                         '--part', f'{i}/{k}', '--start-together', start]
                        for i in range(k)], processes
    bad = ROOT / 'launch' / 'no_such_fleet.yaml'
    with pytest.raises(OSError):
        fn({'fleet': str(bad), 'processes': '0'})


def test_a_part_waits_for_the_others_and_gives_up_after_its_limit(tmp_path):
    """StartBarrier: all ready at once -> go; one part missing -> False after wait_s."""
    import threading
    from gear_vib_sim.ros.fleet import StartBarrier
    stop = threading.Event()
    (tmp_path / 'ready.1').touch()                       # the other part is ready
    t0 = time.monotonic()
    assert StartBarrier(tmp_path, 0, 2, wait_s=5.0).wait(stop)
    assert time.monotonic() - t0 < 1.0
    lone = tmp_path / 'lone'
    t0 = time.monotonic()
    assert not StartBarrier(lone, 0, 3, wait_s=0.3).wait(stop)   # parts 1 and 2 never come
    assert 0.3 <= time.monotonic() - t0 < 2.0
    assert (lone / 'ready.0').exists()                   # it told the others it was ready
    late = tmp_path / 'late'
    threading.Timer(0.3, lambda: (late / 'ready.1').touch()).start()
    t0 = time.monotonic()
    assert StartBarrier(late, 0, 2, wait_s=5.0).wait(stop)      # part 1 comes later
    assert 0.3 <= time.monotonic() - t0 < 2.0
