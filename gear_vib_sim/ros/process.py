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
Process-level tuning of a node: BLAS threads, the heap and the garbage collector.

They are called by the nodes' ``main()`` before they spin.  They change how the process
uses the machine, never what it computes.
"""
from __future__ import annotations

import ctypes
import faulthandler
import gc
import os
import re
import sys
import threading

__all__ = ['pin_blas_threads', 'keep_freed_memory', 'freeze_startup_objects', 'exit_within']


def pin_blas_threads() -> None:
    """One OpenBLAS thread even if numpy was imported before this module (``gear-vib``)."""
    try:
        with open('/proc/self/maps', encoding='utf-8') as f:
            paths = sorted(set(re.findall(r'(/\S*openblas\S*\.so\S*)', f.read())))
    except OSError:
        return
    for path in paths:
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for sym in ('openblas_set_num_threads', 'scipy_openblas_set_num_threads64_',
                    'scipy_openblas_set_num_threads'):
            fn = getattr(lib, sym, None)
            if fn is not None:
                fn(1)
                break


_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3     # glibc's mallopt parameters (malloc.h)


def keep_freed_memory(trim_bytes: int = 64 << 20, mmap_bytes: int = 16 << 20) -> bool:
    """
    Let glibc keep freed heap memory for reuse (``mallopt``; False where there is no glibc).

    The indicator updates allocate and free a few MB of numpy temporaries ten times a
    second; by default glibc returns the top of the heap to the system each time and the
    next update faults the pages in again (several hundred page faults a second in the
    node, measured).  The heap now keeps up to ``trim_bytes`` free, and blocks below
    ``mmap_bytes`` come from the heap, not from their own mapping.
    """
    try:
        libc = ctypes.CDLL('libc.so.6')
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    return bool(mallopt(_M_TRIM_THRESHOLD, int(trim_bytes))
                and mallopt(_M_MMAP_THRESHOLD, int(mmap_bytes)))


def freeze_startup_objects() -> int:
    """
    Leave the objects alive after start-up out of the cyclic collector's walks; how many.

    ``gc.collect()`` then ``gc.freeze()``.  A process with the nodes of one gearbox holds
    about 161 000 objects tracked by the collector after start-up, one with 16 gearboxes
    177 000 (``python bench/bench_gc.py``): modules, rclpy, the models; nearly all of them
    live until the process ends.  Every full collection walks them all, and nothing is
    published or monitored meanwhile: 83 and 97 ms, under 0.01 ms once they are frozen.
    Objects made later are collected as before, and
    reference counting still frees frozen objects (a model replaced after a parameter
    change among them); only a reference cycle among frozen objects would stay.
    """
    gc.collect()
    gc.freeze()
    return gc.get_freeze_count()


def exit_within(limit_s: float, label: str) -> threading.Timer:
    """
    End this process ``limit_s`` after a shutdown began if it has not ended by then.

    A safety net: the shutdown joins threads and a process pool, and under load one
    join was seen to wait over 10 s.  The stacks of every thread go to stderr first, so
    that such a wait says where it was.  ``label``: the process's name in that warning.
    """
    def stuck() -> None:
        sys.stderr.write(f'[WARN] {label}: shutdown not done after {limit_s:g} s; ending '
                         f'the process; its threads were at:\n')
        faulthandler.dump_traceback(file=sys.stderr, all_threads=True)
        sys.stderr.flush()
        os._exit(0)
    timer = threading.Timer(limit_s, stuck)
    timer.daemon = True
    timer.start()
    return timer
