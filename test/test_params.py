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

"""The parameter contract: defaults file, -p parsing, rejection of bad values."""
import math
from pathlib import Path

from gear_vib_sim.physics.params import (check_value, load_params_file, ParameterError,
                                         parse_override, resolve, SPECS)
import pytest
import yaml

CONFIG = Path(__file__).resolve().parents[1] / 'config' / 'gear_pair.yaml'

ISSUE_NAMES = ['pinion_teeth', 'gear_teeth', 'module_m', 'face_width_m', 'pressure_angle_deg',
               'youngs_modulus_pa', 'poisson_ratio', 'pinion_bore_radius_m',
               'gear_bore_radius_m', 'pinion_speed_rpm', 'load_torque_nm', 'crack_depth_m',
               'crack_depth_end_m', 'crack_length_m', 'crack_angle_deg']


def test_public_names_exist():
    missing = [n for n in ISSUE_NAMES if n not in SPECS]
    assert not missing


def test_config_file_holds_every_default_with_its_type():
    data = yaml.safe_load(CONFIG.read_text())['/**']['ros__parameters']
    assert set(data) == set(SPECS)
    for name, value in data.items():
        assert type(value) is SPECS[name].kind, name
        assert value == SPECS[name].default, name


def test_paper_table2_defaults():
    v = resolve()
    assert (v['pinion_teeth'], v['gear_teeth']) == (30, 25)
    assert v['module_m'] == 2e-3 and v['face_width_m'] == 20e-3
    assert v['pressure_angle_deg'] == 20.0 and v['youngs_modulus_pa'] == 2e11
    assert v['poisson_ratio'] == 0.3 and v['pinion_speed_rpm'] == 2000.0


def test_load_params_file_matches_defaults():
    assert load_params_file(CONFIG) == resolve()


def test_params_file_for_a_named_node(tmp_path):
    f = tmp_path / 'p.yaml'
    f.write_text('/**:\n  ros__parameters:\n    load_torque_nm: 10.0\n'
                 'simulator:\n  ros__parameters:\n    load_torque_nm: 20.0\n'
                 'other:\n  ros__parameters:\n    load_torque_nm: 30.0\n')
    assert load_params_file(f, 'simulator') == {'load_torque_nm': 20.0}
    assert load_params_file(f, '/gearbox_2/simulator') == {'load_torque_nm': 20.0}
    assert load_params_file(f, 'monitor') == {'load_torque_nm': 10.0}


def test_unknown_name_in_file_is_an_error(tmp_path):
    f = tmp_path / 'p.yaml'
    f.write_text('/**:\n  ros__parameters:\n    load_torque: 10.0\n')
    with pytest.raises(ParameterError) as err:
        load_params_file(f)
    assert err.value.name == 'load_torque'


@pytest.mark.parametrize('text,name,value', [
    ('load_torque_nm:=5', 'load_torque_nm', 5.0),
    ('crack_depth_m:=1e-3', 'crack_depth_m', 1e-3),
    ('crack_depth_m:=0.001', 'crack_depth_m', 1e-3),
    ('pinion_teeth:=31', 'pinion_teeth', 31),
])
def test_parse_override(text, name, value):
    n, v = parse_override(text)
    assert n == name and v == value and type(v) is SPECS[name].kind


@pytest.mark.parametrize('name,value', [
    ('pinion_teeth', 0), ('pinion_teeth', -3), ('pinion_teeth', 30.5), ('module_m', 0.0),
    ('module_m', -1e-3), ('module_m', math.nan), ('load_torque_nm', math.inf),
    ('poisson_ratio', 0.5), ('crack_angle_deg', 'steep'), ('no_such_param', 1.0),
    ('face_width_m', True),
])
def test_bad_values_name_the_parameter(name, value):
    with pytest.raises(ParameterError) as err:
        check_value(name, value)
    assert err.value.name == name and err.value.reason


def test_every_default_is_inside_its_own_range():
    for spec in SPECS.values():
        assert check_value(spec.name, spec.default) == spec.default
        assert spec.description and spec.unit


def test_simulator_config_file_holds_the_node_defaults():
    from gear_vib_sim.physics.params import SIMULATOR_SPECS
    path = CONFIG.parent / 'simulator.yaml'
    data = yaml.safe_load(path.read_text())['/**/simulator']['ros__parameters']
    assert set(data) == set(SIMULATOR_SPECS)
    for name, value in data.items():
        assert value == SIMULATOR_SPECS[name].default and type(value) is SIMULATOR_SPECS[
            name].kind, name
    assert load_params_file(path, 'simulator') == data
    assert load_params_file(path, 'monitor') == {}


def test_string_and_list_parameters_of_the_nodes_parse_and_load(tmp_path):
    """Every node's parameter file reads through the same contract as the model's."""
    from gear_vib_sim.signal_processing.monitor_config import check_param, MONITOR_TABLE
    monitor = CONFIG.parent / 'monitor.yaml'
    values = load_params_file(monitor, 'monitor', MONITOR_TABLE, check_param)
    assert values and set(values) == set(MONITOR_TABLE)
    assert parse_override('channel:=pinion_x_accel', MONITOR_TABLE) == ('channel',
                                                                        'pinion_x_accel')
    assert parse_override('harmonics:=[1, 3]', MONITOR_TABLE) == ('harmonics', [1, 3])
    assert parse_override("channels:=['gear_y_accel']") == ('channels', ['gear_y_accel'])
    for text in ('channel:=3', 'harmonics:=[1.5]', 'harmonics:=[true]'):
        with pytest.raises(ParameterError):
            parse_override(text, MONITOR_TABLE)
    with pytest.raises(ParameterError):
        parse_override('channels:=[1]')


def test_a_parameter_error_crosses_processes_with_its_name_and_reason():
    """The build worker raises it; unpickling must not break the process pool."""
    import pickle
    err = pickle.loads(pickle.dumps(ParameterError('gear_inertia_kgm2', 'no steady state')))
    assert (err.name, err.reason) == ('gear_inertia_kgm2', 'no steady state')
    assert str(err) == 'gear_inertia_kgm2: no steady state'
