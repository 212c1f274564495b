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
gear-vib dataset: sweeps on dask.distributed, resumable, read back as a user would.

The manifest is read with pyarrow, the runs' files with h5py (and their bytes hashed).
The sweeps run the real command in its own process, on a real LocalCluster of worker
processes (or an existing cluster through --scheduler); workers and the command are
killed with real signals.
"""
import hashlib
import json
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

from gear_vib_sim.apps.cli import main
from gear_vib_sim.physics.geometry import GearPair
from gear_vib_sim.physics.params import resolve
from gear_vib_sim.physics.stiffness import Crack
import h5py
import numpy as np
import psutil
import pyarrow.parquet as pq
import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
CHANNELS = ['pinion_y_accel', 'gear_y_accel']
EDGES = [0.0, 1.0e-5]
SPEC = {
    'name': 'test sweep', 'seed': 11, 'formats': ['h5', 'bag'], 'dtype': 'float32',
    'channels': CHANNELS,
    'params': {'duration_s': 0.25, 'noise_accel_mps2': 3.0},
    'grid': {'crack_length_m,crack_depth_m': [[0.0, 0.0], [0.006, 0.001], [0.02, 0.0015]]},
    'random': {'draws': 2, 'params': {'noise_seed': {'integers': [0, 10_000]},
                                      'load_torque_nm': {'uniform': [40.0, 80.0]}}},
    'classes': {'by': 'crack_area_m2', 'edges': EDGES, 'names': ['healthy', 'small', 'large']},
}
N_RUNS = 6


def env():
    """Return the user's environment without BLAS settings: the command sets its own."""
    e = {k: v for k, v in os.environ.items()
         if k not in ('OPENBLAS_NUM_THREADS', 'OMP_NUM_THREADS', 'MKL_NUM_THREADS')}
    return dict(e, PYTHONPATH=str(ROOT))


def command(*args):
    return [sys.executable, '-m', 'gear_vib_sim.apps.cli', 'dataset', *map(str, args)]


def gear_vib_dataset(*args, timeout=240):
    proc = subprocess.run(command(*args), cwd=ROOT, capture_output=True, text=True,
                          timeout=timeout, env=env())
    return proc


def write_spec(path: Path, spec: dict = SPEC) -> Path:
    path.write_text(yaml.safe_dump(spec, sort_keys=False))
    return path


