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
Running a sweep: serially or on dask.distributed, resumable, with a progress bar.

:func:`run_sweep` takes a checked :class:`~.spec.Spec` and a directory.  It skips every
run whose files are complete (:func:`.run.is_complete`), submits the others, one task per
run, to a dask cluster (a ``LocalCluster`` of one single-threaded worker process per
core by default, or the scheduler at ``--scheduler``) or runs them in this process
(``workers=0``), and writes the manifest (:mod:`.manifest`) once every run has an
outcome.  Workers write their own files (:func:`.run.execute`); only parameters go to
them and only a few numbers come back.  A worker that dies is replaced and its run
submitted again by dask (up to ``distributed.scheduler.allowed-failures`` times, then
the run is recorded as failed).
"""
from __future__ import annotations

from dataclasses import dataclass
import fcntl
import json
import logging
import os
from pathlib import Path
import shutil
import sys
from typing import Any, Callable
import uuid

from .manifest import MANIFEST, write_manifest
from .run import execute, is_complete, output_paths, PART, RUNS
from .spec import DURATION, Spec
from ...physics.params import ParameterError

__all__ = ['run_sweep', 'SweepResult', 'BLAS_ENV', 'DATASET_FILE']

BLAS_ENV = {'OPENBLAS_NUM_THREADS': '1', 'OMP_NUM_THREADS': '1', 'MKL_NUM_THREADS': '1'}
"""Set in every local worker before numpy loads, as the ROS nodes do."""
DATASET_FILE = 'dataset.json'
_FORMAT = 'gear_vib_sim dataset 1'


@dataclass(frozen=True)
class SweepResult:
    """What a sweep did: the manifest's path and how many runs ran, resumed, failed."""

    manifest: Path
    runs: int
    ran: int
    resumed: int
    failed: int


