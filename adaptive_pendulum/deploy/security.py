"""Secure mode (#12): the graph under DDS Security (SROS2), one enclave per node, permissions from the wire contract.

`enclave(node)` is /adaptive_pendulum/<node>; `policy_xml()` the SROS2 policy (format 0.2.0) that lets each node
publish only its own topics (wire/topics.py NODE_TOPICS), subscribe to what it reads, answer its own parameter
services and call only the ones it uses: config/security/policy.xml is this text (test/test_integrity.py).
`check_keystore` finds every enclave's files where rcl and rmw_dds_common look for them
(KEYSTORE/enclaves/adaptive_pendulum/<node>/: REQUIRED_FILES); `probe` asks the middleware whether it can create
a participant in the plant's enclave in Enforce mode: the Fast DDS of the PyPI wheels cannot ("This Fast DDS
version doesn't have the security libraries"), and `adaptive-pendulum run --secure` then refuses in one line
(exit 2) instead of starting insecure. No ROS import at module level.

#22: every node rclpy creates has its implicit endpoints in its profile (IMPLICIT: /rosout, /parameter_events, the
parameter services, ~/get_type_description, the sim-time clock; a managed node (#25) its lifecycle services and
transition events, LIFECYCLE), the probe (PROBE) and the bring-up's watcher (RUN_BRINGUP) have enclaves of their
own, the live view's second node (TAPS) a profile in the live view's enclave (permissions are per participant, one
per process). `check_permissions` reads each enclave's permissions.xml (what sros2 signed into
permissions.p7s) and names the first node whose grant lacks a topic or service of its profile in the run's namespace
and domain, before anything starts. The security-enabled build these were verified with: doc/secure.md.
"""

from __future__ import annotations

import fnmatch
import os
import subprocess
import sys
from pathlib import Path
from xml.etree import ElementTree
from xml.sax.saxutils import escape

from .. import SOURCE_CONFIG
from ..core.errors import BadInput
from ..graph import CONTROLLERS, GRAPH, LIVE_VIEW, MCAP_RECORDER, PENDULUM_PLANT, RUN_BRINGUP
from ..wire.topics import CLOCK, DIAGNOSTICS, NODE_TOPICS, PARAMETER_EVENTS, RECORDER_PUBLISHES, TYPES

ROOT = "/adaptive_pendulum"  # every enclave of the graph lives under it
PROBE = "security_probe"  # `probe`'s node: can the middleware make a secure participant at all
TAPS = f"{LIVE_VIEW}_taps"  # the live view's second node, in its participant (nodes/live_view.py)
#: What rmw_dds_common (security.cpp get_security_files) needs in an enclave directory (crl.pem is optional).
REQUIRED_FILES = ("identity_ca.cert.pem", "cert.pem", "key.pem", "permissions_ca.cert.pem", "governance.p7s",
                  "permissions.p7s")
#: The nodes `run --secure` starts, each in its enclave (the live view with --live).
SECURE_NODES = GRAPH + (MCAP_RECORDER, LIVE_VIEW, RUN_BRINGUP, PROBE)
#: The nodes rclpy creates in an enclave's participant besides the one it is named after.
EXTRA_NODES = {LIVE_VIEW: (TAPS,)}
POLICY = SOURCE_CONFIG / "security" / "policy.xml"
PARAMETER_SERVICES = ("describe_parameters", "get_parameter_types", "get_parameters", "list_parameters",
                      "set_parameters", "set_parameters_atomically")
#: What rclpy makes for every node (rclpy.node.Node): the /rosout and /parameter_events writers, its parameter
#: services, ~/get_type_description (start_type_description_service), the /clock reader of use_sim_time:=true (the
#: bring-up remaps /clock into the namespace: CLOCK, relative). A node may make fewer; the policy grants these.
IMPLICIT = {"publish": ["/rosout", PARAMETER_EVENTS], "subscribe": [CLOCK],
            "reply": [f"~/{s}" for s in PARAMETER_SERVICES] + ["~/get_type_description"], "request": []}
#: What rclpy.lifecycle adds to a managed node (#25): its lifecycle services and ~/transition_event.
LIFECYCLE_SERVICES = ("change_state", "get_state", "get_available_states", "get_available_transitions",
                      "get_transition_graph")
LIFECYCLE = {"publish": ["~/transition_event"], "subscribe": [], "reply": [f"~/{s}" for s in LIFECYCLE_SERVICES],
             "request": []}