def digests(out: Path) -> dict[str, str]:
    """sha256 of every file under runs/ (a bag's files included), by relative path."""
    return {str(p.relative_to(out)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted((out / 'runs').rglob('*')) if p.is_file()}


def manifest(out: Path) -> list[dict]:
    return pq.read_table(out / 'manifest.parquet').to_pylist()


@pytest.fixture(scope='module')
def spec_file(tmp_path_factory):
    return write_spec(tmp_path_factory.mktemp('spec') / 'sweep.yaml')


@pytest.fixture(scope='module')
def serial(spec_file, tmp_path_factory):
    """Run the sweep one run after the other in the command's own process."""
    out = tmp_path_factory.mktemp('serial') / 'ds'
    proc = gear_vib_dataset(spec_file, '--out', out, '--workers', '0')
    assert proc.returncode == 0, proc.stderr
    return out


@pytest.fixture(scope='module')
def cluster():
    """Start a LocalCluster of 2 single-threaded worker processes, the package loaded."""
    from distributed import Client, LocalCluster
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as c, Client(c) as client:
        client.run(lambda: __import__('gear_vib_sim.apps.dataset.run').__name__)
        yield c, client


@pytest.fixture(scope='module')
def parallel(spec_file, cluster, tmp_path_factory):
    """Run the same sweep on the LocalCluster of 2 workers (--scheduler), with its bar."""
    out = tmp_path_factory.mktemp('parallel') / 'ds'
    proc = gear_vib_dataset(spec_file, '--out', out, '--scheduler',
                            cluster[0].scheduler_address)
    assert proc.returncode == 0, proc.stderr
    return out, proc.stderr


def test_two_workers_give_the_serial_files_bit_for_bit(serial, parallel):
    out, _ = parallel
    ref = digests(serial)
    assert len(ref) == N_RUNS * 3          # per run: a .h5, a bag's .mcap and metadata.yaml
    assert digests(out) == ref
    # the runs differ from each other (a comparison of eight copies would prove nothing)
    assert len({d for p, d in ref.items() if p.endswith('.h5')}) == N_RUNS
    keep = ('elapsed_s', 'cpu_s', 'worker')
    strip = [{k: v for k, v in r.items() if k not in keep} for r in manifest(serial)]
    assert strip == [{k: v for k, v in r.items() if k not in keep} for r in manifest(out)]


def test_progress_bar_shows_runs_rate_and_time_left(parallel):
    _, stderr = parallel
    last = stderr.replace('\r', '\n').splitlines()
    bar = [line for line in last if f'{N_RUNS}/{N_RUNS}' in line]
    assert bar, stderr
    assert '<' in bar[-1] and ('run/s' in bar[-1] or 's/run' in bar[-1]), bar[-1]
    assert f'{N_RUNS} runs: 0 complete already, {N_RUNS} to do' in stderr


def test_manifest_labels_and_files_read_back(serial):
    rows = manifest(serial)
    meta = pq.read_schema(serial / 'manifest.parquet').metadata
    assert yaml.safe_load(meta[b'gear_vib_sim.spec']) == SPEC
    assert [r['run'] for r in rows] == list(range(N_RUNS))
    assert all(r['status'] == 'ok' and r['reason'] == '' and not r['resumed'] for r in rows)
    pair = GearPair.from_params(resolve())
    for r in rows:
        # the grid point and the seeded draws, within the spec's bounds
        grid = SPEC['grid']['crack_length_m,crack_depth_m'][r['grid_index']]
        assert [r['crack_length_m'], r['crack_depth_m']] == grid
        assert 0 <= r['noise_seed'] <= 10_000 and 40.0 <= r['load_torque_nm'] <= 80.0
        assert r['noise_accel_mps2'] == 3.0 and r['duration_s'] == 0.25
        # labels: the crack's area integrated here from the depth profile of Eqs. 19-20
        crack = Crack.from_params({k: r[k] for k in ('crack_length_m', 'crack_depth_m',
                                                     'crack_depth_end_m')})
        x = np.linspace(0.0, pair.face_width, 200_001)
        area = np.trapezoid(crack.depth_profile(x, pair.face_width), x)
        assert r['cracked'] == (r['crack_length_m'] > 0)
        assert r['crack_area_m2'] == pytest.approx(area, rel=1e-4, abs=1e-15)
        want = ('healthy' if area <= EDGES[0] + 1e-15 else
                'small' if area <= EDGES[1] else 'large')
        assert r['severity'] == want
        with h5py.File(serial / r['file_h5'], 'r') as f:
            assert list(f) == ['fault_state', 'gear_y_accel', 'params', 'pinion_angle',
                               'pinion_y_accel', 'time_s']
            assert len(f['time_s']) == f.attrs['samples_expected'] == r['samples'] == 12800
            assert f['pinion_y_accel'].dtype == np.float32
            for k in ('noise_seed', 'load_torque_nm', 'crack_depth_m', 'crack_length_m'):
                assert f['params'].attrs[k] == r[k], k
            fs = f['fault_state']
            assert np.all(np.asarray(fs['crack_length_m']) == r['crack_length_m'])
        assert (serial / r['file_bag'] / 'metadata.yaml').is_file()
    assert {r['severity'] for r in rows} == {'healthy', 'small', 'large'}
    assert len({r['noise_seed'] for r in rows}) == N_RUNS


def test_a_run_equals_gear_vib_simulate_with_its_parameters(serial, tmp_path):
    from threadpoolctl import threadpool_limits
    r = manifest(serial)[3]
    assert r['cracked']
    params = [a for k in ('crack_length_m', 'crack_depth_m', 'noise_seed', 'load_torque_nm',
                          'noise_accel_mps2') for a in ('-p', f'{k}:={r[k]!r}')]
    out = tmp_path / 'one.h5'
    with threadpool_limits(limits=1):           # as the command holds BLAS in each run
        assert main(['simulate', '--duration', '0.25', '--out', str(out), '--channels',
                     ','.join(CHANNELS), '--dtype', 'float32', '--quiet', *params]) == 0
    with h5py.File(out, 'r') as a, h5py.File(serial / r['file_h5'], 'r') as b:
        for c in ['time_s', 'pinion_angle', *CHANNELS]:
            assert np.array_equal(a[c][:], b[c][:]), c


def test_a_killed_worker_is_replaced_and_the_sweep_completes(spec_file, serial, cluster,
                                                             parallel, tmp_path):
    """One worker of the cluster is killed while it writes a run."""
    c, client = cluster
    out = tmp_path / 'ds'
    pids = set(client.run(os.getpid).values())
    proc = subprocess.Popen(command(spec_file, '--out', out, '--scheduler',
                                    c.scheduler_address, '--quiet'),
                            cwd=ROOT, env=env(), stderr=subprocess.PIPE, text=True)
    killed, deadline = None, time.monotonic() + 120
    while killed is None and proc.poll() is None and time.monotonic() < deadline:
        for part in (out / 'runs').glob('.part-run_*'):
            pid = int(part.name.split('-')[2])
            if pid in pids:
                os.kill(pid, signal.SIGKILL)          # mid-run: its part is unfinished
                killed = pid
                break
        time.sleep(0.005)
    _, err = proc.communicate(timeout=180)
    assert killed is not None, 'no run was seen in progress'
    assert proc.returncode == 0, err
    assert not psutil.pid_exists(killed)
    client.wait_for_workers(2, timeout=60)                # the nanny started another
    rows = manifest(out)
    assert all(r['status'] == 'ok' for r in rows), [r['reason'] for r in rows]
    assert not list((out / 'runs').glob('.part-*'))
    assert digests(out) == digests(serial)


def test_interrupted_sweep_resumes_with_only_the_missing_runs(spec_file, serial, tmp_path):
    out = tmp_path / 'ds'
    proc = subprocess.Popen(command(spec_file, '--out', out, '--workers', '2', '--quiet'),
                            cwd=ROOT, env=env())
    done, deadline = [], time.monotonic() + 120
    while len(done) < 2 and proc.poll() is None and time.monotonic() < deadline:
        done = list((out / 'runs').glob('run_*.bag'))     # a run's bag is renamed last
        time.sleep(0.005)
    children = psutil.Process(proc.pid).children(recursive=True)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=10)
    assert 2 <= len(done) < N_RUNS, 'the sweep was not cut off mid-way'
    # its worker processes end with it: nothing is left running
    _, alive = psutil.wait_procs(children, timeout=15)
    assert not alive, alive
    assert not (out / 'manifest.parquet').exists()
    complete = {}
    for p in sorted((out / 'runs').glob('run_*')):
        if p.suffix == '.h5':           # every file under a final name is whole
            with h5py.File(p, 'r') as f:
                assert len(f['time_s']) == f.attrs['samples_expected'], p
        else:
            assert (p / 'metadata.yaml').is_file(), p
        st = p.stat()
        complete[p.name] = (st.st_ino, st.st_mtime_ns)
    whole = {p.split('.')[0] for p in complete
             if {f'{p.split(".")[0]}.h5', f'{p.split(".")[0]}.bag'} <= set(complete)}
    assert whole and len(whole) < N_RUNS
    proc = gear_vib_dataset(spec_file, '--out', out, '--workers', '0')
    assert proc.returncode == 0, proc.stderr
    assert (f'{N_RUNS} runs: {len(whole)} complete already, {N_RUNS - len(whole)} to do'
            in proc.stderr)
    rows = manifest(out)
    assert {r['name'] for r in rows if r['resumed']} == whole
    assert all(r['status'] == 'ok' for r in rows)
    for name, key in complete.items():
        if name.split('.')[0] in whole:           # not written again
            st = (out / 'runs' / name).stat()
            assert (st.st_ino, st.st_mtime_ns) == key, name
    assert digests(out) == digests(serial)
    assert not list((out / 'runs').glob('.part-*'))


