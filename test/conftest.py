"""Test-wide ROS environment: DDS on loopback only, and a ROS domain of this run's own (no cross-talk)."""

import itertools
import os

import pytest

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.pop("ROS_LOCALHOST_ONLY", None)
_BASE = 1 + (os.getpid() % 40) * 2  # domains 1..80, two per run
os.environ.setdefault("ROS_DOMAIN_ID", str(_BASE))
_domains = itertools.cycle(range(81, 101))


@pytest.fixture
def ros_env():
    """Environment for node subprocesses: LOCALHOST discovery and a domain id no other test here uses now."""
    env = dict(os.environ)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["ROS_DOMAIN_ID"] = str(next(_domains) if os.environ.get("AP_SHARED_DOMAIN") is None else os.environ["ROS_DOMAIN_ID"])
    env["PYTHONUNBUFFERED"] = "1"
    return env
