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
The ``fault_state`` topic contract: the ground truth of a run, one row per message.

A fault-state message is a ``std_msgs/Float64MultiArray`` in the layout of the vibration
stream (:mod:`.stream`) with one row: the columns :data:`FAULT_STATE_FIELDS` (crack size,
cracked tooth, speed, load, ...) and the stamp of the first sample the row holds for.
The simulator node publishes it; recordings (bags, HDF5 files) store the same rows as the
labels of the samples.  Pure module: no ROS import.
"""
from __future__ import annotations

from typing import Any, Mapping

__all__ = ['FAULT_STATE_FIELDS', 'fault_state_row']

FAULT_STATE_FIELDS = ('time_s', 'crack_length_m', 'crack_depth_m', 'crack_depth_end_m',
                      'crack_angle_deg', 'cracked_tooth', 'crack_through_width',
                      'pinion_speed_rpm', 'load_torque_nm', 'face_width_m', 'pinion_teeth',
                      'gear_teeth', 'speed_profile_active', 'build_pending')


def fault_state_row(values: Mapping[str, Any], speed_rpm: float, time_s: float,
                    build_pending: bool = False) -> list[float]:
    """
    Return one fault-state row, in the order of :data:`FAULT_STATE_FIELDS`.

    ``values``: the model's parameters in effect (:mod:`gear_vib_sim.physics.params`);
    ``speed_rpm``: the nominal pinion speed at ``time_s`` (it differs from
    ``pinion_speed_rpm`` under a speed profile); ``time_s``: the time of the first sample
    the row holds for; ``build_pending``: a parameter change is being built.
    """
    row = {
        **{k: float(values[k]) for k in FAULT_STATE_FIELDS if k in values},
        'time_s': float(time_s),
        'crack_through_width': float(values['crack_length_m'] >= values['face_width_m']),
        'pinion_speed_rpm': float(speed_rpm),
        'speed_profile_active': float(bool(values.get('speed_profile'))),
        'build_pending': float(bool(build_pending)),
    }
    return [row[f] for f in FAULT_STATE_FIELDS]