def _bad(**change):
    spec = json.loads(json.dumps(SPEC))
    for key, value in change.items():
        path = key.split('__')
        node = spec
        for k in path[:-1]:
            node = node[k]
        node[path[-1]] = value
    return spec


BAD = {
    'unknown parameter': (_bad(params={'duration_s': 0.25, 'crack_lenght_m': 0.01}),
                          'crack_lenght_m', 'did you mean crack_length_m'),
    'out of range in the grid': (
        _bad(grid={'crack_depth_m': [0.001, 0.2]}), 'crack_depth_m', 'above the maximum'),
    'random bounds out of range': (
        _bad(random__params__load_torque_nm={'uniform': [-5.0, 10.0]}), 'load_torque_nm',
        'below the minimum'),
    'inconsistent crack in one run': (
        _bad(grid={'crack_length_m,crack_depth_m,crack_depth_end_m': [
            [0.0, 0.0, 0.0], [0.006, 0.001, 0.0], [0.02, 0.001, 0.0012]]}),
        'crack_depth_end_m', 'run 4 (run_00004: crack_length_m=0.02, crack_depth_m=0.001, '
        'crack_depth_end_m=0.0012'),
    'crack deeper than the tooth allows': (
        _bad(grid={'crack_length_m,crack_depth_m': [[0.01, 0.001], [0.01, 0.004]]}),
        'crack_depth_m', 'run 2 (run_00002'),
    'live node parameter': (_bad(params={'duration_s': 0.25, 'real_time_factor': 2.0}),
                            'real_time_factor', 'live node'),
    'no duration': (_bad(params={'noise_accel_mps2': 3.0}), 'duration_s', 'simulated'),
    'random without a seed': (_bad(seed=None), 'seed', 'need a seed'),
    'unknown channel': (_bad(channels=['pinion_y_acel']), 'channels', 'unknown channel'),
    'unknown key': (dict(_bad(), grids={'noise_seed': [1, 2]}), 'grids', 'did you mean grid'),
    'speed beyond the sample rate': (_bad(params={'duration_s': 0.25,
                                                  'pinion_speed_rpm': 19000.0}),
                                     'pinion_speed_rpm', 'Nyquist'),
}


