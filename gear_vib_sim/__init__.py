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
gear_vib_sim: synthetic vibration of a spur gear pair with a tooth root crack, on ROS 2.

The physics is the model of Chen & Shao (2011): the time-varying mesh stiffness by the
potential energy method with a root crack along the width and in depth, driving a
six-degree-of-freedom dynamic model with mesh damping and friction.

The subpackages are the layers of the design; imports run one way, from the top down:

``gear_vib_sim.apps``
    The ``gear-vib`` command, the live demo, recordings and reports.
``gear_vib_sim.ros``
    The ROS 2 nodes (simulator, monitor), their parameters and their shared ``main()``.
``gear_vib_sim.signal_processing``
    Condition indicators, the time-synchronous average, alarms, the monitor's core and
    the contract of the vibration stream.  No ROS.
``gear_vib_sim.physics``
    Gear geometry, mesh stiffness, the dynamic model, its streaming simulator and the
    parameter contract.  No ROS.
"""

__version__ = '0.1.0'
