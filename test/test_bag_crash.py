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
A bag whose writer was killed (kill -9): what a reader gets, and gear-vib bag-reindex.

The killed bag has no metadata.yaml and no MCAP summary: rosbags refuses it, a streaming
MCAP reader gets every message of the whole chunks.  ``gear-vib bag-reindex`` makes it a
complete bag again holding exactly those messages, byte for byte the first messages of
an uninterrupted run with the same parameters.
"""
from __future__ import annotations

from pathlib import Path
import signal
import subprocess
import sys
import time

from mcap.exceptions import McapError
from mcap.records import Message
from mcap.stream_reader import StreamReader
import pytest
from rosbags.rosbag2 import Reader
from rosutil import node_env, ROOT
from test_bag_metadata import keys, REFERENCE
import yaml

ARGS = ['--channels', 'pinion_y_accel', '-p', 'noise_accel_mps2:=20.0', '-p',
        'noise_seed:=9', '--chunk-s', '0.5', '--quiet']


def cli(*args: str, **kw) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, '-m', 'gear_vib_sim.apps.cli', *args],
                            env=node_env(), cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **kw)


def streamed(path: Path) -> list[bytes]:
    """Messages a streaming MCAP reader gets from a file, up to its first damaged record."""
    out = []
    with path.open('rb') as f:
        try:
            for rec in StreamReader(f, emit_chunks=False).records:
                if isinstance(rec, Message):
                    out.append(bytes(rec.data))
        except (McapError, EOFError, ValueError):
            pass
    return out


def bag_messages(path: Path) -> dict[str, list[tuple[int, bytes]]]:
    out: dict[str, list] = {}
    with Reader(path) as reader:
        for c, t, raw in reader.messages():
            out.setdefault(c.topic, []).append((t, bytes(raw)))
    return out


@pytest.fixture(scope='module')
def killed(tmp_path_factory):
    tmp = tmp_path_factory.mktemp('crash')
    ref, cut = tmp / 'ref', tmp / 'cut'
    done = cli('simulate', '--duration', '12', '--out', str(ref), *ARGS)
    _, err = done.communicate(timeout=300)
    assert done.returncode == 0, err
    proc = cli('simulate', '--duration', '600', '--out', str(cut), *ARGS)
    mcap_file = cut / 'cut.mcap'
    end = time.monotonic() + 120
    while not (mcap_file.is_file() and mcap_file.stat().st_size > 2.5 * 2**20):
        assert proc.poll() is None and time.monotonic() < end, 'the run did not get going'
        time.sleep(0.01)
    proc.send_signal(signal.SIGKILL)
    proc.communicate()
    return ref, cut


def test_a_killed_bag_has_its_whole_chunks_and_no_metadata(killed):
    ref, cut = killed
    assert not (cut / 'metadata.yaml').exists()
    with pytest.raises(Exception):          # rosbags: no metadata.yaml, no summary
        Reader(cut).open()
    got = streamed(cut / 'cut.mcap')
    want = bag_messages(ref)
    every = {m for topic in ('/vibration', '/fault_state') for _, m in want[topic]}
    assert got and set(got) <= every


def test_bag_reindex_makes_it_complete_with_the_runs_first_messages(killed):
    ref, cut = killed
    before = streamed(cut / 'cut.mcap')
    done = cli('bag-reindex', str(cut))
    _, err = done.communicate(timeout=120)
    assert done.returncode == 0, err
    got, want = bag_messages(cut), bag_messages(ref)
    assert sum(len(v) for v in got.values()) == len(before)
    for topic, msgs in got.items():
        assert 0 < len(msgs) < len(want[topic])
        assert msgs == want[topic][:len(msgs)], topic      # same times and bytes, no gap
    meta = yaml.safe_load((cut / 'metadata.yaml').read_text())
    assert keys(meta) == keys(yaml.safe_load(REFERENCE.read_text()))
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in meta['rosbag2_bagfile_information']['topics_with_message_count']}
    assert counts == {t: len(v) for t, v in got.items()}
    qos = {t['topic_metadata']['name']: t['topic_metadata']['offered_qos_profiles']
           for t in meta['rosbag2_bagfile_information']['topics_with_message_count']}
    ref_meta = yaml.safe_load((ref / 'metadata.yaml').read_text())
    assert qos == {t['topic_metadata']['name']: t['topic_metadata']['offered_qos_profiles']
                   for t in ref_meta['rosbag2_bagfile_information']
                   ['topics_with_message_count']}
    assert not (cut / '.reindex').exists()


def test_bag_reindex_refuses_a_directory_without_one_mcap(tmp_path):
    done = cli('bag-reindex', str(tmp_path))
    _, err = done.communicate(timeout=60)
    assert done.returncode == 2 and 'one .mcap file' in err and 'Traceback' not in err
