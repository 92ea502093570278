"""Secure mode (#12): the graph under DDS Security (SROS2), one enclave per node, permissions from the wire contract.

`enclave(node)` is /adaptive_pendulum/<node>; `policy_xml()` the SROS2 policy (format 0.2.0) that lets each node
publish only its own topics (wire/topics.py NODE_TOPICS), subscribe to what it reads, answer its own parameter
services and call only the ones it uses: config/security/policy.xml is this text (test/test_integrity.py).
`check_keystore` finds every enclave's files where rcl and rmw_dds_common look for them
(KEYSTORE/enclaves/adaptive_pendulum/<node>/: REQUIRED_FILES); `probe` asks the middleware whether it can create
a participant in the plant's enclave in Enforce mode: the Fast DDS of the PyPI wheels cannot ("This Fast DDS
version doesn't have the security libraries"), and `adaptive-pendulum run --secure` then refuses in one line
(exit 2) instead of starting insecure. No ROS import at module level.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path
from xml.sax.saxutils import escape

from .. import SOURCE_CONFIG
from ..core.errors import BadInput
from ..graph import CONTROLLERS, GRAPH, LIVE_VIEW, MCAP_RECORDER, PENDULUM_PLANT, RUN_BRINGUP
from ..wire.topics import CLOCK, DIAGNOSTICS, NODE_TOPICS, PARAMETER_EVENTS, RECORDER_PUBLISHES, TYPES

ROOT = "/adaptive_pendulum"  # every enclave of the graph lives under it
#: What rmw_dds_common (security.cpp get_security_files) needs in an enclave directory (crl.pem is optional).
REQUIRED_FILES = ("identity_ca.cert.pem", "cert.pem", "key.pem", "permissions_ca.cert.pem", "governance.p7s",
                  "permissions.p7s")
#: The nodes `run --secure` starts, each in its enclave (the live view with --live).
SECURE_NODES = GRAPH + (MCAP_RECORDER, LIVE_VIEW, RUN_BRINGUP)
POLICY = SOURCE_CONFIG / "security" / "policy.xml"
PARAMETER_SERVICES = ("describe_parameters", "get_parameter_types", "get_parameters", "list_parameters",
                      "set_parameters", "set_parameters_atomically")
NO_SECURITY = "doesn't have the security libraries"
PROBE_TIMEOUT_S = 30.0


def enclave(node: str) -> str:
    return f"{ROOT}/{node}"


def enclave_dir(keystore: Path, node: str) -> Path:
    """Where rcl looks for the enclave's files: KEYSTORE/enclaves/<enclave path>."""
    return Path(keystore) / "enclaves" / enclave(node).lstrip("/")


def environment(keystore: Path) -> dict[str, str]:
    """The variables of every process in secure mode: Enforce, never Permissive (which, with a missing enclave,
    falls back to an insecure participant without a word)."""
    return {"ROS_SECURITY_KEYSTORE": str(Path(keystore).resolve()), "ROS_SECURITY_ENABLE": "true",
            "ROS_SECURITY_STRATEGY": "Enforce"}


def enclave_args(node: str) -> list[str]:
    """The ROS arguments (after --ros-args) that put a node's process in its enclave."""
    return ["--enclave", enclave(node)]


def permissions(node: str) -> dict[str, list[str]]:
    """What `node` may do, by the wire contract: publish, subscribe (topics), reply, request (services). Names are
    relative to the graph's namespace (the profile's ns), `~/` the node's own."""
    pub: list[str] = []
    sub: list[str] = []
    reply = [f"~/{s}" for s in PARAMETER_SERVICES] + ["~/get_type_description"]
    request: list[str] = []
    if node in NODE_TOPICS:
        pub, sub = list(NODE_TOPICS[node][0]), list(NODE_TOPICS[node][1])
        sub += [CLOCK] if CLOCK not in pub + sub else []  # use_sim_time: every node reads the plant's clock
    elif node == MCAP_RECORDER:  # every topic of the contract; the parameters of the graph's nodes at start
        pub, sub = list(RECORDER_PUBLISHES), [t for t in TYPES if t not in RECORDER_PUBLISHES]
        request = [f"{n}/{s}" for n in GRAPH for s in ("list_parameters", "get_parameters")]
    elif node == LIVE_VIEW:  # what a Foxglove client watches; the Parameters panel through the controllers' services
        sub = list(TYPES) + ["/rosout"]
        request = [f"{n}/{s}" for n in CONTROLLERS for s in PARAMETER_SERVICES]
    elif node == RUN_BRINGUP:  # reads the reports, says it is ready; no parameter services of its own
        sub, reply = [DIAGNOSTICS], []
    else:
        raise BadInput(f"no permissions for {node!r}: not a node of the graph ({', '.join(SECURE_NODES)})")
    pub += [DIAGNOSTICS] if DIAGNOSTICS not in pub else []
    pub += ["/rosout"] + ([PARAMETER_EVENTS] if node != RUN_BRINGUP else [])
    if node in (MCAP_RECORDER, LIVE_VIEW):
        sub.append(PARAMETER_EVENTS)
    return {"publish": pub, "subscribe": sub, "reply": reply, "request": request}


