"""Shared test set-up: every test session gets its own ROS_DOMAIN_ID (isolation from other
ROS traffic on the machine), inherited by the node processes the tests start."""
import os
import random

if 'GEAR_VIB_TEST_DOMAIN' not in os.environ:
    os.environ['GEAR_VIB_TEST_DOMAIN'] = str(random.Random().randint(1, 101))
os.environ['ROS_DOMAIN_ID'] = os.environ['GEAR_VIB_TEST_DOMAIN']
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
