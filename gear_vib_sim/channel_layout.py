"""The ``vibration`` topic contract: channel labels with units, and block (de)coding.

A vibration message is a ``std_msgs/Float64MultiArray`` holding one block of samples in
rows and channels in columns (row-major):

* ``layout.dim[0]``: label ``samples``, size = number of samples n, stride = n * c;
* ``layout.dim[1]``: label = the channel labels, comma separated, size = c, stride = c;
* ``layout.data_offset`` = 0.

A channel label is the channel name followed by its unit (``pinion_y_accel_mps2``,
``pinion_y_disp_m``); ``time_s`` (ROS time of each sample, s) and ``pinion_angle_rad``
(unwrapped nominal + vibratory pinion angle, for order tracking) are always present.

This module is pure (no ROS import): it works on label strings, sizes and flat arrays, so
the monitor, the tests and offline tools share one implementation.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

__all__ = ['UNIT_SUFFIX', 'TIME', 'SHAFT', 'LayoutError', 'label', 'split_label', 'encode',
           'decode', 'Block', 'SAMPLES_LABEL']

SAMPLES_LABEL = 'samples'
TIME = 'time_s'
SHAFT = 'pinion_angle'

UNIT_SUFFIX: dict[str, str] = {
    's': 's', 'm': 'm', 'm/s': 'mps', 'm/s^2': 'mps2', 'rad': 'rad', 'rad/s': 'radps',
    'N': 'n', 'N/m': 'npm', '1': '1',
}
_UNIT_OF_SUFFIX = {v: k for k, v in UNIT_SUFFIX.items()}


class LayoutError(ValueError):
    """A vibration message whose layout does not follow the contract (reason in args)."""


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
           channels: Sequence[str]) -> tuple[list[str], np.ndarray]:
    """Labels and the (n, c) row-major array of ``channels`` taken from ``block``."""
    labels = [label(c, units[c]) for c in channels]
    data = np.column_stack([np.asarray(block[c], dtype=float) for c in channels])
    return labels, np.ascontiguousarray(data)


@dataclass(frozen=True)
class Block:
    """A decoded vibration block: labels in order and an (n, c) array."""

    labels: tuple[str, ...]
    data: np.ndarray

    @property
    def n(self) -> int:
        return self.data.shape[0]

    def column(self, lbl: str) -> np.ndarray:
        return self.data[:, self.labels.index(lbl)]

    def find(self, name: str) -> str | None:
        """The label of channel ``name`` (with or without its unit suffix), or None."""
        for lbl in self.labels:
            if lbl == name or split_label(lbl)[0] == name:
                return lbl
        return None


def decode(dim_labels: Sequence[str], dim_sizes: Sequence[int], dim_strides: Sequence[int],
           data_offset: int, data: Sequence[float] | np.ndarray) -> Block:
    """Check a Float64MultiArray layout against the contract and return the block.

    Raises :class:`LayoutError` with a reason for: not two dimensions, a size or stride
    that does not match the data length, a channel count that does not match the labels,
    duplicate labels, or a missing ``time_s`` channel.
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
    return Block(labels, arr.reshape(n, c))
