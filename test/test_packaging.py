"""The install layout in both worlds: package.xml, colcon (ament_python, plain and --symlink-install), pip.

`ros2 run PKG EXE` runs <prefix>/lib/PKG/EXE, so every console script must land there, start, and (for the nodes)
reject a bad parameter with a one-line error and exit code 2.
"""

from __future__ import annotations

import ast
import os
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = "adaptive_pendulum"
CLI = "adaptive-pendulum"

# One bad parameter per node, owned by that node, and the name its error line must mention.
BAD_PARAMETER = {
    "trajectory_generator": ("duration:=-1.0", "duration"),
    "pendulum_plant": ("integrator:=bogus", "integrator"),
    "pd_controller": ("kp:=[-1.0, 1.0]", "kp"),
    "feedforward_controller": ("learning_law:=bogus", "learning_law"),
    "mcap_recorder": ("chunk_size:=1", "chunk_size"),
    "bag_player": ("rate:=-1.0", "rate"),
    "live_view": ("max_hz:=0.0", "max_hz"),
}

# Top-level modules imported by the package and the package.xml key that provides each (lz4 and zstandard have no
# rosdep key: pip installs them with mcap, which the mcap-ros2-support pip key brings).
PROVIDED_BY = {
    "numpy": "python3-numpy", "scipy": "python3-scipy", "numba": "python3-numba", "yaml": "python3-yaml",
    "matplotlib": "python3-matplotlib", "tqdm": "python3-tqdm", "mcap": "mcap-ros2-support",
    "mcap_ros2": "mcap-ros2-support",
    "lz4": "mcap-ros2-support", "zstandard": "mcap-ros2-support",
    "rclpy": "rclpy", "builtin_interfaces": "builtin_interfaces", "rcl_interfaces": "rcl_interfaces",
    "rosgraph_msgs": "rosgraph_msgs", "std_msgs": "std_msgs", "sensor_msgs": "sensor_msgs",
    "diagnostic_msgs": "diagnostic_msgs", "lifecycle_msgs": "lifecycle_msgs",
    "ament_index_python": "ament_index_python", "launch": "launch", "launch_ros": "launch_ros",
    "pytest": "python3-pytest", "psutil": "python3-psutil", "rosbags": "python3-rosbags-pip",
    "PIL": "python3-pil", "dask": "python3-dask", "distributed": "python3-distributed",
    "colcon_core": "python3-colcon-common-extensions", "catkin_pkg": "python3-colcon-common-extensions",
    "websocket": "python3-websocket", "selenium": "python3-selenium",
}
# Imports with no rosdep key in ros/rosdistro (rosdep/python.yaml, checked 2026-08), installed with pip as the README
# says: the module, its PyPI name (setup.py must require it) and the README's install line.
NO_ROSDEP_KEY = {"foxglove": "foxglove-sdk"}
# Keys ros/rosdistro does not define (yet): the package's own rosdep source defines them.
LOCAL_KEYS = {"python3-dask", "python3-distributed"}
COPY_IGNORE = shutil.ignore_patterns(".venv", ".git", "build", "install", "log", "runs", "out", "__pycache__",
                                     "*.egg-info", ".pytest_cache", "*.mcap", "*.nbi", "*.nbc")


def console_scripts() -> list[str]:
    """The console scripts setup.py installs: the node list of graph.py (which setup.py reads) plus the CLI."""
    from adaptive_pendulum.graph import NODES

    assert "graph.py" in (ROOT / "setup.py").read_text(), "setup.py no longer takes its node list from graph.py"
    return sorted(NODES) + [CLI]


def imported_modules(paths) -> set[str]:
    names = set()
    for path in paths:
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                names.update(a.name.split(".")[0] for a in node.names)
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names.add(node.module.split(".")[0])
    return {n for n in names if n not in sys.stdlib_module_names and n != PACKAGE}


def manifest() -> dict[str, set[str]]:
    root = ET.parse(ROOT / "package.xml").getroot()
    tags = {}
    for element in root:
        tags.setdefault(element.tag, set()).add((element.text or "").strip())
    return tags


def one_line_error(proc: subprocess.CompletedProcess, name: str) -> None:
    out = (proc.stdout + proc.stderr).strip()
    assert proc.returncode == 2, f"exit code {proc.returncode}: {out}"
    assert "Traceback" not in out, out
    assert len(out.splitlines()) == 1 and "error" in out and name in out, out


# -- package.xml ------------------------------------------------------------------------------------------

