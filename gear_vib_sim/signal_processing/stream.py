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
The ``vibration`` topic contract: channels with units, exact sample times, (de)coding.

A vibration message is a ``std_msgs/Float64MultiArray`` holding one block of samples in
rows and channels in columns (row-major):

* ``layout.dim[0]``: size = number of samples n, stride = n * c, and a label that carries
  the block's exact time stamp (:class:`Stamp`)::

      samples;t0_ns=1765790000123456789;first_index=1024;rate_hz=51200

  Sample k of the block (k = 0..n-1) was taken at ROS time
  ``t0_ns + (first_index + k) * 1e9 / rate_hz`` nanoseconds, exactly: ``t0_ns`` is the
  time of sample 0 of the stream (an integer), ``first_index`` the index of the block's
  first sample in the stream (an integer, so a lost or repeated message shows as a jump
  of it) and ``rate_hz`` the sample rate as a decimal number.  A plain ``samples`` label
  (no stamp) is accepted from other publishers; the times then come from ``time_s``.
* ``layout.dim[1]``: label = the channel labels, comma separated, size = c, stride = c;
* ``layout.data_offset`` = 0.

A channel label is the channel name followed by its unit (``pinion_y_accel_mps2``,
``pinion_y_disp_m``); ``time_s`` (ROS time of each sample in seconds, float64: about
0.24 us resolution, for plotting; the stamp is the exact time) and ``pinion_angle_rad``
(unwrapped nominal + vibratory pinion angle, for order tracking) are always present.

