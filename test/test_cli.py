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

"""The gear-vib command, run as a user runs it (a separate process)."""
import json
import os
from pathlib import Path
import subprocess
import sys

import pytest

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / 'config' / 'gear_pair.yaml'


def gear_vib(*args, check=True):
    proc = subprocess.run([sys.executable, '-m', 'gear_vib_sim.apps.cli', *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=120,
                          env=dict(os.environ, PYTHONPATH=str(ROOT)))
    if check:
        assert proc.returncode == 0, proc.stderr
    return proc


def test_stiffness_json_has_the_contract_keys():
    out = json.loads(gear_vib('stiffness', '--json').stdout)
    assert out['contact_ratio'] == pytest.approx(1.6326, abs=1e-4)
    assert out['mesh_frequency_hz'] == pytest.approx(1000.0)
    for key in ('single_pair', 'mesh'):
        stats = out[key]
        assert stats['min'] <= stats['mean'] <= stats['max']
        assert 5e7 < stats['min'] and stats['max'] < 1e9
    # mesh curve: double contact at least as stiff as the floor of one pair
    assert out['mesh']['max'] > out['single_pair']['max']


def test_params_file_and_overrides_take_effect_in_order(tmp_path):
    f = tmp_path / 'fast.yaml'
    f.write_text('/**:\n  ros__parameters:\n    pinion_speed_rpm: 3000.0\n')
    out = json.loads(gear_vib('stiffness', '--json', '--params-file', str(CONFIG),
                              '--params-file', str(f)).stdout)
    assert out['mesh_frequency_hz'] == pytest.approx(1500.0)
    out = json.loads(gear_vib('stiffness', '--json', '--params-file', str(f),
                              '-p', 'pinion_speed_rpm:=600').stdout)
    assert out['mesh_frequency_hz'] == pytest.approx(300.0)


def test_a_crack_lowers_the_reported_cracked_pair():
    healthy = json.loads(gear_vib('stiffness', '--json').stdout)
    cracked = json.loads(gear_vib('stiffness', '--json', '-p', 'crack_depth_m:=1e-3',
                                  '-p', 'crack_length_m:=0.016').stdout)
    assert cracked['cracked'] and not healthy['cracked']
    assert cracked['single_pair']['min'] < healthy['single_pair']['min']
    assert cracked['single_pair_healthy']['min'] == pytest.approx(
        healthy['single_pair']['min'], rel=1e-12)
    assert cracked['mesh']['min'] < healthy['mesh']['min']


def test_table3_output_lists_fem_paper_and_ours():
    out = gear_vib('stiffness', '--table3').stdout
    assert 'Table 3' in out
    for number in ('1.580e+08', '1.520e+08', '1.470e+08', '1.380e+08'):
        assert number in out
    rows = json.loads(gear_vib('stiffness', '--table3', '--json').stdout)['table3']
    assert [r['paper'] for r in rows] == [1.52e8, 1.47e8, 1.38e8]


def test_table3_reports_both_theta_f_choices_and_the_tip_loaded_pair():
    out = gear_vib('stiffness', '--table3').stdout
    assert 'fillet_foundation_theta_f = flank' in out and 'fillet_foundation_theta_f = rack' in out
    assert 'tip/h' in out
    report = json.loads(gear_vib('stiffness', '--table3', '--json').stdout)
    by = report['table3_by_theta_f']
    assert report['table3'] == by['flank']['rows']        # the default's own table
    assert by['rack']['theta_f_rad'][0] > by['flank']['theta_f_rad'][0]
    for block in by.values():
        healthy, *cracks = block['rows']
        assert healthy['ours_tip'] < healthy['ours']      # the tip is below the zone's floor
        for r in cracks:   # loaded at its tip the cracked tooth loses more than at the floor
            assert r['ours_tip_ratio'] < r['ours_ratio'] < 1
    rack = json.loads(gear_vib('stiffness', '--table3', '--json', '-p',
                               'fillet_foundation_theta_f:=rack').stdout)
    assert rack['table3'] == by['rack']['rows']
    proc = gear_vib('stiffness', '-p', 'fillet_foundation_theta_f:=round', check=False)
    assert proc.returncode == 2 and 'fillet_foundation_theta_f' in proc.stderr


@pytest.mark.parametrize('arg,name', [
    ('crack_depth_m:=0.01', 'crack_depth_m'),
    ('module_m:=-1', 'module_m'),
    ('pinion_teeth:=nan', 'pinion_teeth'),
    ('load_torque:=5', 'load_torque'),
])
def test_bad_parameter_exits_2_with_its_name(arg, name):
    proc = gear_vib('stiffness', '-p', arg, check=False)
    assert proc.returncode == 2
    assert name in proc.stderr and proc.stdout == ''


def test_simulate_writes_every_channel_and_indicators_reads_it(tmp_path):
    healthy, cracked = tmp_path / 'h.npz', tmp_path / 'c.npz'
    gear_vib('simulate', '--duration', '0.4', '--out', str(healthy), '--quiet')
    gear_vib('simulate', '--duration', '0.4', '--out', str(cracked), '--quiet',
             '-p', 'crack_depth_m:=1.2e-3', '-p', 'crack_depth_end_m:=1.2e-3',
             '-p', 'crack_length_m:=0.02')
    import numpy as np
    from gear_vib_sim.physics.equations import CHANNELS
    with np.load(healthy) as data:
        assert set(CHANNELS) <= set(data.files)
        assert float(data['sample_rate_hz']) == 51200.0
        assert data['time_s'].size == round(0.4 * 51200)
        params = json.loads(str(data['params_json']))
        units = json.loads(str(data['units_json']))
    assert params['crack_depth_m'] == 0.0 and units['pinion_y_accel'] == 'm/s^2'
    with np.load(cracked) as data:
        assert json.loads(str(data['params_json']))['crack_length_m'] == 0.02
    h = json.loads(gear_vib('indicators', str(healthy), '--json').stdout)
    c = json.loads(gear_vib('indicators', str(cracked), '--json', '--baseline',
                            str(healthy)).stdout)
    assert h['mesh_frequency_hz'] == 1000.0 and h['revolutions_averaged'] >= 8
    # the crack adds the first-order sidebands of the 4th harmonic (the paper's Fig. 14)
    side = [sb['amplitude'] for line in c['lines'] if line['harmonic'] == 4
            for sb in line['sidebands'] if abs(sb['k']) == 1]
    side_h = [sb['amplitude'] for line in h['lines'] if line['harmonic'] == 4
              for sb in line['sidebands'] if abs(sb['k']) == 1]
    assert min(side) > 5 * max(side_h)
    assert c['method2_residual']['rms'] > 0 and 'method2_residual' not in h
    text = gear_vib('indicators', str(cracked), '--channel', 'pinion_y_disp').stdout
    assert 'pinion_y_disp [m]' in text and 'FM4' in text


def test_indicators_json_says_null_for_what_is_not_defined(tmp_path):
    """Pure mesh harmonics: the residual is degenerate; --json is valid JSON with nulls."""
    import numpy as np
    from gear_vib_sim.apps.recording import save_recording
    fs, n = 51200.0, 51200 // 2
    t = np.arange(n) / fs
    angle = 2 * np.pi * 2000 / 60 * t + 0.1
    x = 3.0 * np.cos(30 * angle) + np.cos(60 * angle + 1.0)
    path = tmp_path / 'mesh.npz'
    save_recording(path, {'time_s': t, 'pinion_angle': angle, 'pinion_y_accel': x}, fs,
                   {'time_s': 's', 'pinion_angle': 'rad', 'pinion_y_accel': 'm/s^2'},
                   {'pinion_teeth': 30, 'pinion_speed_rpm': 2000.0})
    out = gear_vib('indicators', str(path), '--json', '--ser-harmonic', '2').stdout
    assert 'NaN' not in out
    r = json.loads(out)
    assert r['fm4'] is None and r['tsa_residual']['kurtosis'] is None and r['m6a'] is None
    assert r['fm0'] > 0 and r['ser'] < 1e-6 and r['ser_harmonic'] == 2
    # revolutions 2 .. 14 of 0.1 rad .. 16.7 revolutions: each needs the crossings before
    # and after it inside the record (rev 1 that of 0 rad, rev 15 that of 16 revolutions)
    assert r['revolutions_averaged'] == 13 and r['first_revolution'] == 2
    text = gear_vib('indicators', str(path)).stdout
    assert 'FM4 not defined' in text and 'TSA over 13 revolutions' in text


def test_indicators_rejects_a_file_that_is_not_a_recording(tmp_path):
    import numpy as np
    bad = tmp_path / 'bad.npz'
    np.savez(bad, x=np.zeros(3))
    proc = gear_vib('indicators', str(bad), check=False)
    assert proc.returncode == 2 and 'not a gear_vib_sim recording' in proc.stderr
    proc = gear_vib('simulate', '--duration', '-1', '--out', str(tmp_path / 'x.npz'),
                    check=False)
    assert proc.returncode == 2 and '--duration' in proc.stderr


def test_params_lists_what_each_node_declares():
    """gear-vib params --node lists every parameter the node declares, once each."""
    from gear_vib_sim.physics.params import SIMULATOR_SPECS, SPECS
    from gear_vib_sim.signal_processing.monitor_config import MONITOR_PARAMS
    for node, names in (('model', list(SPECS)), ('simulator', [*SPECS, *SIMULATOR_SPECS]),
                        ('monitor', list(MONITOR_PARAMS))):
        proc = gear_vib('params', '--node', node, '--markdown')
        assert proc.returncode == 0, proc.stderr
        rows = [line.split('|')[1].strip().strip('`') for line in proc.stdout.splitlines()[2:]]
        assert rows == names, node
    # a reader that leaves early is no error
    shell = subprocess.run(f'{sys.executable} -m gear_vib_sim.apps.cli params | head -1',
                           shell=True, capture_output=True, text=True, cwd=ROOT)
    assert shell.stdout.startswith('pinion_teeth') and 'Error' not in shell.stderr
