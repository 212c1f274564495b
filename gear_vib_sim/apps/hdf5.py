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
Recordings as HDF5 files (h5py): chunked, compressed, readable while they grow.

Layout of a file (every name is an HDF5 path):

* ``/<channel>`` (``time_s``, ``pinion_angle``, ``pinion_y_accel``, ...): one 1-D dataset
  per channel, chunked along time (one chunk per written chunk of the run), HDF5's gzip
  (deflate) filter after its byte shuffle; attributes ``unit`` and ``label`` (the
  vibration topic's channel label).  ``time_s`` and ``pinion_angle`` are float64, the
  others the run's ``dtype``.  The writer shuffles and deflates each chunk itself and
  hands it to HDF5 as stored (:func:`encode_chunk`): with ISA-L (the ``isal`` package)
  when it is installed, ten times faster than zlib for about 10 % more bytes, else with
  zlib.  Any HDF5 reader decodes either (docs/recording.md).
* ``/fault_state/<field>``: the labels as a time series, one entry per fault-state row
  (:data:`~gear_vib_sim.signal_processing.fault_state.FAULT_STATE_FIELDS`), and
  ``/fault_state/sample_index``: the first sample each row holds for.
* ``/params``: one attribute per parameter of the run; the root's ``params_json`` holds
  the same as JSON.  Root attributes: ``sample_rate_hz``, ``t0_ns``, ``samples_expected``
  (the length of a complete file), ``samples_per_message``, ``units_json``, ``format``.

The file is written in HDF5's single-writer / multiple-reader mode (SWMR): after each
chunk it is flushed and consistent on disk, so a reader opening it with ``swmr=True``
sees every whole chunk written so far, while it grows and after the writer died.  A
complete file has ``len(f['time_s']) == f.attrs['samples_expected']``.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .streaming import EXACT_CHANNELS, RecordingWriter, RunInfo
from ..signal_processing.fault_state import FAULT_STATE_FIELDS

__all__ = ['Hdf5Writer', 'FORMAT', 'encode_chunk']

FORMAT = 'gear_vib_sim recording 1'
ISAL_LEVEL = 2       # ISA-L's levels 1 and 2 run alike, 3 takes ten times longer
ZLIB_LEVEL = 1


def _deflate():
    """Return the deflate function (bytes -> zlib stream): ISA-L's if installed, else zlib's."""
    try:
        from isal import isal_zlib
    except ImportError:
        import zlib
        return lambda raw: zlib.compress(raw, ZLIB_LEVEL)
    return lambda raw: isal_zlib.compress(raw, ISAL_LEVEL)


def encode_chunk(values: np.ndarray, deflate=None) -> bytes:
    """
    Return a chunk as HDF5 stores it through the shuffle then the deflate filter.

    The shuffle filter groups byte k of every element (all first bytes, then all second
    bytes, ...); the deflate filter stores a zlib stream (RFC 1950) of that.  ``values``:
    the chunk's elements (1-D, in the dataset's type); ``deflate``: bytes -> zlib stream
    (default: ISA-L level :data:`ISAL_LEVEL` if installed, else zlib level
    :data:`ZLIB_LEVEL`).

    References
    ----------
    The HDF Group, "HDF5 User's Guide", chapter "HDF5 Datasets", section "Data
    Pipeline Filters" (shuffle: H5Z_FILTER_SHUFFLE, deflate: H5Z_FILTER_DEFLATE).

    """
    a = np.ascontiguousarray(values)
    shuffled = a.view(np.uint8).reshape(-1, a.itemsize).T.tobytes()
    return (deflate or _deflate())(shuffled)


def _attr(value):
    """Return a parameter value as HDF5 can store it in an attribute."""
    if isinstance(value, (list, tuple)):
        if all(isinstance(v, str) for v in value):
            return ','.join(value)
        return np.asarray(value, dtype=np.float64)
    return value


def _append(ds, values) -> None:
    """Append ``values`` to the 1-D dataset ``ds`` (HDF5's write, without h5py's indexing)."""
    from h5py import h5s
    data = np.ascontiguousarray(values, dtype=ds.dtype)
    dsid = ds.id
    m = dsid.shape[0]
    dsid.set_extent((m + len(data),))
    space = dsid.get_space()
    space.select_hyperslab((m,), (len(data),))
    dsid.write(h5s.create_simple((len(data),)), space, data)


class Hdf5Writer(RecordingWriter):
    """Writes a run into an HDF5 file in the layout of the module docstring."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self._file = None

    def begin(self, info: RunInfo) -> None:
        import h5py
        self.info = info
        f = h5py.File(self.path, 'w', libver='latest')
        self._file = f
        f.attrs['format'] = FORMAT
        f.attrs['sample_rate_hz'] = info.sample_rate_hz
        f.attrs['t0_ns'] = np.int64(info.t0_ns)
        f.attrs['samples_expected'] = np.int64(info.samples)
        f.attrs['samples_per_message'] = np.int64(info.samples_per_message)
        f.attrs['units_json'] = json.dumps(info.units)
        f.attrs['params_json'] = json.dumps(info.params)
        params = f.create_group('params')
        for name, value in info.params.items():
            params.attrs[name] = _attr(value)
        chunk = max(1, min(info.chunk_samples, info.samples))
        self._sets = []
        for name, lbl in zip(info.channels, info.labels):
            dtype = np.float64 if name in EXACT_CHANNELS else np.dtype(info.dtype)
            ds = f.create_dataset(name, shape=(0,), maxshape=(None,), dtype=dtype,
                                  chunks=(chunk,), compression='gzip', compression_opts=1,
                                  shuffle=True)
            ds.attrs['unit'] = info.units[name]
            ds.attrs['label'] = lbl
            self._sets.append(ds)
        group = f.create_group('fault_state')
        self._fault_sets = [group.create_dataset(k, shape=(0,), maxshape=(None,),
                                                 dtype=np.float64, chunks=(64,))
                            for k in FAULT_STATE_FIELDS]
        self._fault_index = group.create_dataset('sample_index', shape=(0,), maxshape=(None,),
                                                 dtype=np.int64, chunks=(64,))
        f.swmr_mode = True
        self._n = 0
        self._deflate = _deflate()

    def write_chunk(self, first_index, rows, fault_states) -> None:
        n = rows.shape[0]
        chunk = self._sets[0].chunks[0]
        whole = self._n % chunk == 0 and n <= chunk    # the run's chunks always are
        for i in range(len(self._sets) - 1, -1, -1):   # time_s (column 0) last
            ds = self._sets[i]
            ds.resize((self._n + n,))
            if not whole:                                # HDF5's own filters
                ds[self._n:] = rows[:, i]
                continue
            part = np.zeros(chunk, dtype=ds.dtype)      # a whole chunk, padded at the end
            with np.errstate(over='ignore'):            # beyond float32: inf, as HDF5 does
                part[:n] = rows[:, i]
            ds.id.write_direct_chunk((self._n,), encode_chunk(part, self._deflate))
        if fault_states:
            _append(self._fault_index, [idx for idx, _ in fault_states])
            table = np.asarray([row for _, row in fault_states], dtype=np.float64)
            for j, ds in enumerate(self._fault_sets):
                _append(ds, table[:, j])
        self._n += n
        self._file.flush()

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None
