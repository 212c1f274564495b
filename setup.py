"""ament_python build of gear_vib_sim; also a plain pip-installable package.

The ROS client stack is an extra (``[ros]``) so that the pure core (stiffness, dynamics,
indicators, alarms, the ``gear-vib`` command for non-ROS subcommands) installs and works
with numpy, scipy and PyYAML alone.
"""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'gear_vib_sim'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*', 'bench']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/config', glob('config/*.yaml')),
        ('share/' + PACKAGE + '/launch', glob('launch/*launch.py')),
    ],
    package_data={PACKAGE: ['config/*.yaml']},
    include_package_data=True,
    python_requires='>=3.10',
    install_requires=['setuptools', 'numpy>=1.24', 'scipy>=1.10', 'PyYAML>=6'],
    extras_require={
        'ros': ['ros-jazzy-rclpy[fastrtps]', 'ros-jazzy-common-interfaces'],
        'test': ['pytest>=7', 'pytest-timeout', 'colcon-common-extensions'],
        'plot': ['matplotlib'],
    },
    zip_safe=True,
    maintainer='gear_vib_sim developers',
    maintainer_email='gear-vib-sim@example.com',
    description='Synthetic vibration of a cracked spur gear pair (Chen & Shao 2011) on ROS 2',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'gear-vib = gear_vib_sim.cli:main',
            'simulator = gear_vib_sim.simulator_node:main',
            'monitor = gear_vib_sim.monitor_node:main',
        ],
    },
)
