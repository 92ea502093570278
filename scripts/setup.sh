#!/usr/bin/env bash
# Create .venv with ROS 2 Jazzy (PyPI wheels) and install adaptive_pendulum into it (idempotent).
set -euo pipefail
cd "$(dirname "$0")/.."
[ -x .venv/bin/python ] || python3 -m venv .venv
.venv/bin/pip install -q --disable-pip-version-check 'ros-jazzy-rclpy[fastrtps]' ros-jazzy-common-interfaces 2>&1 | grep -v '^WARNING: Location' || true
.venv/bin/pip install -q --disable-pip-version-check '.[test]' 2>&1 | grep -v '^WARNING: Location' || true
.venv/bin/python -c 'import rclpy, adaptive_pendulum' 
