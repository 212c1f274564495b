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
The ROS 2 layer: the simulator and monitor nodes, thin over the pure core.

Nodes (one per file, each with the same ``main()``, :mod:`.node_main`)
    ``SimulatorNode`` (:mod:`.simulator_node`, ``ros2 run gear_vib_sim simulator``),
    ``MonitorNode`` (:mod:`.monitor_node`, ``ros2 run gear_vib_sim monitor``).
Parameters (:mod:`.parameters`)
    ROS descriptors and type handling from the parameter contract.
Clients (:mod:`.view`)
    ``MonitorView``: a running simulator and monitor as plain Python values (the demo).
Messages (:mod:`.messages`)
    ``to_message`` and ``from_message``: the vibration contract on std_msgs messages.

Importing this package sets one BLAS thread for the process (before numpy loads): the
nodes' matrices are small and idle OpenBLAS threads busy-wait, which a node would pay as
CPU time.  Every node module lives here, so the setting always comes first.
"""
import os

for _var in ('OPENBLAS_NUM_THREADS', 'OMP_NUM_THREADS', 'MKL_NUM_THREADS'):
    os.environ.setdefault(_var, '1')

from .._lazy import lazy_exports  # noqa: E402 - after the BLAS setting, on purpose

_EXPORTS = {
    'SimulatorNode': 'simulator_node',
    'MonitorNode': 'monitor_node',
    'MonitorView': 'view',
    'run_node': 'node_main',
}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, globals())
