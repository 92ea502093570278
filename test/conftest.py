"""Test-wide ROS environment: DDS on loopback only, and a ROS domain of this run's own (no cross-talk)."""

import itertools
import os

import pytest

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.pop("ROS_LOCALHOST_ONLY", None)
# Each pytest process owns ten domains, picked by its pid, so concurrent runs on one machine do not meet.
_BASE = 1 + (os.getpid() % 23) * 10
os.environ["ROS_DOMAIN_ID"] = str(_BASE)
_domains = itertools.cycle(range(_BASE + 1, _BASE + 10))


@pytest.fixture
def ros_env():
    """Environment for node subprocesses: LOCALHOST discovery and a domain id no other test here uses now."""
    env = dict(os.environ)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["ROS_DOMAIN_ID"] = str(next(_domains))
    env["PYTHONUNBUFFERED"] = "1"
    return env