@pytest.mark.parametrize('case', sorted(BAD))
def test_bad_spec_stops_before_any_file_is_written(case, tmp_path, capsys):
    spec, name, words = BAD[case]
    path = write_spec(tmp_path / 'bad.yaml', spec)
    out = tmp_path / 'ds'
    assert main(['dataset', str(path), '--out', str(out), '--quiet']) == 2
    err = capsys.readouterr().err
    assert f'invalid parameter {name}:' in err and words in err, err
    assert not out.exists()


def test_unwritable_directory_stops_before_any_run(spec_file, tmp_path, capsys):
    blocker = tmp_path / 'a_file'
    blocker.write_text('')
    assert main(['dataset', str(spec_file), '--out', str(blocker / 'ds'), '--quiet']) == 2
    err = capsys.readouterr().err
    assert 'invalid parameter --out:' in err and 'not a writable directory' in err, err


def test_a_failing_run_is_recorded_and_the_sweep_goes_on(tmp_path, capsys):
    spec = _bad(formats=['h5'], random=None, seed=None, params={'duration_s': 0.1})
    path = write_spec(tmp_path / 'two.yaml', spec)
    out = tmp_path / 'ds'
    (out / 'runs' / 'run_00001.h5' / 'in_the_way').mkdir(parents=True)   # rename fails
    assert main(['dataset', str(path), '--out', str(out), '--workers', '0', '--quiet']) == 1
    rows = manifest(out)
    assert [r['status'] for r in rows] == ['ok', 'failed', 'ok']
    assert 'run_00001.h5' in rows[1]['reason'] and rows[1]['samples'] is None
    assert not list((out / 'runs').glob('.part-*'))
    with h5py.File(out / rows[2]['file_h5'], 'r') as f:
        assert len(f['time_s']) == f.attrs['samples_expected'] == 5120
    # the directory now belongs to this spec: another one is refused, nothing run
    spec['params']['duration_s'] = 0.2
    write_spec(path, spec)
    before = digests(out)
    assert main(['dataset', str(path), '--out', str(out), '--workers', '0', '--quiet']) == 2
    err = capsys.readouterr().err
    assert 'invalid parameter --out:' in err and 'another spec' in err, err
    assert digests(out) == before


def test_dry_run_lists_the_runs_and_writes_nothing(spec_file, tmp_path, capsys):
    out = tmp_path / 'ds'
    assert main(['dataset', str(spec_file), '--out', str(out), '--dry-run']) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in lines] == [f'run_{i:05d}' for i in range(N_RUNS)]
    first = json.loads(lines[0].split(' ', 1)[1])
    assert first['cracked'] is False and first['severity'] == 'healthy'
    assert not out.exists()


def test_the_example_spec_is_valid_with_every_class():
    from gear_vib_sim.apps.dataset import load_spec
    spec = load_spec(ROOT / 'config' / 'dataset_example.yaml')
    assert len(spec.runs) == 36
    assert {r.labels['severity'] for r in spec.runs} == {'healthy', 'incipient', 'moderate',
                                                         'severe'}
    assert len({r.values['noise_seed'] for r in spec.runs}) == 36
