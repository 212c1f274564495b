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
Launch the simulator and the monitor of gear_vib_sim in one namespace.

    ros2 launch gear_vib_sim gear_vib_demo.launch.py
    ros2 launch gear_vib_sim gear_vib_demo.launch.py namespace:=gearbox_1 \
        real_time_factor:=2.0 crack_depth_m:=0.0015 crack_growth_rate_mps:=0.0003

The same pair as ``gear-vib demo`` (which also drives the crack growth and prints a live
view); here the crack grows only if its rates are set.  The model's and the monitor's
parameters come from config/gear_pair.yaml and config/monitor.yaml; the arguments override
a few of them.  Watch it with ``ros2 topic echo /diagnostics``, rqt_robot_monitor, or a
plot of ``/<namespace>/indicators/<name>``.
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare

ARGUMENTS = (
    # name, default, type, description
    ('namespace', 'gear_vib_demo', str, 'namespace of both nodes'),
    ('real_time_factor', '1.0', float, 'simulated seconds per wall second'),
    ('noise_accel_mps2', '20.0', float, 'accelerometer measurement noise, m/s^2'),
    ('crack_depth_m', '0.0', float, 'crack depth q0 at the starting face, m'),
    ('crack_length_m', '0.0', float, 'crack length along the width, m'),
    ('crack_growth_rate_mps', '0.0', float, 'crack growth along the width, m/s'),
    ('crack_depth_growth_rate_mps', '0.0', float, 'crack growth in depth, m/s'),
    ('channel', 'pinion_y_accel', str, 'channel the monitor watches'),
    ('window_revs', '10', int, 'monitor window, revolutions'),
)
SIMULATOR = ('real_time_factor', 'noise_accel_mps2', 'crack_depth_m', 'crack_length_m',
             'crack_growth_rate_mps', 'crack_depth_growth_rate_mps')
MONITOR = ('channel', 'window_revs')


def generate_launch_description():
    """Declare the arguments, then the two nodes."""
    share = FindPackageShare('gear_vib_sim')
    types = {name: kind for name, _, kind, _ in ARGUMENTS}

    def params(names):
        return {n: ParameterValue(LaunchConfiguration(n), value_type=types[n]) for n in names}

    namespace = LaunchConfiguration('namespace')
    return LaunchDescription([
        *(DeclareLaunchArgument(name, default_value=default, description=text)
          for name, default, _, text in ARGUMENTS),
        Node(package='gear_vib_sim', executable='simulator', name='simulator',
             namespace=namespace, output='screen',
             parameters=[PathJoinSubstitution([share, 'config', 'gear_pair.yaml']),
                         PathJoinSubstitution([share, 'config', 'simulator.yaml']),
                         params(SIMULATOR)]),
        Node(package='gear_vib_sim', executable='monitor', name='monitor',
             namespace=namespace, output='screen',
             parameters=[PathJoinSubstitution([share, 'config', 'monitor.yaml']),
                         params(MONITOR)]),
    ])