def default_workers() -> int:
    """Return the number of cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:        # not on Linux
        return max(1, os.cpu_count() or 1)


def _prepare(out: Path, spec: Spec):
    """Create and lock the directory, check it belongs to this spec; return the lock."""
    try:
        (out / RUNS).mkdir(parents=True, exist_ok=True)
        probe = out / RUNS / f'.probe-{os.getpid()}'
        probe.write_bytes(b'')
        probe.unlink()
        lock = open(out / '.lock', 'w')
    except OSError as exc:
        raise ParameterError('--out', f'{out} is not a writable directory: '
                                      f'{exc.strerror or exc}') from None
    try:
        fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        lock.close()
        raise ParameterError('--out', f'another gear-vib dataset is writing into {out}') from None
    meta = out / DATASET_FILE
    want = {'format': _FORMAT, 'fingerprint': spec.fingerprint(), 'runs': len(spec.runs),
            'formats': list(spec.formats)}
    if meta.exists():
        try:
            have = json.loads(meta.read_text())
        except (OSError, ValueError):
            have = {}
        if have.get('fingerprint') != want['fingerprint']:
            lock.close()
            raise ParameterError('--out', f'{out} holds the data set of another spec '
                                          f'({DATASET_FILE}); write to a new directory')
    else:
        tmp = meta.with_name(f'.{meta.name}.tmp')
        tmp.write_text(json.dumps(want, indent=1) + '\n')
        os.replace(tmp, meta)
    (out / 'spec.yaml').write_text(spec.text)
    return lock


def _clean_parts(out: Path) -> None:
    """Remove what runs cut off left behind (never under a final name)."""
    for p in (out / RUNS).glob(f'{PART}*'):
        shutil.rmtree(p, ignore_errors=True)


def _previous(path: Path) -> dict[str, dict[str, Any]]:
    """Return the rows of an earlier manifest of this directory by run name ({} if none)."""
    try:
        from .manifest import read_rows
        return {r['name']: r for r in read_rows(path) if r['status'] == 'ok'}
    except Exception:           # no manifest yet, or an unreadable one: nothing to carry
        return {}


def _serial(tasks, done: Callable[[dict], None], ready: Callable[[], None]) -> None:
    ready()
    for task in tasks:
        done(execute(task))


def _on_dask(tasks, workers: int, scheduler: str | None, done: Callable[[dict], None],
             ready: Callable[[], None], log: Callable[[str], None]) -> None:
    """Run every task on a dask cluster: ``ready()`` once it is up, ``done(outcome)`` per run."""
    from distributed import as_completed, Client, LocalCluster
    cluster = None
    if scheduler:
        try:
            client = Client(scheduler, timeout='10s')
        except (OSError, TimeoutError) as exc:
            raise ParameterError('--scheduler', f'cannot connect to {scheduler}: {exc}') from None
        try:
            client.wait_for_workers(1, timeout=60)
        except TimeoutError:
            client.close()
            raise ParameterError('--scheduler',
                                 f'{scheduler} has no worker (waited 60 s)') from None
        log(f'on the cluster at {scheduler} '
            f'({len(client.scheduler_info()["workers"])} workers)')
    else:
        import dask
        # no statistical profiler in the workers (it samples the run's thread every 10 ms),
        # and not dask's MALLOC_TRIM_THRESHOLD_: set, it turns off glibc's adaptive mmap
        # threshold, every large array is mapped afresh, and a run takes 60 % more CPU
        # (and fewer wake-ups of the worker's event loop, which compete with the run for
        # the interpreter lock)
        with dask.config.set({'distributed.worker.profile.enabled': False,
                              'distributed.nanny.pre-spawn-environ': dict(BLAS_ENV),
                              'distributed.admin.tick.interval': '1s',
                              'distributed.admin.system-monitor.interval': '2s',
                              'distributed.worker.memory.monitor-interval': '1s'}):
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                   dashboard_address=None, silence_logs=logging.ERROR,
                                   env=dict(BLAS_ENV))
        client = Client(cluster)
        log(f'on a LocalCluster of {workers} worker processes')
    token = uuid.uuid4().hex[:8]
    try:
        ready()
        futures = {client.submit(execute, t, key=f'gear-vib-{t["name"]}-{token}',
                                 pure=False): t for t in tasks}
        for future in as_completed(futures):
            task = futures[future]
            try:
                outcome = future.result()
            except Exception as exc:        # KilledWorker: its worker died too often
                outcome = {'index': task['index'], 'status': 'failed',
                           'reason': f'{type(exc).__name__}: {exc}'}
            future.release()
            done(outcome)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def run_sweep(spec: Spec, out_dir: str | Path, *, workers: int | None = None,
              scheduler: str | None = None, progress: bool = True,
              log: Callable[[str], None] | None = None) -> SweepResult:
    """
    Run every run of ``spec`` whose files are not complete in ``out_dir``; write the manifest.

    Parameters
    ----------
    spec : Spec
        A checked spec (:func:`.spec.load_spec`).
    out_dir : path
        The data set's directory (created).  With ``scheduler`` it must be the same path
        on every worker (a shared file system).
    workers : int or None
        Worker processes of the LocalCluster (None: one per core); 0 runs the runs one
        after the other in this process, without dask.
    scheduler : str or None
        ``tcp://HOST:PORT`` of a running dask scheduler to use instead.
    progress : bool
        Draw a progress bar (tqdm) on stderr: runs done, rate and time left.
    log : callable
        Takes one line of news (default: stderr).

    Returns
    -------
    SweepResult

    """
    from tqdm import tqdm
    log = log or (lambda line: print(f'gear-vib dataset: {line}', file=sys.stderr))
    if workers is not None and workers < 0:
        raise ParameterError('--workers', f'must be 0 (serial) or more, got {workers}')
    out = Path(out_dir)
    lock = _prepare(out, spec)
    try:
        _clean_parts(out)
        outcomes: dict[int, dict[str, Any]] = {}
        files: dict[int, dict[str, str]] = {}
        tasks = []
        before = _previous(out / MANIFEST)
        for run in spec.runs:
            finals = output_paths(out, run.name, spec.formats)
            files[run.index] = {f: str(p.relative_to(out)) for f, p in finals.items()}
            if all(is_complete(p, f) for f, p in finals.items()):
                samples = int(round(run.values[DURATION] * run.values['sample_rate_hz']))
                old = before.get(run.name, {})
                outcomes[run.index] = {'status': 'ok', 'resumed': True, 'samples': samples,
                                       'elapsed_s': old.get('elapsed_s'),
                                       'cpu_s': old.get('cpu_s'),
                                       'worker': old.get('worker')}
            else:
                tasks.append({'index': run.index, 'name': run.name, 'values': run.values,
                              'formats': spec.formats, 'channels': spec.channels,
                              'dtype': spec.dtype, 'chunk_s': spec.chunk_s,
                              'out_dir': str(out.resolve())})
        resumed = len(outcomes)
        log(f'{len(spec.runs)} runs: {resumed} complete already, {len(tasks)} to do')
        bar = None
        failed = 0

        def ready() -> None:
            nonlocal bar
            bar = tqdm(total=len(tasks), unit='run', desc='runs', file=sys.stderr,
                       disable=not progress, smoothing=0.05, dynamic_ncols=True)

        def done(outcome: dict[str, Any]) -> None:
            nonlocal failed
            outcomes[outcome['index']] = outcome
            if outcome['status'] != 'ok':
                failed += 1
                bar.write(f'gear-vib dataset: {spec.runs[outcome["index"]].name} failed: '
                          f'{outcome["reason"]}', file=sys.stderr)
                bar.set_postfix(failed=failed)
            bar.update(1)

        n = default_workers() if workers is None else workers
        try:
            if tasks and n == 0:
                _serial(tasks, done, ready)
            elif tasks:
                _on_dask(tasks, n, scheduler, done, ready, log)
        finally:
            if bar is not None:
                bar.close()
        _clean_parts(out)
        manifest = write_manifest(out / MANIFEST, spec, outcomes, files)
    finally:
        lock.close()
    return SweepResult(manifest, len(spec.runs), len(tasks), resumed, failed)
