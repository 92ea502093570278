"""Test-wide ROS environment: DDS on loopback only, and a ROS domain of this run's own (no cross-talk)."""

import itertools
import os
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent / "support"))  # the harnesses (test/support/) for every test
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)  # the venv is an ament prefix (ros2cli and launch, where built)
os.environ.pop("ROS_LOCALHOST_ONLY", None)
# Each pytest process owns ten domains, picked by its pid (or AP_TEST_DOMAIN_BASE), so concurrent runs on one
# machine do not meet.
_BASE = int(os.environ.get("AP_TEST_DOMAIN_BASE") or 1 + (os.getpid() % 23) * 10)
os.environ["ROS_DOMAIN_ID"] = str(_BASE)
_domains = itertools.cycle(range(_BASE + 1, _BASE + 10))


@pytest.fixture
def ros_env():
    """Environment for node subprocesses: LOCALHOST discovery and a domain id no other test here uses now."""
    env = dict(os.environ)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["ROS_DOMAIN_ID"] = str(next(_domains))
    env["PYTHONUNBUFFERED"] = "1"
    env["RCUTILS_LOGGING_BUFFERED_STREAM"] = "0"  # every log line at once: a killed node's last lines are kept
    # this checkout's package in every node process, whatever their working directory (an older copy may be installed)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT)] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
    return env


@pytest.fixture(autouse=True)
def no_leftover_processes():
    """Whatever a test started and left running is killed at its teardown (a leaked node in a reused ROS domain would
    talk to the next test's graph). Processes of longer-lived fixtures were there before the test: left alone."""
    import psutil

    me = psutil.Process()
    before = {p.pid for p in me.children(recursive=True)}
    yield
    for p in me.children(recursive=True):
        if p.pid not in before:
            try:
                if p.status() != psutil.STATUS_ZOMBIE:
                    p.kill()
            except psutil.NoSuchProcess:
                pass


# The layers of the suite (#21): `unit` runs no ROS node (the fast lane, `scripts/test.sh --fast`, less `slow`),
# `packaging` the install layout, `graph` everything that starts nodes. A file's layer, unless its tests are marked
# themselves.
UNIT = {"test_cdr_raw.py", "test_layout.py", "test_lint.py", "test_bag_offline.py", "test_bag_honest.py"}
PACKAGING = {"test_packaging.py", "test_launch.py"}


def pytest_collection_modifyitems(items):
    for item in items:
        name = item.path.name
        if any(m.name in ("unit", "graph", "packaging") for m in item.iter_markers()):
            continue
        layer = ("unit" if name.startswith("test_core_") or name in UNIT else
                 "packaging" if name in PACKAGING else "graph")
        item.add_marker(getattr(pytest.mark, layer))
