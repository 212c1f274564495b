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
The build worker: the process in which simulator nodes build their models.

A model build (mesh stiffness, propagators: 0.1-4 CPU s) runs in a worker process, so
that it never holds the interpreter lock that publishing needs.  One :class:`BuildWorker`
per simulator node, or one for every simulator of a fleet process (:mod:`.fleet`).

Priority.  Builds are background work: the worker runs at nice 19, so the streams and the
monitors get the CPU first (in a packed fleet of 16 gearboxes the alarms held 320 ms at
nice 19, not at nice 10: docs/fleet.md).  Against a busy task nice 19 gets about 1.5 % of a
core (kernel weights 15 : 1024), so on a machine whose cores are all busy a build of 1 CPU s
would take over a minute.  A process may lower its own priority but never raise it, so a
worker that a waiting build has starved of the CPU (less than ``STARVED_SHARE`` of a core
over ``STARVED_AFTER_S``, judged once the build has waited ``MOVE_AFTER_S``) is replaced by a
new one at the node's own priority: the build starts again there, gets its fair share, and
that worker goes back to nice 19 once the build is done.  The wait before a move leaves a
build that is slowed, not starved, in the background: in a packed fleet the builds of a
process queue in its worker, get 10-20 % of a core and are done within a few seconds
(docs/fleet.md, "The build worker's priority"), and moved to priority 0 they would compete
with the monitors.  The OS scheduler does the scheduling; this only picks a priority.