def test_manifest_is_an_ament_python_package_with_every_import_declared():
    tags = manifest()
    root = ET.parse(ROOT / "package.xml").getroot()
    assert root.get("format") == "3" and tags["name"] == {PACKAGE}
    assert root.find("export/build_type").text == "ament_python"
    run_keys = tags.get("exec_depend", set()) | tags.get("depend", set())
    test_keys = run_keys | tags.get("test_depend", set())
    run_imports = imported_modules([*(ROOT / PACKAGE).rglob("*.py"), *(ROOT / "launch").glob("*.py")])
    local = {p.stem for p in (ROOT / "test").rglob("*.py")} | {"test"}  # the tests and their support/ helpers
    test_imports = imported_modules((ROOT / "test").rglob("*.py")) - local
    for modules, keys, what in ((run_imports, run_keys, "exec_depend"), (test_imports, test_keys, "test_depend")):
        modules = modules - NO_ROSDEP_KEY.keys()
        unknown = sorted(modules - PROVIDED_BY.keys())
        assert not unknown, f"imports {unknown}: add their rosdep keys to package.xml and to PROVIDED_BY"
        missing = sorted({PROVIDED_BY[m] for m in modules} - keys)
        assert not missing, f"package.xml lacks <{what}> {missing}"


def test_pip_only_dependencies_are_required_by_setup_py_and_documented():
    setup_py, readme = (ROOT / "setup.py").read_text(), (ROOT / "README.md").read_text()
    for module, dist in NO_ROSDEP_KEY.items():
        assert f'"{dist}' in setup_py, f"setup.py install_requires lacks {dist} (imported as {module})"
        assert f"pip install {dist}" in readme, f"the README does not say to `pip install {dist}`"


def test_keys_rosdistro_lacks_are_in_the_packages_own_rosdep_source():
    import yaml

    local = yaml.safe_load((ROOT / "rosdep" / "adaptive_pendulum.yaml").read_text())
    assert set(local) == LOCAL_KEYS
    declared = manifest().get("exec_depend", set())
    assert LOCAL_KEYS <= declared
    for key, rules in local.items():
        assert rules["ubuntu"] == [key] and rules["debian"] == [key], key  # the Debian/Ubuntu package of that name


def test_catkin_pkg_accepts_the_manifest():
    catkin_pkg = pytest.importorskip("catkin_pkg.package")  # comes with colcon; colcon needs it to see ament_python
    pkg = catkin_pkg.parse_package(str(ROOT / "package.xml"))
    pkg.validate()
    assert pkg.get_build_type() == "ament_python"
    assert pkg.version == setup_version()


def setup_version() -> str:
    tree = ast.parse((ROOT / "setup.py").read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.keyword) and node.arg == "version":
            return ast.literal_eval(node.value)
    raise AssertionError("setup.py has no version")


# -- colcon -----------------------------------------------------------------------------------------------

def colcon() -> str:
    pytest.importorskip("colcon_core")
    exe = shutil.which("colcon", path=str(Path(sys.executable).parent)) or shutil.which("colcon")
    if exe is None:
        pytest.skip("colcon_core imports but there is no colcon executable")
    return exe


def colcon_build(ws: Path, *flags: str) -> None:
    env = dict(os.environ, COLCON_HOME=str(ws / ".colcon"))
    proc = subprocess.run([colcon(), "--log-base", str(ws / "log"), "build", "--base-paths", str(ws / "src"),
                           "--build-base", str(ws / "build"), "--install-base", str(ws / "install"), *flags],
                          cwd=ws, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]


def sourced(ws: Path, *cmd: str, env: dict, timeout: float = 60) -> subprocess.CompletedProcess:
    """Run cmd after `source install/setup.bash`, as a user of the workspace would."""
    script = 'source "$1/setup.bash" && shift && exec "$@"'
    return subprocess.run(["bash", "-c", script, "_", str(ws / "install"), *cmd], env=env, capture_output=True,
                          text=True, timeout=timeout, cwd=ws)


@pytest.fixture
def workspace(tmp_path) -> Path:
    shutil.copytree(ROOT, tmp_path / "src" / PACKAGE, ignore=COPY_IGNORE)
    return tmp_path


