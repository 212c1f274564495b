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

r"""
Launch a fleet of gearboxes from a fleet description, packed as ``gear-vib fleet`` packs it.

    ros2 launch gear_vib_sim fleet.launch.py
    ros2 launch gear_vib_sim fleet.launch.py fleet:=/path/to/my_fleet.yaml processes:=4

Checks the description first (a bad entry stops the launch with the gearbox and the
parameter named, nothing started), then starts the same packed processes as
``gear-vib fleet``: ``python -m gear_vib_sim.ros.fleet FLEET --part I/K`` for I = 0..K-1,
each running every K-th gearbox (a simulator and a monitor in the gearbox's namespace).
``processes:=0`` (the default) takes the file's ``processes``, else one per core.
"""
import sys
import tempfile

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, ExecuteProcess, OpaqueFunction
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.substitutions import FindPackageShare


def packed_processes(context):
    """Return one ExecuteProcess per packed process of the fleet."""
    from gear_vib_sim.ros.fleet_config import load_fleet

    path = LaunchConfiguration('fleet').perform(context)
    count = int(LaunchConfiguration('processes').perform(context))
    fleet = load_fleet(path)
    count = max(1, min(count, len(fleet.gearboxes))) if count else fleet.process_count()
    start = tempfile.mkdtemp(prefix='gear_vib_fleet_start_')     # the parts start together
    return [ExecuteProcess(cmd=[sys.executable, '-m', 'gear_vib_sim.ros.fleet', path,
                                '--part', f'{i}/{count}', '--start-together', start],
                           name=f'fleet_{i}', output='screen', sigterm_timeout='5')
            for i in range(count)]


def generate_launch_description():
    """Declare the arguments, then the packed processes."""
    example = PathJoinSubstitution([FindPackageShare('gear_vib_sim'), 'config',
                                    'fleet_example.yaml'])
    return LaunchDescription([
        DeclareLaunchArgument('fleet', default_value=example,
                              description='fleet description (YAML)'),
        DeclareLaunchArgument('processes', default_value='0',
                              description='packed processes (0: as the file says, else one '
                                          'per core)'),
        OpaqueFunction(function=packed_processes),
    ])
