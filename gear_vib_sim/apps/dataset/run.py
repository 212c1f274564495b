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
One run of a sweep, as a worker executes it: simulate, write, then rename.

:func:`execute` streams the run (:func:`gear_vib_sim.apps.streaming.simulate_to`) into a
private directory ``runs/.part-<run>-<pid>-<random>`` and moves each finished file to its
name (``runs/run_00017.h5``, ``runs/run_00017.bag/``) only after every writer closed, so
a run cut off (a killed worker, a killed sweep) never leaves a file under its final name;
:func:`is_complete` is the test a resumed sweep applies.  BLAS is held to one thread
(threadpoolctl), so the samples are bit-identical whichever process computes them.
"""
from __future__ import annotations

import os
from pathlib import Path
import shutil
import socket
import time
from typing import Any, Mapping
import uuid

from .spec import DURATION, FORMATS
from ..streaming import NpzWriter, RecordingWriter, simulate_to
from ...physics.params import ParameterError

__all__ = ['execute', 'output_paths', 'is_complete', 'RUNS', 'PART']

RUNS = 'runs'
"""The subdirectory of a data set that holds the runs' files."""
PART = '.part-'
"""Prefix of the directories runs are written in before they are renamed."""


def output_paths(out_dir: str | Path, name: str, formats) -> dict[str, Path]:
    """Return {format: final path} of a run's files."""
    return {f: Path(out_dir) / RUNS / f'{name}{FORMATS[f]}' for f in formats}


def is_complete(path: Path, fmt: str) -> bool:
    """Return whether a run's file is there under its final name (so it was finished)."""
    if fmt == 'bag':
        return path.is_dir() and (path / 'metadata.yaml').is_file()
    return path.is_file()


def _writer(path: Path, fmt: str) -> RecordingWriter:
    if fmt == 'h5':
        from ..hdf5 import Hdf5Writer
        return Hdf5Writer(path)
    if fmt == 'bag':
        from ..bag import BagWriter
        return BagWriter(path)
    return NpzWriter(path)


def _move(src: Path, dst: Path) -> None:
    """Rename a finished file or bag directory to its final name (replacing a stale one)."""
    if dst.is_dir() and not dst.is_symlink() and src.is_dir():
        shutil.rmtree(dst)
    os.replace(src, dst)


def _reason(exc: BaseException) -> str:
    if isinstance(exc, ParameterError):
        return f'invalid parameter {exc.name}: {exc.reason}'
    return f'{type(exc).__name__}: {exc}'


def execute(task: Mapping[str, Any]) -> dict[str, Any]:
    """
    Simulate one run and write its files; return its outcome (never raises for a run).

    ``task``: ``index``, ``name``, ``values`` (the run's parameters), ``formats``,
    ``channels``, ``dtype``, ``chunk_s``, ``out_dir``.  Returns a small dict (``index``,
    ``status`` 'ok' or 'failed', ``reason``, ``elapsed_s``, ``cpu_s`` (of the whole worker
    process meanwhile), ``samples``, ``worker``): no
    sample goes back to the caller, the files are the result.
    """
    from threadpoolctl import threadpool_limits
    start, cpu = time.perf_counter(), time.process_time()
    finals = output_paths(task['out_dir'], task['name'], task['formats'])
    part = (Path(task['out_dir']) / RUNS
            / f'{PART}{task["name"]}-{os.getpid()}-{uuid.uuid4().hex[:8]}')
    out = {'index': task['index'], 'status': 'ok', 'reason': '', 'samples': None,
           'worker': f'{socket.gethostname()}:{os.getpid()}'}
    try:
        part.mkdir()
        values = {k: v for k, v in task['values'].items()
                  if k not in (DURATION, 'required_mesh_harmonics')}
        writers = [_writer(part / p.name, f) for f, p in finals.items()]
        with threadpool_limits(limits=1):
            info = simulate_to(values, task['channels'], task['values'][DURATION], writers,
                               chunk_s=task['chunk_s'], dtype=task['dtype'])
        for p in finals.values():
            _move(part / p.name, p)
        part.rmdir()
        out['samples'] = info.samples
    except Exception as exc:          # a failing run is reported, the sweep goes on
        shutil.rmtree(part, ignore_errors=True)
        out.update(status='failed', reason=_reason(exc))
    out['elapsed_s'] = time.perf_counter() - start
    out['cpu_s'] = time.process_time() - cpu
    return out
