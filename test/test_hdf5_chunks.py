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
The HDF5 writer's own chunk encoding against HDF5's shuffle and deflate filters.

A chunk the writer encodes inflates to the bytes HDF5's shuffle filter stores for the same
values, and a file written chunk by chunk reads back with h5py (its filters, nothing of
ours) equal to the rows written, whichever deflate (ISA-L or zlib) and chunk split.
"""
import zlib

from gear_vib_sim.apps import hdf5
from gear_vib_sim.apps.hdf5 import encode_chunk, Hdf5Writer
from gear_vib_sim.apps.streaming import RunInfo
import h5py
import numpy as np
import pytest


def hdf5_stored_chunk(tmp_path, values: np.ndarray) -> bytes:
    """Return the chunk HDF5 itself stores for ``values`` (shuffle + gzip), inflated."""
    with h5py.File(tmp_path / 'ref.h5', 'w') as f:
        ds = f.create_dataset('x', data=values, chunks=values.shape, compression='gzip',
                              compression_opts=1, shuffle=True)
        mask, raw = ds.id.read_direct_chunk((0,))
    assert mask == 0
    return zlib.decompress(raw)


@pytest.mark.parametrize('dtype', [np.float32, np.float64, np.int64])
def test_an_encoded_chunk_is_what_the_hdf5_filters_store(tmp_path, dtype):
    rng = np.random.default_rng(3)
    values = (rng.standard_normal(5000) * 1e3).astype(dtype)
    ours = encode_chunk(values)
    assert zlib.decompress(ours) == hdf5_stored_chunk(tmp_path, values)
    level1 = encode_chunk(values, lambda raw: zlib.compress(raw, 1))
    assert zlib.decompress(level1) == zlib.decompress(ours)


def info_of(channels, dtype, samples, chunk):
    return RunInfo(tuple(channels), {c: 'x' for c in channels}, tuple(channels), 100.0, 0,
                   samples, 4, chunk, dtype, {'a': 1.0})


@pytest.mark.parametrize('deflate', ['default', 'zlib'])
@pytest.mark.parametrize('sizes', [[8, 8, 8], [8, 8, 3], [5], [8, 3, 5, 8], [2, 7, 7]])
def test_a_file_written_chunk_by_chunk_reads_back_as_written(tmp_path, monkeypatch,
                                                             deflate, sizes):
    if deflate == 'zlib':
        monkeypatch.setattr(hdf5, '_deflate', lambda: lambda raw: zlib.compress(raw, 6))
    rng = np.random.default_rng(len(sizes))
    channels = ['time_s', 'pinion_angle', 'a', 'b']
    total = sum(sizes)
    rows = rng.standard_normal((total, 4)) * 10.0 ** rng.integers(-20, 20, (total, 4))
    rows[0, 2], rows[1, 3] = 1e300, np.nan              # beyond float32; NaN
    w = Hdf5Writer(tmp_path / 'x.h5')
    w.begin(info_of(channels, 'float32', total, 8))
    pos = 0
    for n in sizes:
        w.write_chunk(pos, rows[pos:pos + n], [])
        pos += n
    w.close()
    with h5py.File(tmp_path / 'x.h5', 'r') as f:
        for i, c in enumerate(channels):
            with np.errstate(over='ignore'):
                want = rows[:, i].astype(np.float64 if i < 2 else np.float32)
            got = f[c][:]
            assert got.dtype == want.dtype and f[c].compression == 'gzip' and f[c].shuffle
            assert np.array_equal(got, want, equal_nan=True), (c, sizes)
