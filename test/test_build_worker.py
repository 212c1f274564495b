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
The build worker process (no ROS): priority, a starved build moved, deaths, errors.

The machine is made busy by real busy loops at this process's priority, one more than
twice the cores, so that a worker at nice 19 gets a share far below ``STARVED_SHARE``.
"""
from concurrent.futures.process import BrokenProcessPool
import gc
import multiprocessing.queues
import os
import re
import struct
import tempfile
import threading
import time

from busy import busy_machine
from gear_vib_sim.ros.build_worker import (_received, _timed, BuildWorker, BY_FILE_BYTES,
                                           MOVE_AFTER_S, STARVED_AFTER_S)
import pytest

pytestmark = pytest.mark.timeout(120)


class Log:
    """Collects the warnings an rclpy logger would print."""

    def __init__(self):
        self.warnings = []

    def warning(self, text, **_):
        self.warnings.append(text)


def burn(cpu_s):
    """Use ``cpu_s`` CPU seconds; return this process's pid and nice value."""
    t = time.process_time()
    while time.process_time() - t < cpu_s:
        pass
    return os.getpid(), os.getpriority(os.PRIO_PROCESS, 0)


def nap(wall_s):
    """Sleep (not ready to run); return this process's pid."""
    time.sleep(wall_s)
    return os.getpid()


def die_once(marker):
    """End this process the first time (no marker file yet), then return 'second try'."""
    if not os.path.exists(marker):
        open(marker, 'w').close()
        os._exit(3)
    return 'second try'


def die():
    os._exit(4)


def fail():
    raise ValueError('crack_length_m: a build error')


def nice_of(pids):
    return [os.getpriority(os.PRIO_PROCESS, p) for p in pids]


# The tests of what a move does judge at the first window (STARVED_AFTER_S); the rule's own
# wait, MOVE_AFTER_S, is tested with the default worker (test_a_starved_build_moves_...).
QUICK_S = STARVED_AFTER_S


@pytest.fixture
def worker():
    w = BuildWorker(move_after_s=QUICK_S)
    yield w
    w.close()


@pytest.fixture
def default_worker():
    w = BuildWorker()
    yield w
    w.close()


def test_the_worker_runs_at_nice_19_and_returns_the_result_and_its_cpu_time(worker):
    log = Log()
    (pid, nice), cpu_s = worker.run(burn, 0.3, log=log)
    assert nice == 19 and worker.pids() == [pid]
    assert 0.3 <= cpu_s < 1.0
    assert log.warnings == []


def test_a_starved_build_moves_to_a_worker_at_this_priority_which_goes_back_to_19(
        default_worker):
    worker = default_worker
    log = Log()
    first, _ = worker.run(burn, 0.0, log=log)
    with busy_machine():
        t0 = time.monotonic()
        (pid, nice), cpu_s = worker.run(burn, 0.5, log=log)
        took = time.monotonic() - t0
    own = os.getpriority(os.PRIO_PROCESS, 0)
    assert nice == own < 19                      # built at this process's priority
    assert pid != first[0] and not os.path.exists(f'/proc/{first[0]}')   # the old one ended
    assert len(log.warnings) == 1 and 'starts again in a new worker' in log.warnings[0]
    assert 'nice 19' in log.warnings[0], log.warnings
    # not moved before it has waited MOVE_AFTER_S (moved at the first judged window, 5 s,
    # it would be done in about 6 s): the warning tells the wait
    waited = float(re.search(r'the build waited ([0-9.]+) s', log.warnings[0]).group(1))
    assert MOVE_AFTER_S <= waited <= took and MOVE_AFTER_S <= took < 60, (took, log.warnings)
    # background again once the build is done, and it builds there
    deadline = time.monotonic() + 10
    while nice_of(worker.pids()) != [19] and time.monotonic() < deadline:
        time.sleep(0.1)
    assert nice_of(worker.pids()) == [19]
    (pid2, nice2), _ = worker.run(burn, 0.0, log=log)
    assert (pid2, nice2) == (pid, 19)


def test_a_build_that_waits_without_the_cpu_is_not_moved(worker):
    log = Log()
    first, _ = worker.run(burn, 0.0, log=log)
    with busy_machine():
        pid, cpu_s = worker.run(nap, QUICK_S + 3.0, log=log)
    assert pid == first[0] and log.warnings == [] and cpu_s < 0.5