NO_SECURITY = "doesn't have the security libraries"
PROBE_TIMEOUT_S = 30.0
#: The nodes whose parameters the live view reads (nodes/live_parameters.py, its default `parameter_nodes`: the
#: controllers and itself, `~`) and the plant (the monitor's true values).
LIVE_PARAMETER_NODES = (*CONTROLLERS, "~", PENDULUM_PLANT)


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
    """What `node` may do, by the wire contract, IMPLICIT included: publish, subscribe (topics), reply, request
    (services). Names are relative to the graph's namespace (the profile's ns), `~/` the node's own."""
    pub: list[str] = []
    sub: list[str] = []
    request: list[str] = []
    if node in NODE_TOPICS:  # and the reports: end_with_run (#20), the feedforward's gains from pd_controller's
        pub, sub = list(NODE_TOPICS[node][0]), list(NODE_TOPICS[node][1])
        sub += [DIAGNOSTICS] if DIAGNOSTICS not in sub else []
    elif node == MCAP_RECORDER:  # every topic of the contract; the parameters of the graph's nodes at start
        pub, sub = list(RECORDER_PUBLISHES), [t for t in TYPES if t not in RECORDER_PUBLISHES] + [PARAMETER_EVENTS]
        request = [f"{n}/{s}" for n in GRAPH for s in ("list_parameters", "get_parameters")]
    elif node == LIVE_VIEW:  # what a Foxglove client watches (its taps read them: one participant); the Parameters
        sub = list(TYPES) + ["/rosout", PARAMETER_EVENTS]  # panel: an AsyncParameterClient (all six services) for
        request = [f"{n}/{s}" for n in LIVE_PARAMETER_NODES for s in PARAMETER_SERVICES]  # each node it reads
    elif node == RUN_BRINGUP:  # reads the reports, says it is ready; steps the nodes (#25, app/manager.py)
        sub = [DIAGNOSTICS]
        request = [f"{n}/{s}" for n in GRAPH + (MCAP_RECORDER,) for s in ("change_state", "get_state",
                                                                           "set_parameters")]
    elif node not in (PROBE, TAPS):
        raise BadInput(f"no permissions for {node!r}: not a node of the graph ({', '.join(SECURE_NODES)})")
    if node not in (PROBE, TAPS):  # every node of the graph reports on diagnostics
        pub.append(DIAGNOSTICS)
    own = {"publish": pub, "subscribe": sub, "reply": [], "request": request}
    implicit = {k: IMPLICIT[k] + (LIFECYCLE[k] if node not in (PROBE, TAPS, RUN_BRINGUP) else []) for k in IMPLICIT}
    return {k: own[k] + [x for x in implicit[k] if x not in own[k]] for k in own}


def profiles(node: str) -> tuple[str, ...]:
    """The nodes of `node`'s enclave (its participant): itself and the ones it makes beside it."""
    return (node,) + EXTRA_NODES.get(node, ())


def policy_xml(namespace: str = "/") -> str:
    """The SROS2 policy of the graph in `namespace` (`ros2 security generate_artifacts -p`; `adaptive-pendulum
    policy --namespace NS` prints it)."""
    out = ['<?xml version="1.0" encoding="UTF-8"?>',
           "<!-- adaptive_pendulum (#12, #22): one enclave per node; generated from wire/topics.py by security.py -->",
           '<policy version="0.2.0">', "  <enclaves>"]
    for node in SECURE_NODES:
        out += [f'    <enclave path="{enclave(node)}">', "      <profiles>"]
        for name in profiles(node):
            p = permissions(name)
            out.append(f'        <profile ns="{escape(namespace)}" node="{name}">')
            for kind, tag in (("publish", "topics"), ("subscribe", "topics"), ("reply", "services"),
                              ("request", "services")):
                if p[kind]:
                    item = tag[:-1]
                    out.append(f'          <{tag} {kind}="ALLOW">')
                    out += [f"            <{item}>{escape(x)}</{item}>" for x in p[kind]]
                    out.append(f"          </{tag}>")
            out.append("        </profile>")
        out += ["      </profiles>", "    </enclave>"]
    out += ["  </enclaves>", "</policy>"]
    return "\n".join(out) + "\n"


def check_namespace(namespace: str | None) -> str:
    """The namespace a policy is made for: absolute, '/' for none; else BadInput."""
    ns = namespace or "/"
    if not ns.startswith("/") or "//" in ns or any(not (c.isalnum() or c in "_/") for c in ns) or \
            any(part[:1].isdigit() for part in ns.split("/")):
        raise BadInput(f"--namespace {namespace}: not an absolute ROS namespace (e.g. /exp2)")
    return ns.rstrip("/") or "/"


def dds_name(name: str, node: str, namespace: str) -> str:
    """A policy name as DDS sees it, as sros2's permissions.xsl expands it: '/x' stays, '~/x' is the node's, 'x'
    the namespace's."""
    ns = namespace.rstrip("/")
    if name.startswith("/"):
        return name
    if name.startswith("~"):
        return f"{ns}/{node}{name[1:]}"
    return f"{ns}/{name}"


def needs(node: str, namespace: str = "/") -> list[tuple[str, str]]:
    """What `node`'s participant must be allowed in DDS terms: (publish|subscribe, DDS topic) for each profile of
    its enclave (services as their rq/rr request and reply topics)."""
    out: list[tuple[str, str]] = []
    for name in profiles(node):
        p = permissions(name)
        for kind in ("publish", "subscribe"):
            out += [(kind, "rt" + dds_name(t, name, namespace)) for t in p[kind]]
        for s in p["reply"]:
            out += [("subscribe", f"rq{dds_name(s, name, namespace)}Request"),
                    ("publish", f"rr{dds_name(s, name, namespace)}Reply")]
        for s in p["request"]:
            out += [("publish", f"rq{dds_name(s, name, namespace)}Request"),
                    ("subscribe", f"rr{dds_name(s, name, namespace)}Reply")]
    return out


