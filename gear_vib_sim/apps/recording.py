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
Recorded runs as ``.npz`` files: one array per channel plus the run's metadata.

``gear-vib simulate`` writes, and ``gear-vib indicators`` reads, files holding

* one float64 array per channel, named as the dynamic model's channels
  (``pinion_y_accel``, ``pinion_y_disp``, ``mesh_force``, ``time_s``, ...);
* ``sample_rate_hz`` (a scalar), ``units_json`` (channel -> unit) and ``params_json``
  (every parameter of the run, so a file says how it was made).

Pure module: no ROS import.
"""
from __future__ import annotations

from dataclasses import dataclass
import json
from pathlib import Path
from typing import Any, Mapping

import numpy as np

__all__ = ['Recording', 'save_recording', 'load_recording']

_META = ('sample_rate_hz', 'units_json', 'params_json')


@dataclass(frozen=True)
class Recording:
    channels: dict[str, np.ndarray]
    sample_rate_hz: float
    units: dict[str, str]
    params: dict[str, Any]

    @property
    def duration_s(self) -> float:
        return len(self.channels['time_s']) / self.sample_rate_hz


def save_recording(path: str | Path, channels: Mapping[str, np.ndarray], sample_rate_hz: float,
                   units: Mapping[str, str], params: Mapping[str, Any],
                   compress: bool = False) -> None:
    """Write a recording (``np.savez``; ``compress``: ``np.savez_compressed``)."""
    clash = set(channels) & set(_META)
    if clash:
        raise ValueError(f'channel names clash with metadata: {sorted(clash)}')
    save = np.savez_compressed if compress else np.savez
    save(path, **{k: np.asarray(v, dtype=float) for k, v in channels.items()},
         sample_rate_hz=np.float64(sample_rate_hz),
         units_json=np.array(json.dumps(dict(units))),
         params_json=np.array(json.dumps(dict(params))))


def load_recording(path: str | Path) -> Recording:
    """Read a recording written by :func:`save_recording`; ValueError if it is not one."""
    with np.load(path, allow_pickle=False) as data:
        missing = [k for k in _META + ('time_s',) if k not in data.files]
        if missing:
            raise ValueError(f'{path}: not a gear_vib_sim recording (missing {missing})')
        channels = {k: data[k] for k in data.files if k not in _META}
        return Recording(channels, float(data['sample_rate_hz']),
                         json.loads(str(data['units_json'])), json.loads(str(data['params_json'])))
