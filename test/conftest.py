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
Shared test set-up.

Every test session gets its own ROS_DOMAIN_ID (isolation from other ROS traffic on the
machine), inherited by the node processes the tests start.
"""
import os
import random

if 'GEAR_VIB_TEST_DOMAIN' not in os.environ:
    os.environ['GEAR_VIB_TEST_DOMAIN'] = str(random.Random().randint(1, 101))
os.environ['ROS_DOMAIN_ID'] = os.environ['GEAR_VIB_TEST_DOMAIN']
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')


def pytest_configure(config):
    """Register the markers of the ament linter tests (colcon test selects by them)."""
    for name in ('linter', 'flake8', 'pep257', 'copyright'):
        config.addinivalue_line('markers', f'{name}: an ament linter test')
