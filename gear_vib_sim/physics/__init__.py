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
The physics: gear pair, mesh stiffness and the six-degree-of-freedom dynamics.

Chen & Shao (2011), sections 1-3.  Pure Python (numpy, scipy, PyYAML): no ROS import.

Parameters (:mod:`.params`)
    ``ParamSpec``, ``ParameterError``, ``SPECS`` (the model's), ``SIMULATOR_SPECS`` (the
    simulator's run), ``ALL_SPECS``, ``DEFAULT_CHANNELS``, ``defaults``, ``resolve``,
    ``check_value``, ``parse_override``, ``parse_overrides``, ``load_params_file``;
    cross-parameter checks (:mod:`.validation`): ``check_consistency``,
    ``check_channels``.
Geometry (:mod:`.geometry`)
    ``Gear``, ``GearPair``, ``involute``.
Mesh stiffness, Eqs. 4-20 (:mod:`.stiffness`)
    ``Crack``, ``MeshStiffness``, ``MeshCurve``, ``hertz_stiffness``, ``fillet_compliance``;
    the paper's Table 3 (:mod:`.paper`): ``TABLE3``, ``table3``.
Dynamics, Eqs. 21-22
    the equations of motion (:mod:`.equations`): ``GearDynamics``, ``CHANNELS``,
    ``CHANNEL_UNITS``, ``STATE_NAMES``; the propagation scheme (:mod:`.propagation`):
    ``PeriodicModel``; the streaming simulator (:mod:`.simulator`): ``Simulator``,
    ``Prepared``, ``build_model``; a reference solution (:mod:`.reference`):
    ``solve_reference``; the crack's life (:mod:`.crack_growth`): ``CrackGrowth``.
"""
from .._lazy import lazy_exports

_EXPORTS = {
    **dict.fromkeys(['ParamSpec', 'ParameterError', 'SPECS', 'SIMULATOR_SPECS', 'ALL_SPECS',
                     'DEFAULT_CHANNELS', 'defaults', 'resolve', 'check_value', 'parse_override',
                     'parse_overrides', 'load_params_file'], 'params'),
    **dict.fromkeys(['check_consistency', 'check_channels'], 'validation'),
    **dict.fromkeys(['Gear', 'GearPair', 'involute'], 'geometry'),
    **dict.fromkeys(['Crack', 'MeshStiffness', 'MeshCurve', 'hertz_stiffness',
                     'fillet_compliance'], 'stiffness'),
    **dict.fromkeys(['TABLE3', 'table3'], 'paper'),
    **dict.fromkeys(['GearDynamics', 'CHANNELS', 'CHANNEL_UNITS', 'STATE_NAMES'], 'equations'),
    'PeriodicModel': 'propagation',
    **dict.fromkeys(['Simulator', 'Prepared', 'build_model'], 'simulator'),
    'solve_reference': 'reference',
    'CrackGrowth': 'crack_growth',
}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, globals())
