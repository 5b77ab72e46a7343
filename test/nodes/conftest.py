"""Node tests run real rclpy nodes over DDS: a domain of this test process's own.

Domains 101-232 are above the 1-100 that scripts/env.sh picks, so a node test never
shares a domain with another test run on this machine (discovery stays on localhost).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

os.environ["ROS_DOMAIN_ID"] = str(101 + os.getpid() % 132)
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
sys.path.insert(0, str(Path(__file__).parent))

CONFIG = Path(__file__).resolve().parents[2] / "config"


@pytest.fixture
def config_dir() -> Path:
    """The package's scenario files."""
    return CONFIG