A worker that dies (killed, out of memory) is replaced and the build tried once more.
Spawned (no fork of a process with DDS threads) by one thread that lasts as long as the
node's process, ignoring SIGINT, killed with its parent.
"""
from __future__ import annotations

from concurrent.futures import (CancelledError, ProcessPoolExecutor, ThreadPoolExecutor,
                                TimeoutError as FutureTimeout)
from concurrent.futures.process import BrokenProcessPool
import ctypes
import multiprocessing
import os
import pickle
import shutil
import signal
import tempfile
import threading
import time
from typing import Any, Callable

BACKGROUND_NICE = 19       # the worker's priority while it is not rescuing a starved build
STARVED_AFTER_S = 5.0      # the worker's share is judged over windows this long ...
STARVED_SHARE = 0.25       # ... of one core: below it the build is moved ...
MOVE_AFTER_S = 10.0        # ... once it has waited this long since its submission
POLL_S = 0.5               # how often a waiting build looks at its worker
BY_FILE_BYTES = 1 << 20    # results larger than this come back through a file (_timed)
_PR_SET_PDEATHSIG = 1


class BuildWorker:
    """
    A build worker process: :meth:`run` calls a function there and waits for it.

    Thread-safe: several threads (the simulators of a fleet process) may run builds at
    once; they queue in the one worker.
    """

    def __init__(self, move_after_s: float = MOVE_AFTER_S) -> None:
        self._move_after_s = move_after_s   # MOVE_AFTER_S; shorter in the unit tests
        self._lock = threading.Lock()
        self._retired: set[int] = set()     # ids of the pools ended here (not deaths)
        self._boosted: Any = None           # the pool at the node's priority, if any
        self._waiting = 0                   # builds in run() now
        self._closed = False
        shm = '/dev/shm'                    # in memory where there is one
        self._dir = tempfile.mkdtemp(prefix='gear_vib_build_',
                                     dir=shm if os.path.isdir(shm) else None)
        self._pool = self._start(BACKGROUND_NICE)

    @staticmethod
    def _start(nice: int | None) -> ProcessPoolExecutor:
        """
        Start a worker at ``nice``, from the one thread that starts them (:data:`_STARTER`).

        Linux sends a parent-death signal when the *thread* that started the process ends
        (prctl(2)), so a worker started by a build's thread (a move) would be killed with
        that thread; the starter lasts as long as this process.
        """
        try:
            started = _STARTER.submit(_start_pool, nice)
        except RuntimeError:                  # the interpreter is exiting: no new threads
            return _start_pool(nice)
        return started.result()

    def run(self, fn: Callable, *args: Any, log: Any = None,
            give_up: Callable[[], bool] = lambda: False) -> tuple[Any, float]:
        """
        Return ``(fn(*args), the worker's CPU seconds for it)``, computed in the worker.

        ``log``: an rclpy logger for the warnings (a worker that died, a build moved);
        ``give_up()`` true: a worker that died is not replaced (the node is stopping).
        Raises what ``fn`` raises, or BrokenProcessPool when the worker died twice.

        A worker at the node's priority (a starved build moved there) goes back to nice 19
        once no build waits any more: builds queued behind the moved one finish there
        rather than starve again.
        """
        with self._lock:
            self._waiting += 1
        try:
            return self._run(fn, args, log, give_up)
        finally:
            with self._lock:
                self._waiting -= 1
                if self._waiting == 0 and self._boosted is not None:
                    boosted, self._boosted = self._boosted, None
                    if boosted is self._pool:
                        try:
                            boosted.submit(_background)
                        except (BrokenProcessPool, RuntimeError):
                            pass

    def _run(self, fn: Callable, args: tuple, log: Any,
             give_up: Callable[[], bool]) -> tuple[Any, float]:
        died = 0
        while True:
            with self._lock:
                if self._closed:
                    raise BrokenProcessPool('the build worker was closed')
                pool = self._pool
            try:
                fut = pool.submit(_timed, self._dir, fn, *args)
                out = _received(self._wait(pool, fut, log))
            except (BrokenProcessPool, CancelledError, RuntimeError) as err:
                with self._lock:
                    ended_here = id(pool) in self._retired
                if ended_here:     # moved to a new worker: submit there (this one failed
                    continue       # the build, or cancelled it where it was still pending)
                if not isinstance(err, BrokenProcessPool):
                    raise                      # RuntimeError: submitted after a shutdown
                died += 1
                if give_up() or died == 2:
                    raise
                if log is not None:
                    log.warning(f'the build worker failed ({err!r}, exit code '
                                f'{_exit_codes(pool)}); starting a new one')
                self._replace(pool, BACKGROUND_NICE)
                continue
            return out

    def _wait(self, pool: ProcessPoolExecutor, fut, log: Any) -> tuple[Any, float]:
        """
        Wait for ``fut``; move the build if ``pool``'s worker is starved of the CPU.

        Starved: over the last ``STARVED_AFTER_S`` it had less than ``STARVED_SHARE`` of a
        core while it was ready to run at nearly every look (not while it waited, for a pipe
        say), and the build has waited ``move_after_s`` (``MOVE_AFTER_S``; a slowed build is
        left to finish).
        """
        since, (cpu0, _) = time.monotonic(), _stat(_pids(pool))
        submitted = since
        looks = ready = dead = 0
        while True:
            try:
                return fut.result(timeout=POLL_S)
            except FutureTimeout:
                pass
            dead = dead + 1 if not _alive(pool) else 0
            if dead == 2:          # gone for a second and the pool has not said so: a
                _unblock(pool)     # result cut off midway holds its reader (see _unblock)
            cpu, runnable = _stat(_pids(pool))
            looks, ready = looks + 1, ready + runnable
            now = time.monotonic()
            if now - since < STARVED_AFTER_S:
                continue
            share = (cpu - cpu0) / (now - since) if cpu is not None and cpu0 is not None \
                else 1.0
            if (share < STARVED_SHARE and ready >= 0.8 * looks
                    and now - submitted >= self._move_after_s
                    and _niceness(pool) > os.getpriority(os.PRIO_PROCESS, 0)):
                if log is not None:
                    log.warning(f'the build worker had {100 * share:.1f} % of a core for '
                                f'{now - since:.1f} s (nice {_niceness(pool)}), the build '
                                f'waited {now - submitted:.1f} s: it starts again in a new '
                                'worker at the priority of the node')
                self._replace(pool, None)      # fut fails: run() submits it again
            since, cpu0, looks, ready = now, cpu, 0, 0

    def _replace(self, pool: ProcessPoolExecutor, nice: int | None) -> None:
        """End ``pool``'s worker and start another at ``nice`` (None: this process's)."""
        with self._lock:
            if pool is not self._pool:
                return                          # another thread replaced it already
            self._retired.add(id(pool))
            self._pool = self._start(nice)
            if nice is None:
                self._boosted = self._pool
        _end(pool)

    def pids(self) -> list[int]:
        """Return the pids of the worker processes."""
        with self._lock:
            return _pids(self._pool)

    def close(self) -> None:
        """End the worker: SIGTERM, then SIGKILL after 1 s (no build outlives the node)."""
        with self._lock:
            if self._closed:
                return
            pool = self._pool
            self._retired.add(id(pool))
            self._closed = True
        _end(pool, wait=True)
        shutil.rmtree(self._dir, ignore_errors=True)


def _start_pool(nice: int | None) -> ProcessPoolExecutor:
    """Start a pool of one worker at ``nice`` (its process is spawned by this thread)."""
    pool = ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context('spawn'),
                               initializer=_worker_init, initargs=(os.getpid(), nice))
    pool.submit(_worker_ready)              # spawns the process now, in this thread
    return pool


# The thread that starts every worker of this process (see BuildWorker._start).
_STARTER = ThreadPoolExecutor(max_workers=1, thread_name_prefix='build-worker-starter')


def _procs(pool: ProcessPoolExecutor) -> list[Any]:
    """Return the pool's worker processes (CPython's ``_processes``; none once shut down)."""
    return list((getattr(pool, '_processes', None) or {}).values())


def _end(pool: ProcessPoolExecutor, wait: bool = False) -> None:
    procs = _procs(pool)
    for proc in procs:
        proc.terminate()
    for proc in procs:
        proc.join(timeout=1.0)
        if proc.is_alive():
            proc.kill()
            proc.join(timeout=1.0)
    _unblock(pool)
    pool.shutdown(wait=wait, cancel_futures=True)


def _alive(pool: ProcessPoolExecutor) -> bool:
    return any(p.is_alive() for p in _procs(pool))


def _unblock(pool: ProcessPoolExecutor) -> None:
    """
    Let the pool see that its dead worker will send nothing more.

    A worker killed while it sent a result (a model can be hundreds of MB) leaves part of
    the message in the pipe, and the pool's manager thread waits for the rest for ever: no
    end of file comes, since this process holds the pipe's write end too (CPython's
    ProcessPoolExecutor; it never writes there).  So the future never fails and
    ``shutdown(wait=True)`` never returns.  With the worker dead, closing that write end
    turns the wait into an end of file: the pool is broken, its futures fail.
    """
    queue = getattr(pool, '_result_queue', None)
    writer = getattr(queue, '_writer', None)
    if writer is not None and not writer.closed:
        try:
            writer.close()
        except OSError:
            pass


def _pids(pool: ProcessPoolExecutor) -> list[int]:
    return [p.pid for p in _procs(pool)]


def _exit_codes(pool: ProcessPoolExecutor) -> list[Any]:
    """Return the exit codes of a pool's dead worker (waited for up to 1 s: reaped)."""
    procs = _procs(pool)
    for proc in procs:
        proc.join(timeout=1.0)
    return [p.exitcode for p in procs]


