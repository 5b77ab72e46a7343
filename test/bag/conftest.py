"""Bag tests that start rclpy nodes use a DDS domain of this test process's own.

scripts/env.sh picks a random domain of 1-100 per shell: two test runs on one machine can
draw the same one and see each other's /plant/measured. As test/nodes/conftest.py does,
domains 101-232 by process id keep a run's replays and recorders to itself.
"""

import os

os.environ["ROS_DOMAIN_ID"] = str(101 + os.getpid() % 132)
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
