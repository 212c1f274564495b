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
A simulated run streamed to disk in chunks: any duration in bounded memory.

:func:`simulate_to` steps the simulator one chunk at a time and hands every chunk to
each writer (:class:`RecordingWriter`): a ROS 2 bag (:mod:`.bag`), an HDF5 file
(:mod:`.hdf5`) or an ``.npz`` file (:class:`NpzWriter`, which keeps the run in memory
and suits short runs only).  The chunk only sets how much is computed and written at a
time: the samples do not depend on it (the simulator's step is exact whatever the split,
:meth:`gear_vib_sim.physics.simulator.Simulator.step`).

The stream follows the live simulator node: vibration messages of ``publish_period_s``
with exact stamps (:class:`gear_vib_sim.signal_processing.stream.Stamp`), a fault-state
row (:mod:`gear_vib_sim.signal_processing.fault_state`) at the first sample and every
``fault_state_period_s`` of simulated time, both on message boundaries.
"""
from __future__ import annotations

from dataclasses import dataclass
import math
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from ..physics.equations import CHANNEL_UNITS
from ..physics.params import ParameterError, SIMULATOR_SPECS
from ..physics.simulator import Simulator
from ..signal_processing import stream
from ..signal_processing.fault_state import fault_state_row

__all__ = ['RunInfo', 'RecordingWriter', 'NpzWriter', 'simulate_to', 'writer_for',
           'DTYPES', 'EXACT_CHANNELS']

DTYPES = ('float64', 'float32')
EXACT_CHANNELS = (stream.TIME, stream.SHAFT)
"""Channels always kept in float64: times and the unwrapped angle need its resolution."""


@dataclass(frozen=True)
class RunInfo:
    """What a writer needs to know about a run before its first sample."""

    channels: tuple[str, ...]          # channel names, time_s first
    units: dict[str, str]              # channel -> unit
    labels: tuple[str, ...]            # channel labels of the vibration messages
    sample_rate_hz: float
    t0_ns: int                         # ROS time of sample 0
    samples: int                       # samples the run will have when complete
    samples_per_message: int
    chunk_samples: int
    dtype: str                         # of the channels but EXACT_CHANNELS (array formats)
    params: dict[str, Any]             # every parameter of the run

    def stamp(self, first_index: int) -> stream.Stamp:
        """Return the stamp of the block that starts at sample ``first_index``."""
        return stream.Stamp(self.t0_ns, int(first_index), self.sample_rate_hz)


class RecordingWriter:
    """
    Interface of a writer: :meth:`begin`, then chunks in order, then :meth:`close`.

    ``fault_states`` of a chunk are (sample index, row) pairs with the index on a
    message boundary inside the chunk; ``rows`` is the (n, c) float64 array of the
    chunk's samples in the order of :attr:`RunInfo.channels`.
    """

    def begin(self, info: RunInfo) -> None:
        raise NotImplementedError

    def write_chunk(self, first_index: int, rows: np.ndarray,
                    fault_states: Sequence[tuple[int, list[float]]]) -> None:
        raise NotImplementedError

    def close(self) -> None:
        raise NotImplementedError

    def abort(self) -> None:
        """Stop after an error: keep what is on disk, write no completion mark."""
        self.close()


class NpzWriter(RecordingWriter):
    """An ``.npz`` recording (:mod:`.recording`): held in memory, written at the end."""

    def __init__(self, path: str | Path, compress: bool = False) -> None:
        self.path = Path(path)
        self.compress = compress

    def begin(self, info: RunInfo) -> None:
        self.info = info
        self.parts: list[np.ndarray] = []

    def write_chunk(self, first_index, rows, fault_states) -> None:
        self.parts.append(rows.copy())

    def close(self) -> None:
        from .recording import save_recording
        info = self.info
        rows = np.concatenate(self.parts) if self.parts else np.zeros((0, len(info.channels)))
        data = {c: rows[:, i].astype(np.float64 if c in EXACT_CHANNELS else info.dtype)
                for i, c in enumerate(info.channels)}
        save_recording(self.path, data, info.sample_rate_hz, info.units, info.params,
                       compress=self.compress)

    def abort(self) -> None:
        self.parts = []


def writer_for(path: str | Path, compress: bool = False) -> RecordingWriter:
    """
    Return the writer of an output path, chosen by its suffix.

    ``.npz``: :class:`NpzWriter`; ``.h5`` / ``.hdf5``: an HDF5 file (:mod:`.hdf5`);
    anything else: a ROS 2 bag directory in MCAP storage (:mod:`.bag`), which must not
    exist yet (as ``ros2 bag record`` refuses an existing one).  Raises
    :class:`~gear_vib_sim.physics.params.ParameterError` naming ``--out`` otherwise.
    """
    p = Path(path)
    suffix = p.suffix.lower()
    if not p.parent.is_dir():
        raise ParameterError('--out', f'{p}: the directory {p.parent} does not exist')
    if suffix == '.npz':
        return NpzWriter(p, compress)
    if suffix in ('.h5', '.hdf5'):
        from .hdf5 import Hdf5Writer
        return Hdf5Writer(p)
    if p.exists():
        raise ParameterError('--out', f'{p} exists already: a bag is written into a new '
                             'directory')
    from .bag import BagWriter
    return BagWriter(p)


def simulate_to(values: Mapping[str, Any], channels: Sequence[str], duration_s: float,
                writers: Sequence[RecordingWriter], *, chunk_s: float = 1.0,
                dtype: str = 'float64', t0_ns: int = 0,
                progress: Callable[[int, int], None] | None = None) -> RunInfo:
    """
    Simulate ``duration_s`` and stream it chunk by chunk into every writer.

    ``values``: parameters (model, plus the simulator node's ``publish_period_s`` and
    ``fault_state_period_s`` if given); ``channels``: names from
    :data:`gear_vib_sim.physics.equations.CHANNELS` (``time_s`` and ``pinion_angle`` are
    added when missing); ``chunk_s``: simulated seconds computed and written at a time,
    rounded to a whole number of messages; ``dtype``: of the array formats' channels
    (``time_s`` and ``pinion_angle`` stay float64); ``t0_ns``: ROS time of sample 0;
    ``progress(done, total)`` is called after each chunk.  Raises
    :class:`~gear_vib_sim.physics.params.ParameterError` for a bad argument before any
    writer is opened.  Returns the run's :class:`RunInfo`.
    """
    if not (duration_s > 0 and math.isfinite(duration_s)):
        raise ParameterError('--duration', 'must be a positive number of seconds')
    if not (chunk_s > 0 and math.isfinite(chunk_s)):
        raise ParameterError('--chunk-s', 'must be a positive number of seconds')
    if dtype not in DTYPES:
        raise ParameterError('--dtype', f'must be one of {", ".join(DTYPES)}')
    if int(t0_ns) != t0_ns or t0_ns < 0:
        raise ParameterError('--t0-ns', 'must be a non-negative integer of nanoseconds')
    run = {k: values.get(k, SIMULATOR_SPECS[k].default)
           for k in ('publish_period_s', 'fault_state_period_s')}
    names = [stream.TIME, stream.SHAFT] + [c for c in channels if c not in EXACT_CHANNELS]
    sim = Simulator(values, channels=names)
    fs = sim.sample_rate
    names = list(sim.channels)
    spm = max(1, round(run['publish_period_s'] * fs))
    chunk = max(1, round(chunk_s * fs / spm)) * spm
    fault_every = max(1, round(run['fault_state_period_s'] * fs / spm)) * spm
    total = int(round(duration_s * fs))
    units = {c: CHANNEL_UNITS[c] for c in names}
    info = RunInfo(tuple(names), units, tuple(stream.label(c, units[c]) for c in names),
                   float(fs), int(t0_ns), total, spm, chunk, dtype,
                   {**dict(values), **run})
    opened: list[RecordingWriter] = []
    try:
        for w in writers:
            w.begin(info)
            opened.append(w)
        done = 0
        while done < total:
            end = min(done + chunk, total)
            rows, faults = _chunk(sim, values, info, fault_every, done, end)
            for w in opened:
                w.write_chunk(done, rows, faults)
            done = end
            if progress is not None:
                progress(done, total)
    except BaseException:
        for w in opened:
            w.abort()
        raise
    for w in opened:
        w.close()
    return info


def _chunk(sim: Simulator, values: Mapping[str, Any], info: RunInfo, fault_every: int,
           start: int, end: int) -> tuple[np.ndarray, list[tuple[int, list[float]]]]:
    """
    Step samples [start, end) and return their (n, c) rows and fault-state rows.

    The rows of :func:`gear_vib_sim.signal_processing.stream.encode` with the chunk's
    stamp (``time_s`` from the stamp's exact times), each channel written once into its
    column; the simulator is stepped up to each fault-state row on the way.
    """
    names = info.channels
    rows = np.empty((end - start, len(names)))
    faults, pos = [], start
    while pos < end:
        if pos % fault_every == 0:
            faults.append((pos, fault_state_row(values, sim.nominal_rpm,
                                                info.stamp(pos).time_ns() * 1e-9)))
        stop = min(end, (pos // fault_every + 1) * fault_every)
        part = sim.step(stop - pos)
        for i, c in enumerate(names):
            if c != stream.TIME:
                rows[pos - start:stop - start, i] = part[c]
        pos = stop
    rows[:, names.index(stream.TIME)] = info.stamp(start).times_ns(end - start) * 1e-9
    return rows, faults
