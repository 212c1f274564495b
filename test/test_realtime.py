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
Tests of the wall-clock pacing (gear_vib_sim.signal_processing.realtime).

No drift, exact inverse, and the lateness record the simulator node reports.
"""
import math

from gear_vib_sim.signal_processing.realtime import arrival_delay_s, CostWindow, Lateness, Pacer
import numpy as np
import pytest


def test_due_is_exact_over_a_long_run_and_due_at_inverts_it():
    p = Pacer(51200.0, 1.0, 100.0)
    assert p.due(99.0) == 0                       # never before the start
    assert p.due(100.0 + 3600.0) == 51200 * 3600  # one hour: no drift
    for n in (1, 1024, 51200 * 60 + 7):
        t = p.due_at(n)
        assert p.due(t) == n                      # due exactly at its instant
        assert p.due(t - 1e-6) == n - 1           # not a microsecond before


def test_retime_keeps_what_was_produced():
    p = Pacer(1000.0, 1.0, 0.0)
    p.retime(4.0, 10.0, p.due(10.0))
    assert p.due(10.0) == 10000
    assert p.due(11.0) == 14000
    assert p.due_at(14000) == pytest.approx(11.0)


def test_lateness_counts_and_percentiles():
    lat = Lateness(keep=1000)
    vals = np.linspace(0.0, 0.05, 501)
    for v in vals:
        lat.add(float(v), 0.02)
    assert lat.count == 501
    assert lat.over_limit == int(np.sum(vals > 0.02))
    assert lat.max_s == pytest.approx(0.05)
    for q in (50, 99):
        assert lat.percentile(q) == pytest.approx(np.percentile(vals, q))
    assert math.isnan(Lateness().percentile(50))


def test_lateness_percentiles_use_the_recent_window():
    lat = Lateness(keep=100)
    for _ in range(500):
        lat.add(1.0)
    for _ in range(100):
        lat.add(0.0)
    assert lat.percentile(99) == 0.0             # the old values have left the window
    assert lat.max_s == 1.0 and lat.count == 600


def test_arrival_delay_wakes_just_after_the_message_holding_the_wanted_sample():
    """
    The planned wake-up is just after the message holding the wanted sample.

    A real-time stream of 1024-sample messages: message k holds the samples of stream
    time ((k - 1) M, k M] and arrives at k M + transport delay.  Woken at a random instant
    after message j arrived, waiting for a sample ``ahead`` past its end, the planned
    wake-up is the slack after the message holding that sample arrives (5 ms from now at
    the soonest).
    """
    rng = np.random.default_rng(5)
    fs, n, slack = 51200.0, 1024, 0.003
    m = n / fs
    for _ in range(2000):
        transport = rng.uniform(0.0, 0.002)
        j = int(rng.integers(1, 1000))
        now = j * m + transport + rng.uniform(0.0, m)       # message j+1 not yet here
        ahead = rng.choice([rng.uniform(0.0, 0.3), m * rng.integers(0, 15),
                            m * rng.integers(0, 15) + 1.0 / fs])
        holder = j + max(math.ceil(ahead * fs / n - 1e-9), 0)   # by sample index
        arrives = holder * m + transport
        wake = now + arrival_delay_s(ahead, m, now - (j * m + transport), slack)
        assert wake == pytest.approx(max(arrives + slack, now + 0.005), abs=1e-9), (ahead, j)


def test_arrival_delay_none_when_the_stream_is_late():
    m = 0.02
    assert arrival_delay_s(0.1, m, 1.6 * m) is None       # no message for 1.5 periods
    assert arrival_delay_s(0.1, 0.0, 0.0) is None
    assert arrival_delay_s(0.0, m, 0.019, 0.0) == 0.005  # due already: soon, not now


def test_a_cost_window_reports_only_a_closed_window_above_its_limit():
    """CostWindow: the ratio of a window closed by either sum, only when above the limit."""
    w = CostWindow(limit=3.0, window_s=2.0)
    # 2 CPU s for 1 s of stream: closed by the CPU sum at the 50th message, ratio 2
    assert [w.add(0.04, 0.02) for _ in range(50)] == [None] * 50
    assert w.cpu_s == 0.0 and w.stream_s == 0.0            # a new window started
    # 2 CPU s for 0.5 s of stream: ratio 4, told when the 25th message closes it
    got = [w.add(0.08, 0.02) for _ in range(25)]
    assert got[:-1] == [None] * 24 and got[-1] == pytest.approx(4.0, rel=1e-12)
    # a cheap stream closes its window by the stream sum (100 messages) and tells nothing
    assert all(w.add(0.001, 0.02) is None for _ in range(100))
    assert w.stream_s == 0.0
    # a window dropped half-way (a new model) does not count what came before
    for _ in range(20):
        w.add(0.08, 0.02)
    w.reset()
    assert [w.add(0.08, 0.02) for _ in range(24)] == [None] * 24