def _niceness(pool: ProcessPoolExecutor) -> int:
    """Return the worker's nice value (BACKGROUND_NICE if it cannot be read)."""
    try:
        return min(os.getpriority(os.PRIO_PROCESS, pid) for pid in _pids(pool))
    except (OSError, ValueError):
        return BACKGROUND_NICE


def _stat(pids: list[int]) -> tuple[float | None, bool]:
    """
    Return the CPU seconds the processes ``pids`` used so far and whether one is ready to run.

    From Linux's /proc/PID/stat (state, utime, stime); (None, False) where it cannot be read.
    """
    total, runnable = 0.0, False
    try:
        for pid in pids:
            with open(f'/proc/{pid}/stat', 'rb') as f:
                fields = f.read().rsplit(b')', 1)[1].split()
            runnable = runnable or fields[0] == b'R'
            total += (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')
    except (OSError, ValueError, IndexError):
        return None, False
    return (total, runnable) if pids else (None, False)


def _worker_init(parent: int, nice: int | None = BACKGROUND_NICE) -> None:
    """Set up a worker: its priority (None: the parent's), SIGINT ignored, gone with parent."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if nice is not None:
        _set_nice(nice)
    try:  # Linux: killed with the node, even by kill -9
        ctypes.CDLL('libc.so.6', use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
    except (OSError, AttributeError):
        pass

    def watch() -> None:  # elsewhere (and as a second line): leave when the parent is gone
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(0)
    threading.Thread(target=watch, name='parent-watch', daemon=True).start()


def _set_nice(nice: int) -> None:
    try:
        os.setpriority(os.PRIO_PROCESS, 0, nice)
    except OSError:
        pass


def _background() -> None:
    """Go back to the background priority (in a worker that rescued a starved build)."""
    _set_nice(BACKGROUND_NICE)


def _timed(directory: str, fn: Callable, *args: Any) -> tuple[bool, Any, float]:
    """
    Return ``(by_file, fn(*args) or the file holding it, the CPU seconds fn took)``.

    In the worker.  A large result (a tabulated model: 10-500 MB) is written to a file in
    ``directory`` rather than sent through the pool's pipe.  The pipe holds 64 KB, and the
    node's thread that reads it must take the interpreter lock back after each 64 KB: with
    the node's producer thread busy that can take the switch interval (5 ms) each time, and
    a model of 0.34 CPU s took 40 s to arrive (test_fuzz).  The file is read in one call.
    """
    cpu = time.process_time()
    out = fn(*args)
    cpu = time.process_time() - cpu
    data = pickle.dumps(out, protocol=pickle.HIGHEST_PROTOCOL)
    if len(data) <= BY_FILE_BYTES:
        return False, out, cpu
    fd, path = tempfile.mkstemp(suffix='.pickle', dir=directory)
    with os.fdopen(fd, 'wb') as f:
        f.write(data)
    return True, path, cpu


def _received(answer: tuple[bool, Any, float]) -> tuple[Any, float]:
    """Return ``(result, CPU seconds)`` of a :func:`_timed` answer (its file read, removed)."""
    by_file, out, cpu = answer
    if by_file:
        path = out
        try:
            with open(path, 'rb') as f:
                out = pickle.loads(f.read())
        finally:
            os.unlink(path)
    return out, cpu


def _worker_ready() -> bool:
    import gear_vib_sim.physics.simulator  # noqa: F401 - warm the imports of the worker
    return True