def _in_domains(rule, domain: int) -> bool:
    for d in rule.iter("domains"):
        for x in d:
            if x.tag == "id" and int(x.text) == domain:
                return True
            if x.tag == "id_range":
                lo, hi = x.findtext("min"), x.findtext("max")
                if int(lo or 0) <= domain <= int(hi if hi is not None else 232):
                    return True
    return False


def check_permissions(keystore: Path, nodes, namespace: str | None = None, domain: int | None = None) -> None:
    """Each node's enclave grants what its profiles need in `namespace` and `domain` (default: ROS_DOMAIN_ID), by its
    permissions.xml (sros2 writes it beside permissions.p7s; an enclave without one is left to the middleware).
    Else one line naming the node and the first thing its grant lacks."""
    ns = check_namespace(namespace)
    domain = int(os.environ.get("ROS_DOMAIN_ID") or 0) if domain is None else domain
    hint = f"`adaptive-pendulum policy{'' if ns == '/' else ' --namespace ' + ns}`"
    for node in nodes:
        path = enclave_dir(keystore, node) / "permissions.xml"
        if not path.is_file():
            continue
        try:
            root = ElementTree.parse(path).getroot()
        except ElementTree.ParseError as exc:
            raise BadInput(f"--secure {keystore}: {path}: {exc}") from None
        grant = next((g for g in root.iter("grant") if g.findtext("subject_name") == f"CN={enclave(node)}"), None)
        if grant is None:
            raise BadInput(f"--secure {keystore}: the permissions of {node} have no grant for {enclave(node)}")
        rules = [r for r in grant.findall("allow_rule") if _in_domains(r, domain)]
        deny = [r for r in grant.findall("deny_rule") if _in_domains(r, domain)]
        if not rules:
            raise BadInput(f"--secure {keystore}: the permissions of {node} ({enclave(node)}) allow nothing in domain "
                           f"{domain} (sros2 writes ROS_DOMAIN_ID's: make the keystore with ROS_DOMAIN_ID={domain})")
        for kind, topic in needs(node, ns):
            patterns = [t.text or "" for r in rules for k in r.findall(kind) for t in k.iter("topic")]
            denied = [t.text or "" for r in deny for k in r.findall(kind) for t in k.iter("topic")]
            if not any(fnmatch.fnmatchcase(topic, pat) for pat in patterns) or \
                    any(fnmatch.fnmatchcase(topic, pat) for pat in denied):
                raise BadInput(f"--secure {keystore}: the permissions of {node} ({enclave(node)}) do not allow it to "
                               f"{kind} {topic} (namespace {ns}, domain {domain}): make its enclaves from the policy "
                               f"{hint} prints (ros2 security generate_artifacts -k KEYSTORE -p POLICY)")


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
    Node(sys.argv[1]).destroy_node()  # every implicit endpoint: rosout, parameter services, type description, clock
except Exception as exc:
    text = str(exc).split("error creating node: ")[-1].strip().splitlines()
    print("probe: " + (text[0] if text else type(exc).__name__), flush=True)
    sys.exit(1)
finally:
    rclpy.try_shutdown()
"""


def probe(keystore: Path, env: dict | None = None, namespace: str | None = None) -> None:
    """A participant in the probe's own enclave (PROBE, in the run's namespace, with every IMPLICIT endpoint), Enforce
    mode, in a short subprocess: the middleware's own answer. Raises BadInput (one line) when it cannot be made."""
    env = {**(os.environ if env is None else env), **environment(keystore)}
    ns = check_namespace(namespace)
    cmd = [sys.executable, "-c", _PROBE, PROBE, "--ros-args", *enclave_args(PROBE), "-r", f"__ns:={ns}",
           "-p", "use_sim_time:=true"] + (["-r", "/clock:=clock"] if ns != "/" else [])  # as bringup.ros_args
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
                       "start insecure instead (the PyPI wheels' Fast DDS is built without it; doc/secure.md builds "
                       "one that has it)")
    raise BadInput(f"--secure: the middleware refused the enclave {enclave(PROBE)} of the node {PROBE} (namespace "
                   f"{ns}): {line.split(', at /')[0]}")


def secure(keystore: Path, nodes, env: dict | None = None, namespace: str | None = None) -> dict[str, str]:
    """Everything `run --secure` checks before any node starts (the enclaves' files, their permissions for this
    namespace and domain, the middleware with the probe's enclave); returns the environment to add."""
    env = os.environ if env is None else env
    nodes = list(nodes) + ([PROBE] if PROBE not in nodes else [])
    check_keystore(keystore, nodes)
    check_permissions(keystore, nodes, namespace, int(env.get("ROS_DOMAIN_ID") or 0))
    probe(keystore, env, namespace)
    return environment(keystore)
