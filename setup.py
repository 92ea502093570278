"""ament_python package adaptive_pendulum: installs with colcon on ROS 2 Jazzy and with pip into a plain venv."""

import os
from glob import glob

from setuptools import find_packages, setup

PACKAGE = "adaptive_pendulum"
NODES = {
    "trajectory_generator": "adaptive_pendulum.nodes.trajectory_generator",
    "pendulum_plant": "adaptive_pendulum.nodes.pendulum_plant",
    "pd_controller": "adaptive_pendulum.nodes.pd_controller",
    "feedforward_controller": "adaptive_pendulum.nodes.feedforward_controller",
    "mcap_recorder": "adaptive_pendulum.nodes.mcap_recorder",
    "bag_player": "adaptive_pendulum.nodes.bag_player",
}
HERE = os.path.dirname(os.path.abspath(__file__))
WRAPPER = """#!/bin/sh
# `ros2 run {pkg} {exe}` looks only in <prefix>/lib/{pkg}/. pip puts console scripts in <prefix>/bin,
# colcon in lib/{pkg}/ (where this file then stands instead): run whichever exists.
bin="$(dirname "$0")/../../bin/{exe}"
[ -x "$bin" ] && exec "$bin" "$@"
exec python3 -m {module} "$@"
"""


def ros2_run_wrappers():
    """One small executable per node under lib/<pkg>/ (data_files), so ros2cli finds the nodes after pip install."""
    out = os.path.join("build", "ros2_run_wrappers")
    os.makedirs(os.path.join(HERE, out), exist_ok=True)
    files = []
    for exe, module in NODES.items():
        path = os.path.join(out, exe)
        with open(os.path.join(HERE, path), "w") as f:
            f.write(WRAPPER.format(pkg=PACKAGE, exe=exe, module=module))
        os.chmod(os.path.join(HERE, path), 0o755)
        files.append(path)
    return files


setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "bench"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
        ("share/" + PACKAGE, ["package.xml"]),
        ("share/" + PACKAGE + "/config", sorted(glob("config/*.yaml"))),
        ("share/" + PACKAGE + "/launch", sorted(glob("launch/*.py"))),
        ("lib/" + PACKAGE, ros2_run_wrappers()),
    ],
    # The ROS 2 Python packages (rclpy, messages) come from apt on a ROS install and from the
    # ros-jazzy-* wheels in a plain venv (README), so they are not listed here.
    install_requires=["numpy>=1.26", "scipy>=1.11", "numba>=0.58", "pyyaml>=6.0", "mcap>=1.1", "matplotlib>=3.6",
                      "setuptools"],
    extras_require={"test": ["pytest", "pytest-timeout", "rosbags>=0.10", "psutil"]},
    zip_safe=True,
    maintainer="adaptive_pendulum developers",
    maintainer_email="dev@adaptive-pendulum.org",
    description="Nordgren & Meckl (1993): neural-network vs. model-based adaptive control of a double pendulum, as ROS 2 nodes",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [f"{exe} = {module}:main" for exe, module in NODES.items()]
        + ["adaptive-pendulum = adaptive_pendulum.cli:main"],
    },
)