def policy_xml(namespace: str = "/") -> str:
    """The SROS2 policy of the graph in `namespace` (`ros2 security generate_artifacts -p`)."""
    out = ['<?xml version="1.0" encoding="UTF-8"?>',
           "<!-- adaptive_pendulum (#12): one enclave per node; generated from wire/topics.py by security.py -->",
           '<policy version="0.2.0">', "  <enclaves>"]
    for node in SECURE_NODES:
        p = permissions(node)
        out += [f'    <enclave path="{enclave(node)}">', "      <profiles>",
                f'        <profile ns="{escape(namespace)}" node="{node}">']
        for kind, tag, items in (("publish", "topics", p["publish"]), ("subscribe", "topics", p["subscribe"]),
                                 ("reply", "services", p["reply"]), ("request", "services", p["request"])):
            if items:
                item = tag[:-1]
                out.append(f'          <{tag} {kind}="ALLOW">')
                out += [f"            <{item}>{escape(name)}</{item}>" for name in items]
                out.append(f"          </{tag}>")
        out += ["        </profile>", "      </profiles>", "    </enclave>"]
    out += ["  </enclaves>", "</policy>"]
    return "\n".join(out) + "\n"


def check_keystore(keystore: Path, nodes) -> None:
    """Every enclave of `nodes` in the keystore with every file rmw_dds_common needs; else one line saying what to
    create."""
    keystore = Path(keystore)
    if not (keystore / "enclaves").is_dir():
        raise BadInput(f"--secure {keystore}: not a keystore (no enclaves/ directory; create it with "
                       f"`ros2 security create_keystore {keystore}`)")
    for node in nodes:
        d = enclave_dir(keystore, node)
        missing = [f for f in REQUIRED_FILES if not (d / f).is_file()]
        if missing:
            raise BadInput(f"--secure {keystore}: enclave {enclave(node)} lacks {', '.join(missing)} (create it with "
                           f"`ros2 security create_enclave {keystore} {enclave(node)}`)")


_PROBE = """
import sys
import rclpy
from rclpy.node import Node
try:
    rclpy.init(args=sys.argv)
    Node("security_probe", enable_rosout=False, start_parameter_services=False).destroy_node()
except Exception as exc:
    text = str(exc).split("error creating node: ")[-1].strip().splitlines()
    print("probe: " + (text[0] if text else type(exc).__name__), flush=True)
    sys.exit(1)
finally:
    rclpy.try_shutdown()
"""


def probe(keystore: Path, env: dict | None = None) -> None:
    """A participant in the plant's enclave, Enforce mode, in a short subprocess: the middleware's own answer.
    Raises BadInput (one line) when it cannot be made."""
    env = {**(os.environ if env is None else env), **environment(keystore)}
    cmd = [sys.executable, "-c", _PROBE, "--ros-args", *enclave_args(PENDULUM_PLANT)]
    try:
        done = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=PROBE_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        raise BadInput(f"--secure: the middleware did not answer within {PROBE_TIMEOUT_S:g} s") from None
    if done.returncode == 0:
        return
    lines = (done.stdout + done.stderr).splitlines()
    line = next((x[len("probe: "):] for x in lines if x.startswith("probe: ")), None)
    line = line or next((x for x in reversed(lines) if "SECURITY ERROR" in x or "rror" in x), "") or \
        f"exit code {done.returncode}"
    if NO_SECURITY in line:
        raise BadInput(f"--secure: {line.split(', at /')[0]}: no DDS Security (SROS2) here, and the graph does not "
                       "start insecure instead (the PyPI wheels' Fast DDS is built without it; a ROS 2 Jazzy install "
                       "has it)")
    raise BadInput(f"--secure: the middleware refused the enclave {enclave(PENDULUM_PLANT)}: {line.split(', at /')[0]}")


def secure(keystore: Path, nodes, env: dict | None = None) -> dict[str, str]:
    """Everything `run --secure` checks before any node starts; returns the environment to add."""
    check_keystore(keystore, nodes)
    probe(keystore, env)
    return environment(keystore)

