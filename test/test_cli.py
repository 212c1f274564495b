"""The gear-vib command, run as a user runs it (a separate process)."""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / 'config' / 'gear_pair.yaml'


def gear_vib(*args, check=True):
    proc = subprocess.run([sys.executable, '-m', 'gear_vib_sim.cli', *args], cwd=ROOT,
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
