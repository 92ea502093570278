"""The real rosbag2 (scripts/build_rosbag2.sh, doc/rosbag2.md): find its build and run `ros2 bag ...` in its own
environment, as a user's shell does after `source <build>/env.sh`.

The build has a venv of its own; this test process runs in the project's. So the child gets a clean environment:
none of this venv's PATH, PYTHONPATH or LD_LIBRARY_PATH, and no `_ROS_WHEELS_BOOTSTRAP_COMPLETE` (the wheels'
.pth re-executes Python once with LD_LIBRARY_PATH pointing at its own venv, unless that guard is already set: an
inherited guard would leave `ros2` on this venv's libraries). Then the build's env.sh (ROS_DISTRO=jazzy,
AMENT_PREFIX_PATH=<its venv>, PATH, `source install/setup.bash`), then the test's ROS_DOMAIN_ID and LOCALHOST.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

#: What a ROS environment of the test process must not hand to the build's processes.
_DROP = ("PYTHONPATH", "PYTHONHOME", "LD_LIBRARY_PATH", "VIRTUAL_ENV", "AMENT_PREFIX_PATH", "COLCON_PREFIX_PATH",
         "CMAKE_PREFIX_PATH", "_ROS_WHEELS_BOOTSTRAP_COMPLETE", "ROS_DISTRO", "ROS_VERSION", "ROS_PYTHON_VERSION",
         "PYTEST_CURRENT_TEST")


def build_dir() -> Path:
    """Where scripts/build_rosbag2.sh builds: $AP_ROSBAG2_DIR or ${AP_CACHE:-~/.cache/adaptive_pendulum}/rosbag2."""
    if os.environ.get("AP_ROSBAG2_DIR"):
        return Path(os.environ["AP_ROSBAG2_DIR"])
    cache = os.environ.get("AP_CACHE") or str(Path.home() / ".cache" / "adaptive_pendulum")
    return Path(cache) / "rosbag2"


@dataclass
class Topic:
    type: str
    count: int


@dataclass
class Info:
    """`ros2 bag info` as printed (rosbag2_py format_bag_metadata)."""

    text: str
    fields: dict[str, str]
    topics: dict[str, Topic]

    @property
    def messages(self) -> int:
        return int(self.fields["Messages"])


_TOPIC = re.compile(r"Topic: (\S+) \| Type: (\S+) \| Count: (\d+) \| Serialization Format: (\S+)")


def parse_info(text: str) -> Info:
    fields, topics = {}, {}
    for line in text.splitlines():
        m = _TOPIC.search(line)
        if m:
            assert m.group(4) == "cdr", line
            topics[m.group(1)] = Topic(m.group(2), int(m.group(3)))
        elif ":" in line and not line.startswith(" "):
            key, _, value = line.partition(":")
            fields[key.strip()] = value.strip()
    return Info(text, fields, topics)


def keep_all_overrides(path: Path, topics: dict[str, dict]) -> Path:
    """A `--qos-profile-overrides-path` file: each topic KEEP_ALL with the reliability and durability of its QoS
    dict (wire/qos.py form). rosbag2 otherwise plays and records with KEEP_LAST 10 whatever the topic offers
    (Rosbag2QoS default_history), and a reliable reader that falls behind loses messages (doc/rosbag2.md)."""
    import yaml

    path.write_text(yaml.safe_dump({name: {"history": "keep_all", "reliability": q.get("reliability", "reliable"),
                                           "durability": q.get("durability", "volatile")}
                                    for name, q in topics.items()}))
    return path


def recorded_qos(bag) -> dict[str, dict]:
    """{topic: QoS dict} of a bag's topics with messages, as played back: reliable unless a recorded publisher was
    best effort, transient local if every one was."""
    from adaptive_pendulum.bag.reader import Bag

    b = Bag(bag)
    out = {}
    for name, t in b.topics.items():
        offers = b.offered_qos(name)
        if t.count:
            out[name] = {"reliability": "best_effort" if any(q.get("reliability") == "best_effort" for q in offers)
                         else "reliable",
                         "durability": "transient_local" if offers and all(q.get("durability") == "transient_local"
                                                                            for q in offers) else "volatile"}
    return out


def graph_qos() -> dict[str, dict]:
    """{topic: QoS dict} of what the graph offers on every topic our recorder records (wire/qos.py), root namespace."""
    from adaptive_pendulum.wire import qos
    from adaptive_pendulum.wire import topics as T

    return {name if name.startswith("/") else "/" + name: qos.offered(name) for name in T.recorded()}


class Rosbag2:
    """The build in `root`; env(domain) is the environment of a `ros2` process in that ROS domain."""

    def __init__(self, root: Path):
        self.root = root
        base = {k: v for k, v in os.environ.items() if k not in _DROP}
        here = str(Path(sys.prefix) / "bin")
        base["PATH"] = os.pathsep.join(p for p in base.get("PATH", "").split(os.pathsep) if p and p != here)
        out = subprocess.run(["bash", "-c", f"source '{root / 'env.sh'}' >/dev/null && env -0"], env=base,
                             capture_output=True, check=True, timeout=60).stdout
        self.base = dict(kv.split("=", 1) for kv in out.decode().split("\0") if "=" in kv)
        self.ros2 = str(root / "install" / "bin" / "ros2")

    @classmethod
    def find(cls) -> tuple["Rosbag2 | None", str]:
        """(the build, "") or (None, why not: one line)."""
        root = build_dir()
        if not (root / "env.sh").is_file() or not (root / ".stamp").is_file():
            return None, f"rosbag2 is not built in {root} (scripts/build_rosbag2.sh builds it)"
        return cls(root), ""

    def env(self, domain: int | str) -> dict:
        return {**self.base, "ROS_DOMAIN_ID": str(domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
                "ROS_DISTRO": "jazzy", "PYTHONUNBUFFERED": "1"}

    def run(self, args: list[str], domain: int | str, timeout: float = 60) -> subprocess.CompletedProcess:
        """`ros2 bag ARGS` to its end."""
        return subprocess.run([self.ros2, "bag", *map(str, args)], env=self.env(domain), capture_output=True,
                              text=True, timeout=timeout, stdin=subprocess.DEVNULL)

    def popen(self, args: list[str], domain: int | str) -> subprocess.Popen:
        """`ros2 bag ARGS` in the background (stdout and stderr merged, text)."""
        return subprocess.Popen([self.ros2, "bag", *map(str, args)], env=self.env(domain), stdin=subprocess.DEVNULL,
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)

    def resume_player(self, readers: dict[str, list[str]], domain: int | str, settle: float = 3.0,
                      timeout: float = 60, players: tuple[str, ...] = ("rosbag2_player",)) -> None:
        """Resume `ros2 bag play --start-paused` (each of the player nodes `players`, by their node names) once the
        graph shows a player's publisher on every topic of `readers` and the subscription of each node named there,
        and `settle` s later (the player sends from the first instant on: a reader that has not matched it yet
        misses the start; rosbag2 Jazzy cannot wait for one). The graph shows an endpoint once this process has
        discovered it; the player's writer matches the reader on its own discovery, later on a busy machine: with
        1 s, CI's copy lacked the first 412-494 samples of the volatile topics and every parameter event."""
        import json

        p = subprocess.run([str(self.root / "venv" / "bin" / "python"), "-c", _RESUME, json.dumps(readers),
                            str(settle), str(timeout), json.dumps(list(players))], env=self.env(domain),
                           capture_output=True, text=True, timeout=timeout + 30, stdin=subprocess.DEVNULL)
        assert p.returncode == 0, p.stdout + p.stderr

    def info(self, path, domain: int | str = 0) -> Info:
        """`ros2 bag info PATH` (a bag directory: its metadata.yaml; a .mcap file: the storage plugin's reading of
        the file's summary and rosbag2 metadata record)."""
        p = self.run(["info", path], domain)
        assert p.returncode == 0, p.stdout + p.stderr
        return parse_info(p.stdout)