:func:`to_arrays` turns any message with these fields (an rclpy message, one read back
from a bag by another library, ...) into integer-nanosecond times and one array per
channel.  This module is pure (no ROS import): it works on label strings, sizes and flat
arrays, so the nodes, the monitor, the tests and offline tools share one implementation.
"""
from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
import functools
from typing import Any, Mapping, Sequence

import numpy as np

__all__ = ['UNIT_SUFFIX', 'TIME', 'SHAFT', 'SAMPLES_LABEL', 'LayoutError', 'Stamp', 'label',
           'split_label', 'encode', 'decode', 'Block', 'fields_of', 'to_arrays']

SAMPLES_LABEL = 'samples'
TIME = 'time_s'
SHAFT = 'pinion_angle'

UNIT_SUFFIX: dict[str, str] = {
    's': 's', 'm': 'm', 'm/s': 'mps', 'm/s^2': 'mps2', 'rad': 'rad', 'rad/s': 'radps',
    'N': 'n', 'N/m': 'npm', '1': '1',
}
_UNIT_OF_SUFFIX = {v: k for k, v in UNIT_SUFFIX.items()}
_NS = 10 ** 9
_STAMP_KEYS = ('t0_ns', 'first_index', 'rate_hz')


class LayoutError(ValueError):
    """A vibration message whose layout does not follow the contract (reason in args)."""


def _rate_text(rate_hz: float) -> str:
    """Return the shortest decimal text that reads back as ``rate_hz`` ('51200' for 51200.0)."""
    value = float(rate_hz)
    return str(int(value)) if value.is_integer() else repr(value)


_PERIOD_TABLE_MAX = 1 << 20     # samples per whole number of seconds tabulated at most


@functools.lru_cache(maxsize=16)
def _fraction(rate_hz: float) -> Fraction:
    return Fraction(_rate_text(rate_hz))


@functools.lru_cache(maxsize=4)
def _period_ns(p: int, q: int) -> np.ndarray:
    """
    Return the ns of samples 0 .. p-1 after the start of a period of q s at p / q Hz.

    Each rounded to the nearest ns, as :meth:`Stamp.time_ns` rounds (read-only, cached).
    """
    r = np.arange(p, dtype=np.int64)
    out = (2 * r * (_NS * q) + p) // (2 * p)
    out.flags.writeable = False
    return out


@dataclass(frozen=True)
class Stamp:
    """
    Exact time of a block of samples.

    Sample k of the block is at ``t0_ns + (first_index + k) * 1e9 / rate_hz`` ns, with
    ``rate_hz`` taken as the decimal number :attr:`rate_text` (exact rational arithmetic:
    no rounding drift however long the stream).
    """

    t0_ns: int
    first_index: int
    rate_hz: float

    def __post_init__(self) -> None:
        if not (isinstance(self.t0_ns, int) and isinstance(self.first_index, int)):
            raise LayoutError('stamp: t0_ns and first_index must be integers')
        if self.first_index < 0:
            raise LayoutError(f'stamp: first_index {self.first_index} is negative')
        if not (np.isfinite(self.rate_hz) and self.rate_hz > 0):
            raise LayoutError(f'stamp: rate_hz {self.rate_hz!r} is not a positive number')

    @property
    def rate_text(self) -> str:
        return _rate_text(self.rate_hz)

    @property
    def rate(self) -> Fraction:
        """Return the sample rate as an exact rational number (of its decimal text)."""
        return _fraction(self.rate_hz)

    def label(self) -> str:
        """Return the ``layout.dim[0]`` label that carries this stamp."""
        return (f'{SAMPLES_LABEL};t0_ns={self.t0_ns};first_index={self.first_index};'
                f'rate_hz={self.rate_text}')

    @classmethod
    def parse(cls, text: str) -> Stamp | None:
        """
        Return the stamp of a ``layout.dim[0]`` label; None for a plain ``samples`` label.

        Raises :class:`LayoutError` for anything else (a reason a user can act on).
        """
        head, _, rest = text.partition(';')
        if head.strip() != SAMPLES_LABEL:
            raise LayoutError(f'dim[0] label {text[:60]!r} does not start with '
                              f'{SAMPLES_LABEL!r}')
        if not rest.strip():
            return None
        fields: dict[str, str] = {}
        for item in rest.split(';'):
            key, eq, value = item.partition('=')
            if not eq:
                raise LayoutError(f'stamp field {item[:40]!r} is not key=value')
            fields[key.strip()] = value.strip()
        missing = [k for k in _STAMP_KEYS if k not in fields]
        if missing:
            raise LayoutError(f'stamp lacks {", ".join(missing)}')
        try:
            return cls(int(fields['t0_ns']), int(fields['first_index']),
                       float(fields['rate_hz']))
        except ValueError as err:
            raise LayoutError(f'stamp: {err}') from None

    def time_ns(self, k: int = 0) -> int:
        """Time of sample k of the block, ns, rounded to the nearest nanosecond."""
        rate = self.rate
        num = (self.first_index + int(k)) * _NS * rate.denominator
        return self.t0_ns + (2 * num + rate.numerator) // (2 * rate.numerator)

    def times_ns(self, n: int) -> np.ndarray:
        """Return the times of the block's n samples, int64 ns (each rounded to the nearest ns)."""
        rate = self.rate
        p, q = rate.numerator, rate.denominator
        if n <= 0:
            return np.zeros(0, dtype=np.int64)
        if p <= _PERIOD_TABLE_MAX and 2 * p * _NS * q < 2 ** 62:
            # sample s p + r is at s 1e9 q + frac[r]: slices of one table per rate
            s0, r0 = divmod(self.first_index, p)
            frac = _period_ns(p, q)
            base = self.t0_ns + s0 * (_NS * q)
            if r0 + n <= p:
                return base + frac[r0:r0 + n]
            k = np.arange(r0, r0 + n, dtype=np.int64)
            s, r = np.divmod(k, p)
            return base + s * (_NS * q) + frac[r]
        if 2 * p * _NS * q < 2 ** 62:
            # idx = s p + r: idx 1e9 q / p = s 1e9 q + r 1e9 q / p, each term in int64
            s, r = np.divmod(self.first_index + np.arange(n, dtype=np.int64), p)
            frac = (2 * r * (_NS * q) + p) // (2 * p)
            return self.t0_ns + s * (_NS * q) + frac
        return np.array([self.time_ns(k) for k in range(n)], dtype=np.int64)

    def times_s(self, n: int, origin_ns: int = 0) -> np.ndarray:
        """
        Return the times of the block's samples in seconds after ``origin_ns`` (float64).

        Exact to the float's resolution of the difference, not of an epoch time.
        """
        rate = float(self.rate)
        idx = self.first_index + np.arange(n, dtype=np.float64)
        return (self.t0_ns - origin_ns) * 1e-9 + idx / rate

    def advanced(self, n: int) -> Stamp:
        """Return the stamp of the block that follows n samples later."""
        return Stamp(self.t0_ns, self.first_index + int(n), self.rate_hz)


def label(name: str, unit: str) -> str:
    """Channel label: ``name_suffix`` (``time_s`` already carries its unit)."""
    suffix = UNIT_SUFFIX[unit]
    return name if name.endswith('_' + suffix) else f'{name}_{suffix}'


def split_label(text: str) -> tuple[str, str]:
    """(name, unit) of a channel label; the unit is '' when the suffix is not known."""
    if text == TIME:
        return TIME, 's'
    head, _, suffix = text.rpartition('_')
    if head and suffix in _UNIT_OF_SUFFIX:
        return head, _UNIT_OF_SUFFIX[suffix]
    return text, ''