def test_a_worker_that_dies_is_replaced_and_the_build_tried_once_more(worker, tmp_path):
    log = Log()
    first, _ = worker.run(burn, 0.0, log=log)
    out, _ = worker.run(die_once, str(tmp_path / 'marker'), log=log)
    assert out == 'second try'
    assert len(log.warnings) == 1 and 'the build worker failed' in log.warnings[0]
    assert 'exit code [3]' in log.warnings[0], log.warnings
    assert worker.pids() != [first[0]] and nice_of(worker.pids()) == [19]
    with pytest.raises(BrokenProcessPool):       # twice: given up
        worker.run(die, log=log)
    assert len(log.warnings) == 2
    (pid, nice), _ = worker.run(burn, 0.0, log=log)   # and the next build has a worker
    assert nice == 19


def test_a_death_is_not_retried_when_given_up(worker):
    log = Log()
    with pytest.raises(BrokenProcessPool):
        worker.run(die, log=log, give_up=lambda: True)
    assert log.warnings == []


def test_an_error_of_the_build_reaches_the_caller_and_the_worker_stays(worker):
    first, _ = worker.run(burn, 0.0)
    with pytest.raises(ValueError, match='crack_length_m'):
        worker.run(fail)
    assert worker.pids() == [first[0]]


def test_close_ends_the_worker():
    w = BuildWorker()
    (pid, _), _ = w.run(burn, 0.0)
    w.close()
    assert not os.path.exists(f'/proc/{pid}')


def test_a_build_waiting_when_the_worker_is_closed_ends_at_once():
    w = BuildWorker()
    w.run(burn, 0.0)
    outcome = []

    def build():
        try:
            outcome.append(w.run(burn, 30.0))
        except BrokenProcessPool as err:
            outcome.append(err)
    t = threading.Thread(target=build, daemon=True)
    t.start()
    time.sleep(1.0)
    t0 = time.monotonic()
    w.close()
    t.join(timeout=10)
    assert not t.is_alive() and time.monotonic() - t0 < 5
    assert len(outcome) == 1 and isinstance(outcome[0], BrokenProcessPool), outcome