_RESUME = """
import json, sys, time
import rclpy
from rosbag2_interfaces.srv import Resume

readers, settle, timeout = json.loads(sys.argv[1]), float(sys.argv[2]), float(sys.argv[3])
players = json.loads(sys.argv[4])
rclpy.init()
node = rclpy.create_node("resume_player")
deadline = time.monotonic() + timeout
def shown(topic):
    subs = {i.node_name for i in node.get_subscriptions_info_by_topic(topic)}
    return (any(i.node_name in players for i in node.get_publishers_info_by_topic(topic))
            and all(n in subs for n in readers[topic]))
while not all(shown(t) for t in readers):
    if time.monotonic() > deadline:
        sys.exit("not in the graph: " + ", ".join(t for t in readers if not shown(t)))
    rclpy.spin_once(node, timeout_sec=0.05)
time.sleep(settle)
clients = {name: node.create_client(Resume, f"/{name}/resume") for name in players}
for name, client in clients.items():
    if not client.wait_for_service(timeout_sec=timeout):
        sys.exit(f"no /{name}/resume service")
futures = {name: client.call_async(Resume.Request()) for name, client in clients.items()}
for name, future in futures.items():
    rclpy.spin_until_future_complete(node, future, timeout_sec=timeout)
    if not future.done():
        sys.exit(f"no answer from /{name}/resume")
"""