def encode(block: Mapping[str, np.ndarray], units: Mapping[str, str],
           channels: Sequence[str], stamp: Stamp | None = None) -> tuple[list[str], np.ndarray]:
    """
    Labels and the (n, c) row-major array of ``channels`` taken from ``block``.

    With a ``stamp`` the ``time_s`` column holds the stamp's times (seconds, float64)
    whatever ``block`` says.
    """
    labels = [label(c, units[c]) for c in channels]
    data = np.column_stack([np.asarray(block[c], dtype=float) for c in channels])
    if stamp is not None and TIME in channels:
        data[:, list(channels).index(TIME)] = stamp.times_ns(data.shape[0]) * 1e-9
    return labels, np.ascontiguousarray(data)


@dataclass(frozen=True)
class Block:
    """A decoded vibration block: labels in order, an (n, c) array and its stamp."""

    labels: tuple[str, ...]
    data: np.ndarray
    stamp: Stamp | None = None

    @property
    def n(self) -> int:
        return self.data.shape[0]

    def column(self, lbl: str) -> np.ndarray:
        return self.data[:, self.labels.index(lbl)]

    def find(self, name: str) -> str | None:
        """Return the label of channel ``name`` (with or without its unit suffix), or None."""
        for lbl in self.labels:
            if lbl == name or split_label(lbl)[0] == name:
                return lbl
        return None

    def times_ns(self) -> np.ndarray:
        """
        Return the times of the samples, int64 ns.

        Times of the samples, int64 ns: exact from the stamp, else ``time_s`` rounded.
        """
        if self.stamp is not None:
            return self.stamp.times_ns(self.n)
        return np.rint(self.column(TIME) * 1e9).astype(np.int64)


def decode(dim_labels: Sequence[str], dim_sizes: Sequence[int], dim_strides: Sequence[int],
           data_offset: int, data: Sequence[float] | np.ndarray) -> Block:
    """
    Check a Float64MultiArray layout against the contract and return the block.

    Raises :class:`LayoutError` with a reason for: not two dimensions, a size or stride
    that does not match the data length, a channel count that does not match the labels,
    duplicate labels, a missing ``time_s`` channel, or a malformed stamp.
    """
    if len(dim_labels) != 2 or len(dim_sizes) != 2 or len(dim_strides) != 2:
        raise LayoutError(f'expected 2 layout dimensions (samples, channels), got '
                          f'{len(dim_sizes)}')
    n, c = int(dim_sizes[0]), int(dim_sizes[1])
    labels = tuple(x.strip() for x in dim_labels[1].split(',')) if dim_labels[1] else ()
    if len(labels) != c:
        raise LayoutError(f'dim[1] lists {len(labels)} labels for size {c}')
    if len(set(labels)) != len(labels):
        raise LayoutError('duplicate channel labels')
    if TIME not in labels:
        raise LayoutError(f'no {TIME} channel')
    if int(dim_strides[1]) != c or int(dim_strides[0]) != n * c:
        raise LayoutError(f'strides {list(dim_strides)} do not match sizes [{n}, {c}] '
                          '(row-major)')
    arr = np.asarray(data, dtype=float)
    if data_offset != 0 or arr.size != n * c:
        raise LayoutError(f'{arr.size} values (offset {data_offset}) for {n} x {c}')
    stamp = Stamp.parse(dim_labels[0]) if dim_labels[0] != SAMPLES_LABEL else None
    return Block(labels, arr.reshape(n, c), stamp)


def fields_of(msg: Any) -> tuple[list[str], list[int], list[int], int, Any]:
    """
    Return the fields :func:`decode` takes, of any Float64MultiArray-shaped object.

    The fields :func:`decode` takes, of any object shaped like a Float64MultiArray
    (``msg.layout.dim[i].label/size/stride``, ``msg.layout.data_offset``, ``msg.data``).
    """
    dims = msg.layout.dim
    return ([d.label for d in dims], [int(d.size) for d in dims],
            [int(d.stride) for d in dims], int(msg.layout.data_offset), msg.data)


def to_arrays(msg: Any) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """
    Return the (times, channels) of a vibration message.

    The samples' times as int64 ns (exact from the stamp) and {channel label: float64
    samples} for every channel but ``time_s``.

    ``msg`` is anything with the fields of a Float64MultiArray (see :func:`fields_of`).
    Raises :class:`LayoutError` if it does not follow the contract.
    """
    block = decode(*fields_of(msg))
    channels = {lbl: block.data[:, i].copy() for i, lbl in enumerate(block.labels)
                if lbl != TIME}
    return block.times_ns(), channels
