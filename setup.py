"""ament_python package adaptive_pendulum: installs with colcon on ROS 2 Jazzy and with pip into a plain venv.

`ros2 run PKG EXE` looks only in <prefix>/lib/PKG/EXE. colcon (`setup.py install --install-scripts
$base/lib/adaptive_pendulum`, or `develop` with setup.cfg's script_dir in --symlink-install mode) puts the console
scripts there itself. pip (a wheel) puts them in <prefix>/bin and ignores setup.cfg, so for a wheel only, the
`install` command below adds one small sh wrapper per console script under lib/adaptive_pendulum/ that execs the
script in <prefix>/bin. colcon never sees the wrappers (they are not in the static data_files), so they can never
shadow its console scripts.
"""

import os
import runpy
from glob import glob

from setuptools import find_packages, setup
from setuptools.command.install import install as _install

PACKAGE = "adaptive_pendulum"
GRAPH = runpy.run_path(os.path.join(os.path.dirname(os.path.abspath(__file__)), PACKAGE, "graph.py"))  # the node list
SCRIPTS = {**{exe: GRAPH["module"](exe) for exe in GRAPH["NODES"]}, GRAPH["CLI"]: "adaptive_pendulum.app.cli"}
WRAPPER = """#!/bin/sh
# `ros2 run {pkg} {exe}` looks only in <prefix>/lib/{pkg}/; pip installed the console script in <prefix>/bin.
bin="$(dirname "$0")/../../bin/{exe}"
[ -x "$bin" ] && exec "$bin" "$@"
exec python3 -m {module} "$@"
"""


class install(_install):  # noqa: N801 - the setuptools command name
    """`install`, plus the lib/<pkg>/ wrappers when the console scripts go elsewhere (a wheel for pip)."""

    def run(self):
        lib_pkg = os.path.join(self.install_data, "lib", PACKAGE)
        if os.path.normpath(self.install_scripts) != os.path.normpath(lib_pkg):
            out = os.path.join(self.get_finalized_command("build").build_base, "ros2_run_wrappers")
            os.makedirs(out, exist_ok=True)
            files = []
            for exe, module in SCRIPTS.items():
                path = os.path.join(out, exe)
                with open(path, "w") as f:
                    f.write(WRAPPER.format(pkg=PACKAGE, exe=exe, module=module))
                os.chmod(path, 0o755)
                files.append(path)
            self.distribution.data_files.append(("lib/" + PACKAGE, files))
        super().run()


setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*", "bench", "bench.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
        ("share/" + PACKAGE, ["package.xml"]),
        ("share/" + PACKAGE + "/config", sorted(glob("config/*.yaml") + glob("config/*.xml") + glob("config/*.json"))),
        ("share/" + PACKAGE + "/config/security", sorted(glob("config/security/*.xml"))),  # #12: the SROS2 policy
        ("share/" + PACKAGE + "/launch", sorted(glob("launch/*.launch.py"))),
    ],
    cmdclass={"install": install},
    # The ROS 2 Python packages (rclpy, messages, launch) come from apt on a ROS install (package.xml) and from
    # the ros-jazzy-* wheels in a plain venv (README), so they are not listed here.
    install_requires=["numpy>=1.26", "scipy>=1.11", "numba>=0.58", "pyyaml>=6.0", "mcap>=1.1", "mcap-ros2-support>=0.5",
                      "matplotlib>=3.6", "tqdm>=4.64", "dask>=2022.12", "distributed>=2022.12", "setuptools",
                      "foxglove-sdk>=0.30"],
    extras_require={"test": ["pytest", "pytest-timeout", "rosbags>=0.10", "psutil", "colcon-common-extensions",
                            "ruff", "websocket-client>=1.7",
                            # the documentation site (doc/): built by test/test_docs.py with warnings as errors
                            "sphinx>=7.2", "myst-parser>=2.0"]},
    zip_safe=True,
    maintainer="adaptive_pendulum developers",
    maintainer_email="dev@adaptive-pendulum.org",
    description="Nordgren & Meckl (1993): neural-network vs. model-based adaptive control of a double pendulum, "
                "as ROS 2 nodes",
    license="Apache-2.0",
    entry_points={"console_scripts": [f"{exe} = {module}:main" for exe, module in SCRIPTS.items()]},
)
