"""The security-enabled middleware for the secure-mode tests (#22): find the build scripts/build_secure.sh made, the
environment that loads it ahead of the wheels, keystores made by sros2's own API from a policy, and what a process
really loaded (/proc/PID/maps).

The build is at $AP_SECURE_DIR, else ${AP_CACHE:-~/.cache/adaptive_pendulum}/secure; `require()` skips with one line
when it is absent (CI does not build it).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
POLICY = ROOT / "config" / "security" / "policy.xml"
PYVER = f"python{sys.version_info[0]}.{sys.version_info[1]}"


def build_dir() -> Path:
    cache = Path(os.environ.get("AP_CACHE") or Path.home() / ".cache" / "adaptive_pendulum")
    return Path(os.environ.get("AP_SECURE_DIR") or cache / "secure")


def require() -> Path:
    """The build, or a one-line skip."""
    import pytest

    d = build_dir()
    if not (d / "BUILD").is_file():
        pytest.skip(f"no security-enabled Fast DDS at {d} (bash scripts/build_secure.sh builds it, doc/secure.md)")
    if f"python: {PYVER}" not in (d / "BUILD").read_text():
        pytest.skip(f"the secure build at {d} was made for another Python than {PYVER} (--force rebuilds it)")
    return d


def library_path(build: Path) -> str:
    """The whole library path, the build first: the wheels' bootstrapper would put it in a per-process order."""
    site = Path(sys.prefix) / "lib" / PYVER / "site-packages"
    return os.pathsep.join([str(build / "rmw" / "lib"), str(build / "fastdds" / "lib"), str(Path(sys.prefix) / "lib"),
                            *sorted(str(p) for p in site.glob("ros_*.libs"))])


def environment(env: dict, build: Path, keystore: Path | None = None) -> dict:
    """`env` with the secure build loaded ahead of the wheels' libraries (and, with a keystore, DDS Security on in
    Enforce mode for every process that inherits it)."""
    out = {**env, "LD_LIBRARY_PATH": library_path(build), "_ROS_WHEELS_BOOTSTRAP_COMPLETE": "1"}
    if keystore is not None:
        out.update({"ROS_SECURITY_ENABLE": "true", "ROS_SECURITY_STRATEGY": "Enforce",
                    "ROS_SECURITY_KEYSTORE": str(keystore)})
    return out


_GENERATE = """
import sys
from pathlib import Path
from sros2.api._artifact_generation import generate_artifacts
generate_artifacts(Path(sys.argv[1]), [], [Path(p) for p in sys.argv[2:]])
"""


def make_keystore(keystore: Path, env: dict, build: Path, *policies: Path) -> Path:
    """A keystore (created if absent) with an enclave and signed permissions for each enclave of the policies
    (default: the shipped one), by sros2's Python API in a subprocess. The permissions name env's ROS_DOMAIN_ID."""
    sp = build / "python" / "lib" / PYVER / "site-packages"
    sub = {**environment(env, build), "PYTHONPATH": os.pathsep.join([str(sp), env.get("PYTHONPATH", "")]),
           "AMENT_PREFIX_PATH": os.pathsep.join([str(build / "python"), sys.prefix])}
    done = subprocess.run([sys.executable, "-c", _GENERATE, str(keystore), *map(str, policies or (POLICY,))],
                          env=sub, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr
    return keystore


def loaded(pid: int) -> list[str]:
    """The Fast DDS and rmw_fastrtps libraries mapped into process `pid`."""
    with open(f"/proc/{pid}/maps") as f:
        paths = {line.split()[-1] for line in f if "/lib" in line}
    return sorted(p for p in paths if "libfastrtps" in p or "librmw_fastrtps" in p)


def secure_libraries(pid: int, build: Path) -> bool:
    """Whether `pid` runs on the build's libfastrtps and rmw_fastrtps, and on no other copy of them."""
    libs = loaded(pid)
    return bool(libs) and all(p.startswith(str(build)) for p in libs) and \
        any("libfastrtps.so" in p for p in libs) and any("librmw_fastrtps_cpp" in p for p in libs)
