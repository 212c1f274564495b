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
gear-vib simulate streamed to disk: bags read back without ROS, HDF5 files with h5py.

The bags are read with two libraries other than the writer's code path: ``mcap`` +
``mcap_ros2`` decode every message with the schema embedded in the file, ``rosbags``
reads metadata.yaml as rosbag2 does.  The samples are compared with the simulator core
stepped directly, the stamps with the sample index arithmetic of the contract.
"""
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

from gear_vib_sim.physics.params import DEFAULT_CHANNELS
from gear_vib_sim.signal_processing.fault_state import FAULT_STATE_FIELDS
import h5py
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import numpy as np
import pytest
from rosbags.rosbag2 import Reader
import yaml

ROOT = Path(__file__).resolve().parents[1]
FS = 51200
PARAMS = ['-p', 'noise_accel_mps2:=3.0', '-p', 'noise_seed:=7', '-p', 'crack_depth_m:=1e-3',
          '-p', 'crack_length_m:=0.012']
MODEL = {'noise_accel_mps2': 3.0, 'noise_seed': 7, 'crack_depth_m': 1e-3,
         'crack_length_m': 0.012}
COLUMNS = ['time_s', 'pinion_angle', *DEFAULT_CHANNELS]


def gear_vib(*args, check=True):
    proc = subprocess.run([sys.executable, '-m', 'gear_vib_sim.apps.cli', *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=300,
                          env=dict(os.environ, PYTHONPATH=str(ROOT)))
    if check:
        assert proc.returncode == 0, proc.stderr
    return proc


@pytest.fixture(scope='module')
def reference(tmp_path_factory):
    """1.5 s of the simulator core, stepped in one call (no writer involved)."""
    return stepped(int(1.5 * FS), tmp_path_factory.mktemp('reference'))


def stepped(n: int, tmp: Path) -> dict:
    """
    Return n samples of the simulator core stepped in one call, in a process of its own.

    With the environment the command gets: bit-exact equality needs the same BLAS
    threading (another thread count sums in another order, 1e-13 apart).
    """
    out = tmp / 'ref.npz'
    script = (f'import numpy as np\n'
              f'from gear_vib_sim.physics.params import resolve\n'
              f'from gear_vib_sim.physics.simulator import Simulator\n'
              f'sim = Simulator(resolve({MODEL!r}), channels={COLUMNS!r})\n'
              f'np.savez({str(out)!r}, **sim.step({n}))\n')
    subprocess.run([sys.executable, '-c', script], cwd=ROOT, check=True, timeout=300,
                   env=dict(os.environ, PYTHONPATH=str(ROOT)))
    with np.load(out) as f:
        return {c: f[c] for c in COLUMNS}


@pytest.fixture(scope='module')
def run(tmp_path_factory):
    d = tmp_path_factory.mktemp('run')
    gear_vib('simulate', '--duration', '1.5', '--out', str(d / 'bag'), '--out',
             str(d / 'run.h5'), '--chunk-s', '0.3', '--quiet', *PARAMS)
    return d


def read_mcap(bag: Path):
    """(topic, log time, decoded message) of every message, decoded by the embedded schema."""
    (path,) = bag.glob('*.mcap')
    out = []
    with open(path, 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            assert schema.encoding == 'ros2msg' and schema.name == \
                'std_msgs/msg/Float64MultiArray'
            out.append((channel.topic, message.log_time, decoded))
    return out


def stamp_fields(label: str) -> dict:
    head, *items = label.split(';')
    assert head == 'samples'
    return dict(item.split('=') for item in items)


def test_bag_metadata_is_what_rosbag2_reads(run):
    with Reader(run / 'bag') as reader:
        topics = {c.topic: c for c in reader.connections}
        assert set(topics) == {'/vibration', '/fault_state'}
        # 1.5 s in messages of 0.02 s; a fault-state row at 0 s and 1 s
        assert topics['/vibration'].msgcount == 75
        assert topics['/fault_state'].msgcount == 2
        assert reader.message_count == 77
        qos = topics['/fault_state'].ext.offered_qos_profiles[0]
        assert qos.durability.name == 'TRANSIENT_LOCAL' and qos.reliability.name == 'RELIABLE'
        assert topics['/vibration'].ext.offered_qos_profiles[0].reliability.name == \
            'BEST_EFFORT'
    info = yaml.safe_load((run / 'bag' / 'metadata.yaml').read_text())
    info = info['rosbag2_bagfile_information']
    assert info['storage_identifier'] == 'mcap' and info['version'] == 8
    assert info['duration']['nanoseconds'] == 1_500_000_000
    assert list(info['relative_file_paths']) == [
        p.name for p in (run / 'bag').glob('*.mcap')]


def test_bag_samples_are_continuous_and_equal_the_simulator(run, reference):
    msgs = [m for m in read_mcap(run / 'bag') if m[0] == '/vibration']
    expected_next = 0
    rows = []
    for topic, log_time, msg in msgs:
        samples, channels = msg.layout.dim
        fields = stamp_fields(samples.label)
        assert int(fields['first_index']) == expected_next       # no gap, no repeat
        assert fields['t0_ns'] == '0' and float(fields['rate_hz']) == FS
        assert channels.label.split(',') == [
            'time_s', 'pinion_angle_rad', 'pinion_x_accel_mps2', 'pinion_y_accel_mps2',
            'gear_x_accel_mps2', 'gear_y_accel_mps2', 'pinion_x_disp_m', 'pinion_y_disp_m',
            'gear_x_disp_m', 'gear_y_disp_m']
        n = samples.size
        assert samples.stride == n * channels.size and channels.stride == channels.size
        # logged when the live node would publish it: at the sample after its last
        assert log_time == round((expected_next + n) * 1e9 / FS)
        rows.append(np.asarray(msg.data).reshape(n, channels.size))
        expected_next += n
    assert expected_next == int(1.5 * FS)
    data = np.concatenate(rows)
    for i, c in enumerate(COLUMNS[1:], start=1):
        np.testing.assert_array_equal(data[:, i], reference[c], err_msg=c)
    # time_s: the ROS time of each sample, rounded to the nanosecond as the contract says
    k = np.arange(len(data), dtype=np.int64)
    np.testing.assert_array_equal(data[:, 0], (2 * k * 10**9 + FS) // (2 * FS) * 1e-9)


def test_bag_fault_state_carries_the_labels(run):
    faults = [m for m in read_mcap(run / 'bag') if m[0] == '/fault_state']
    assert [m[1] for m in faults] == [0, 1_000_000_000]
    for _, _, msg in faults:
        assert msg.layout.dim[1].label.split(',') == list(FAULT_STATE_FIELDS)
        row = dict(zip(FAULT_STATE_FIELDS, msg.data))
        assert row['crack_depth_m'] == 1e-3 and row['crack_length_m'] == 0.012
        assert row['pinion_speed_rpm'] == 2000.0 and row['crack_through_width'] == 0.0
    assert [stamp_fields(m[2].layout.dim[0].label)['first_index'] for m in faults] == \
        ['0', str(FS)]


def test_hdf5_file_has_units_rate_params_and_labels(run, reference):
    with h5py.File(run / 'run.h5', 'r', swmr=True) as f:
        assert f.attrs['sample_rate_hz'] == FS
        assert f.attrs['samples_expected'] == len(f['time_s']) == int(1.5 * FS)
        assert f['pinion_y_accel'].attrs['unit'] == 'm/s^2'
        assert f['pinion_y_disp'].attrs['unit'] == 'm'
        assert f['params'].attrs['crack_depth_m'] == 1e-3
        assert f['params'].attrs['noise_seed'] == 7
        assert f['pinion_y_accel'].compression == 'gzip'
        assert f['pinion_y_accel'].chunks == (int(0.3 * FS),)
        for c in COLUMNS[1:]:
            np.testing.assert_array_equal(f[c][:], reference[c], err_msg=c)
        np.testing.assert_array_equal(f['fault_state/sample_index'][:], [0, FS])
        np.testing.assert_array_equal(f['fault_state/crack_length_m'][:], [0.012, 0.012])


def test_samples_do_not_depend_on_the_chunk_size(tmp_path, run):
    for chunk in ('0.02', '1.0'):
        gear_vib('simulate', '--duration', '1.5', '--out', str(tmp_path / f'{chunk}.h5'),
                 '--out', str(tmp_path / f'bag{chunk}'), '--chunk-s', chunk, '--quiet',
                 *PARAMS)
    base = read_mcap(run / 'bag')
    with h5py.File(run / 'run.h5', 'r') as ref:
        for chunk in ('0.02', '1.0'):
            with h5py.File(tmp_path / f'{chunk}.h5', 'r') as f:
                for c in COLUMNS:
                    np.testing.assert_array_equal(f[c][:], ref[c][:], err_msg=c)
                for k in ('sample_index', *FAULT_STATE_FIELDS):
                    np.testing.assert_array_equal(f['fault_state'][k][:],
                                                  ref['fault_state'][k][:])
            other = read_mcap(tmp_path / f'bag{chunk}')
            assert len(other) == len(base)
            for (ta, la, a), (tb, lb, b) in zip(base, other):
                assert (ta, la, a.layout.dim[0].label) == (tb, lb, b.layout.dim[0].label)
                np.testing.assert_array_equal(a.data, b.data)


def test_float32_halves_the_channels_but_keeps_time_and_angle_exact(tmp_path, reference):
    gear_vib('simulate', '--duration', '1.5', '--out', str(tmp_path / 'f.h5'), '--dtype',
             'float32', '--quiet', *PARAMS)
    with h5py.File(tmp_path / 'f.h5', 'r') as f:
        assert f['pinion_y_accel'].dtype == np.float32
        assert f['time_s'].dtype == f['pinion_angle'].dtype == np.float64
        np.testing.assert_array_equal(f['pinion_y_accel'][:],
                                      reference['pinion_y_accel'].astype(np.float32))
        np.testing.assert_array_equal(f['pinion_angle'][:], reference['pinion_angle'])


def test_an_existing_bag_directory_is_refused_and_nothing_is_written(tmp_path):
    (tmp_path / 'bag').mkdir()
    proc = gear_vib('simulate', '--duration', '1', '--out', str(tmp_path / 'a.h5'),
                    '--out', str(tmp_path / 'bag'), '--quiet', check=False)
    assert proc.returncode == 2
    assert '--out' in proc.stderr and 'exists' in proc.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ['bag']
    assert not any((tmp_path / 'bag').iterdir())


PEAK = """
import resource, sys
from gear_vib_sim.apps.cli import main
rc = main(sys.argv[1:])
print('PEAK_KB', resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)
sys.exit(rc)
"""


def peak_rss_kb(*args) -> int:
    proc = subprocess.run([sys.executable, '-c', PEAK, *args], cwd=ROOT, capture_output=True,
                          text=True, timeout=300, env=dict(os.environ, PYTHONPATH=str(ROOT)))
    assert proc.returncode == 0, proc.stderr
    return int(proc.stdout.split('PEAK_KB')[1])


def test_peak_memory_does_not_grow_with_the_duration(tmp_path):
    """
    Peak RSS of 30 s and of 120 s simulated, both to a bag and an HDF5 file: within 10 %.

    Past the first seconds: the writers' and the allocator's working set settles within
    about 20 s (2 s: 250 MB, 20 s: 319 MB, 80 s: 329 MB).
    """
    peaks = {}
    for seconds in (30, 120):
        peaks[seconds] = peak_rss_kb(
            'simulate', '--duration', str(seconds), '--out', str(tmp_path / f'b{seconds}'),
            '--out', str(tmp_path / f'{seconds}.h5'), '--quiet')
    # 90 s more held in memory would add 90 * 51200 * 10 * 8 B = 369 MB
    assert peaks[120] < 1.10 * peaks[30], peaks


def test_a_killed_run_leaves_an_hdf5_file_readable_to_the_last_whole_chunk(tmp_path):
    path = tmp_path / 'k.h5'
    proc = subprocess.Popen([sys.executable, '-m', 'gear_vib_sim.apps.cli', 'simulate',
                             '--duration', '600', '--out', str(path), '--chunk-s', '0.5',
                             '--quiet', *PARAMS], cwd=ROOT,
                            env=dict(os.environ, PYTHONPATH=str(ROOT)))
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            time.sleep(0.2)
            if path.exists():
                try:
                    with h5py.File(path, 'r', swmr=True) as f:   # a reader while it grows
                        if len(f['time_s']) >= 2 * FS:
                            break
                except OSError:
                    pass
        else:
            pytest.fail('the run wrote no 2 s within 120 s')
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    with h5py.File(path, 'r', swmr=True) as f:
        n = min(len(f[c]) for c in COLUMNS)
        assert n >= 2 * FS and n % (FS // 2) == 0
        assert f.attrs['samples_expected'] == 600 * FS > n
        block = stepped(n, path.parent)
        for c in COLUMNS[1:]:
            np.testing.assert_array_equal(f[c][:n], block[c], err_msg=c)