def test_builds_of_several_threads_queue_and_all_move_together(worker):
    """
    The builds of a fleet process's simulators: one worker, each build answered.

    Five builds: more than the pool's call queue holds, so some are still pending in the
    pool when the move ends it (cancelled there, not failed) and must be submitted again
    like the others.  Those queued behind the moved build finish in the same new worker
    (it goes back to nice 19 only when no build waits), whichever thread made the move
    and whichever ends first: the new worker outlives the thread that started it.
    """
    log = Log()
    first, _ = worker.run(burn, 0.0, log=log)
    results, errors = {}, []

    def build(i):
        try:
            results[i] = worker.run(burn, 0.3, log=log)
        except BaseException as err:  # noqa: B036 - reported below, not lost in a thread
            errors.append(repr(err))
    with busy_machine():
        threads = [threading.Thread(target=build, args=(i,), daemon=True) for i in range(5)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(timeout=90)
    assert not errors and sorted(results) == [0, 1, 2, 3, 4], (errors, log.warnings)
    pids = {pid for (pid, _), _ in results.values()}
    assert first[0] not in pids and len(pids) == 1, (pids, log.warnings)  # the new worker
    assert log.warnings and all('starts again' in w for w in log.warnings), log.warnings
    assert all(cpu_s >= 0.3 for _, cpu_s in results.values())


def test_a_worker_outlives_the_thread_that_started_it(worker):
    """
    A worker started from a thread that then ends stays (a move is made by a build's thread).

    Linux sends a process's parent-death signal when the *thread* that started it ends, not
    the process; the workers are started by one thread that lasts as long as this process.
    """
    log = Log()
    pids = []

    def move_and_build():
        worker._replace(worker._pool, None)     # what a move does, from this thread
        pids.append(worker.run(burn, 0.0, log=log)[0][0])
    t = threading.Thread(target=move_and_build)
    t.start()
    t.join(timeout=60)
    time.sleep(1.0)                             # a parent-death signal would be here by now
    (pid, _), _ = worker.run(burn, 0.0, log=log)
    assert pids == [pid] and worker.pids() == [pid], (pids, pid, worker.pids())
    assert not log.warnings, log.warnings


def burn_then_fail(cpu_s):
    burn(cpu_s)
    raise ValueError('crack_depth_m: a build error after the CPU')


def test_a_moved_build_that_fails_still_sends_its_worker_back_to_19(worker):
    log = Log()
    worker.run(burn, 0.0, log=log)
    with busy_machine():
        with pytest.raises(ValueError, match='crack_depth_m'):
            worker.run(burn_then_fail, 0.5, log=log)
    assert log.warnings and 'starts again' in log.warnings[0], log.warnings
    deadline = time.monotonic() + 10
    while nice_of(worker.pids()) != [19] and time.monotonic() < deadline:
        time.sleep(0.1)
    assert nice_of(worker.pids()) == [19]


def die_while_sending(marker):
    """
    End this process in the middle of sending a result the first time; return 'sent' after.

    Writes the header of a 1 MB message and 100 bytes of it to the pool's result pipe,
    as a worker killed while it sent a large model would leave it.
    """
    if os.path.exists(marker):
        return 'sent'
    open(marker, 'w').close()
    queues = [q for q in gc.get_objects() if isinstance(q, multiprocessing.queues.SimpleQueue)]
    fd = queues[0]._writer.fileno()
    os.write(fd, struct.pack('!i', 1 << 20) + b'x' * 100)
    os._exit(9)


def test_a_worker_killed_while_sending_its_result_fails_the_build_and_is_replaced(
        worker, tmp_path):
    log = Log()
    out, _ = worker.run(die_while_sending, str(tmp_path / 'marker'), log=log)
    assert out == 'sent'
    assert len(log.warnings) == 1 and 'the build worker failed' in log.warnings[0]


def test_close_ends_a_pool_whose_worker_was_killed_while_sending():
    w = BuildWorker()
    outcome = []

    def build(marker):
        try:
            outcome.append(w.run(die_while_sending, marker, give_up=lambda: True))
        except BrokenProcessPool as err:
            outcome.append(err)
    with tempfile.TemporaryDirectory() as d:
        t = threading.Thread(target=build, args=(os.path.join(d, 'm'),), daemon=True)
        t.start()
        time.sleep(0.5)
        t0 = time.monotonic()
        w.close()
        t.join(timeout=10)
    assert time.monotonic() - t0 < 5 and not t.is_alive()
    assert len(outcome) == 1 and isinstance(outcome[0], BrokenProcessPool), outcome


def big(n_bytes):
    """Return an array of ``n_bytes`` bytes, filled with a pattern."""
    import numpy as np
    return np.arange(n_bytes // 8, dtype=np.float64)


def test_a_large_result_comes_back_through_a_file_only(tmp_path):
    """Over BY_FILE_BYTES the worker's answer is a file (read once, then removed)."""
    import numpy as np
    by_file, path, _ = _timed(str(tmp_path), big, BY_FILE_BYTES + 8)
    assert by_file and os.path.getsize(path) > BY_FILE_BYTES
    out, _ = _received((by_file, path, 0.0))
    assert out.shape == ((BY_FILE_BYTES + 8) // 8,) and not os.path.exists(path)
    by_file, small, _ = _timed(str(tmp_path), big, BY_FILE_BYTES // 2)
    assert not by_file and small.shape == (BY_FILE_BYTES // 16,)
    assert os.listdir(tmp_path) == []
    assert np.array_equal(out[-2:], [(BY_FILE_BYTES + 8) // 8 - 2, (BY_FILE_BYTES + 8) // 8 - 1])


def test_a_large_result_comes_back_whole_and_leaves_no_file(worker):
    import numpy as np
    out, _ = worker.run(big, 64 << 20)
    assert out.shape == (8 << 20,) and np.array_equal(out[-3:], [8388605.0, 8388606.0,
                                                                 8388607.0])
    assert os.listdir(worker._dir) == []
    small, _ = worker.run(big, 800)
    assert small.shape == (100,)
    d = worker._dir
    worker.close()
    assert not os.path.exists(d)
