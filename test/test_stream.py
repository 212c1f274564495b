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
The vibration stream contract: exact sample times from the stamp, decoding, to_arrays.

Reference times are computed here with Python's exact rationals (fractions.Fraction), not
with the code under test.
"""
from fractions import Fraction
from types import SimpleNamespace

from gear_vib_sim.signal_processing.stream import (decode, fields_of, LayoutError, Stamp,
                                                   to_arrays)
import numpy as np
import pytest

T0_NS = 1_765_790_000_123_456_789


def exact_ns(t0_ns, index, rate_text):
    """t0 + index / rate in ns, rounded half up, by exact rational arithmetic."""
    t = Fraction(t0_ns) + Fraction(index) * 10 ** 9 / Fraction(rate_text)
    return int((t + Fraction(1, 2)) // 1)


def message(stamp_label, labels, rows):
    rows = np.asarray(rows, dtype=float)
    n, c = rows.shape
    dims = [SimpleNamespace(label=stamp_label, size=n, stride=n * c),
            SimpleNamespace(label=','.join(labels), size=c, stride=c)]
    return SimpleNamespace(layout=SimpleNamespace(dim=dims, data_offset=0),
                           data=rows.ravel().tolist())


@pytest.mark.parametrize('rate', [51200.0, 25600.5, 48000.0, 51200.123, 1000.0])
@pytest.mark.parametrize('first', [0, 1023, 51200 * 3600 - 7, 51200 * 86400 * 365 + 13])
def test_stamp_times_are_exact_to_the_nanosecond(rate, first):
    """
    Stamp times are exact to the nanosecond.

    Every sample at t0 + k / fs to the nanosecond, at the start, after an hour and after
    a year of samples (no rounding drift), integer and fractional rates.
    """
    stamp = Stamp(T0_NS, first, rate)
    n = 2048
    got = stamp.times_ns(n)
    assert got.dtype == np.int64
    text = stamp.rate_text
    assert float(text) == rate
    want = [exact_ns(T0_NS, first + k, text) for k in range(n)]
    assert got.tolist() == want
    assert stamp.time_ns(n - 1) == want[-1]
    # consecutive blocks continue exactly where the last one ended
    nxt = stamp.advanced(n)
    assert nxt.time_ns(0) == exact_ns(T0_NS, first + n, text)


def test_steps_between_samples_carry_no_float_jitter():
    """
    Steps between samples carry no float jitter.

    At 51.2 kHz a step is 19531.25 ns: the integer times step by 19531 or 19532 ns in a
    fixed pattern, and every fourth sample is exactly a multiple of 78125 ns after t0;
    float64 epoch seconds would jitter by 0.24 us (about 1 % of a step).
    """
    stamp = Stamp(T0_NS, 10 ** 8, 51200.0)
    t = stamp.times_ns(4096)
    steps = np.diff(t)
    assert set(steps.tolist()) <= {19531, 19532}
    assert np.all((t[::4] - T0_NS) % 78125 == 0)
    # seconds after an origin are as exact as a float of the elapsed time can be (here
    # 1953 s: 2e-13 s), not of an epoch time (2.4e-7 s)
    rel = stamp.times_s(4096, origin_ns=T0_NS)
    exact = [float(Fraction(10 ** 8 + k, 51200)) for k in range(4096)]
    assert np.max(np.abs(rel - exact)) <= 2 * np.spacing(rel.max()) < 1e-12


def test_label_round_trip_and_malformed_stamps_are_layout_errors():
    stamp = Stamp(T0_NS, 42, 51200.0)
    assert stamp.label() == f'samples;t0_ns={T0_NS};first_index=42;rate_hz=51200'
    assert Stamp.parse(stamp.label()) == stamp
    assert Stamp.parse('samples') is None
    for bad, word in [('sample;t0_ns=1;first_index=0;rate_hz=1', 'samples'),
                      ('samples;t0_ns=1;first_index=0', 'rate_hz'),
                      ('samples;t0_ns=x;first_index=0;rate_hz=1', 'stamp'),
                      ('samples;t0_ns=1;first_index=-3;rate_hz=1', 'negative'),
                      ('samples;t0_ns=1;first_index=0;rate_hz=0', 'positive'),
                      ('samples;t0_ns=1;first_index=0;rate_hz=nan', 'positive'),
                      ('samples;t0_ns', 'key=value')]:
        with pytest.raises(LayoutError, match=word):
            Stamp.parse(bad)


def test_to_arrays_gives_exact_times_and_every_channel():
    """
    The consumer helper to_arrays gives exact times and every channel.

    The consumer helper on a message-shaped object (as a bag reader returns it): times
    from the stamp even where the float time column is off by a microsecond.
    """
    stamp = Stamp(T0_NS, 5000, 51200.0)
    n = 16
    t = stamp.times_ns(n) * 1e-9 + 1e-6          # a wrong time column: the stamp rules
    rows = np.column_stack([t, np.arange(n) * 0.1, np.arange(n) ** 2.0])
    msg = message(stamp.label(), ['time_s', 'pinion_angle_rad', 'pinion_y_accel_mps2'], rows)
    times, channels = to_arrays(msg)
    assert times.tolist() == [exact_ns(T0_NS, 5000 + k, '51200') for k in range(n)]
    assert list(channels) == ['pinion_angle_rad', 'pinion_y_accel_mps2']
    assert channels['pinion_y_accel_mps2'].tolist() == (np.arange(n) ** 2.0).tolist()
    # without a stamp the float column is the time (rounded to ns)
    plain = message('samples', ['time_s', 'x_m'], np.column_stack([np.arange(4) * 0.5,
                                                                   np.ones(4)]))
    assert to_arrays(plain)[0].tolist() == [0, 500_000_000, 1_000_000_000, 1_500_000_000]
    block = decode(*fields_of(msg))
    assert block.stamp == stamp and block.n == n