def check_colcon_install(ws: Path, env: dict) -> Path:
    lib = ws / "install" / PACKAGE / "lib" / PACKAGE
    for exe in console_scripts():
        path = lib / exe
        assert path.is_file() and os.access(path, os.X_OK), f"{path} is missing or not executable"
        first = path.read_text().splitlines()[0]
        assert first.startswith("#!") and "python" in first, f"{path} is not colcon's console script: {first}"
    share = ws / "install" / PACKAGE / "share"
    assert (share / "ament_index" / "resource_index" / "packages" / PACKAGE).is_file()
    assert (share / PACKAGE / "launch" / "experiment.launch.py").is_file()
    assert (share / PACKAGE / "config" / "paper_gas_compact.yaml").is_file()

    where = sourced(ws, sys.executable, "-c", f"import {PACKAGE}; print({PACKAGE}.__file__)", env=env)
    assert where.returncode == 0, where.stderr
    module = Path(where.stdout.strip())
    assert ws in module.parents, f"the workspace's setup.bash does not put its own {PACKAGE} first: {module}"

    cli = sourced(ws, str(lib / CLI), "--help", env=env)
    assert cli.returncode == 0 and "simulate" in cli.stdout, cli.stdout + cli.stderr
    for exe in console_scripts():
        if exe == CLI:
            continue
        assert exe in BAD_PARAMETER, f"add a bad parameter for the new executable {exe} to BAD_PARAMETER"
        param, name = BAD_PARAMETER[exe]
        one_line_error(sourced(ws, str(lib / exe), "--ros-args", "-p", param, env=env), name)
    return module


@pytest.mark.timeout(120)
def test_colcon_build_installs_every_executable_for_ros2_run(workspace, ros_env):
    colcon_build(workspace)
    module = check_colcon_install(workspace, ros_env)
    assert (workspace / "install") in module.parents


@pytest.mark.timeout(120)
def test_colcon_symlink_install_runs_the_sources(workspace, ros_env):
    colcon_build(workspace)  # then switch to --symlink-install, as a developer would
    colcon_build(workspace, "--symlink-install")
    module = check_colcon_install(workspace, ros_env)
    src = workspace / "src" / PACKAGE
    assert src in module.resolve().parents, f"{module} is not the source tree's copy"
    config = workspace / "install" / PACKAGE / "share" / PACKAGE / "config" / "paper_gas_compact.yaml"
    assert config.is_symlink() and src in config.resolve().parents


# -- pip --------------------------------------------------------------------------------------------------

@pytest.mark.timeout(120)
def test_pip_install_puts_a_ros2_run_wrapper_for_every_console_script_in_lib(tmp_path, ros_env):
    src = tmp_path / "src"
    shutil.copytree(ROOT, src, ignore=COPY_IGNORE)
    prefix = tmp_path / "prefix"
    # --ignore-installed: without it pip first uninstalls the package from this venv (the editable install).
    proc = subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "--ignore-installed", "--no-compile",
                           "--prefix", str(prefix), "--disable-pip-version-check", "-q", str(src)],
                          capture_output=True, text=True, timeout=110)
    if proc.returncode and "Could not find a version that satisfies the requirement setuptools" in proc.stderr:
        pytest.skip("pip cannot reach an index for the build dependencies")
    assert proc.returncode == 0, proc.stderr[-3000:]
    lib = prefix / "lib" / PACKAGE
    assert sorted(p.name for p in lib.iterdir() if os.access(p, os.X_OK)) == sorted(console_scripts())
    for exe in console_scripts():
        assert (prefix / "bin" / exe).is_file(), f"pip did not install the console script {exe} in bin/"
    share = prefix / "share"
    assert (share / "ament_index" / "resource_index" / "packages" / PACKAGE).is_file()
    assert (share / PACKAGE / "package.xml").is_file()
    assert (share / PACKAGE / "launch" / "experiment.launch.py").is_file()
    assert sorted(p.name for p in (share / PACKAGE / "config").glob("*.yaml")) == \
        sorted(p.name for p in (ROOT / "config").glob("*.yaml"))

    site = next(prefix.glob("lib/python3*/site-packages"))
    env = dict(ros_env, PYTHONPATH=os.pathsep.join(filter(None, [str(site), ros_env.get("PYTHONPATH")])))
    cli = subprocess.run([str(lib / CLI), "--help"], env=env, capture_output=True, text=True, timeout=60)
    assert cli.returncode == 0 and "simulate" in cli.stdout, cli.stdout + cli.stderr
    param, name = BAD_PARAMETER["pendulum_plant"]
    one_line_error(subprocess.run([str(lib / "pendulum_plant"), "--ros-args", "-p", param], env=env,
                                  capture_output=True, text=True, timeout=60), name)
