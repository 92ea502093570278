"""#12: the plant sums contributions only from the expected publishers (an intruder in another process stops the run,
or is ignored and counted, and not one of its messages enters the sum); secure mode is refused on the wheels, and
the enclaves and permissions are those of the wire contract."""

from __future__ import annotations

import json
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from adaptive_pendulum.deploy import security
from adaptive_pendulum.bag.analysis import load
from adaptive_pendulum.bag.reader import Bag
from adaptive_pendulum.core.errors import BadInput
from adaptive_pendulum.core.sim.experiment import Experiment
from adaptive_pendulum.core.params.scenario import Scenario
from adaptive_pendulum.graph import GRAPH, MCAP_RECORDER, RUN_BRINGUP
from adaptive_pendulum.core.sync.gate import Gate
from adaptive_pendulum.nodes.integrity import Bell
from adaptive_pendulum.wire import cdr, status
from adaptive_pendulum.wire.topics import JOINT_STATE_TYPE, NODE_TOPICS
from intruders import intruder, stop_intruder
from run_harness import RunProcess, alive

pytestmark = pytest.mark.timeout(240)

ROOT = Path(__file__).resolve().parents[1]
FAST = ["--scenario", "paper_gas_compact", "-p", "dt:=0.001"]
SHARED = ("diagnostics", "/rosout", "/parameter_events", "~/transition_event")  # every node's (managed: #25)


def run_beside_intruder(args: list[str], env: dict, **who) -> tuple[RunProcess, int, str]:
    """`adaptive-pendulum run ARGS` with an intruder in the graph from before sample 0; (run, exit code, what the
    intruder printed)."""
    intr = intruder(env, **who)
    try:
        run = RunProcess(["run", *args], env)
        try:
            rc = run.wait(120)
        finally:
            if run.popen.poll() is None:
                run.popen.kill()
    finally:
        sent = stop_intruder(intr)
    return run, rc, sent


def final_report(bag_dir: Path) -> status.Report:
    reports = Bag(bag_dir, ["diagnostics"]).reports()
    return next(r for r in reversed(reports) if r.kind == status.RUN and r.values.get("state") in status.FINAL)


def keystore(root: Path, nodes) -> Path:
    """A keystore layout as `ros2 security create_enclave` leaves it, with dummy files."""
    for node in nodes:
        d = security.enclave_dir(root, node)
        d.mkdir(parents=True)
        for f in security.REQUIRED_FILES:
            (d / f).write_text("dummy\n")
    return root


# --- the gate (no ROS) ----------------------------------------------------------------------------------------

def test_a_ring_whose_message_was_taken_already_does_not_wait():
    """The realtime plant at 1 kHz: a burst of ticks queues several contributions; the first ring takes them all and
    the later rings must not wait 2 ms each for a message that is gone (they did: ticks released 1.4 s late)."""
    queue, waits = [], []
    bell = Bell(lambda: queue.pop(0) if queue else None, lambda: waits.append(1))
    queue += [(b"m1", b"g"), (b"m2", b"g"), (b"m3", b"g")]  # three messages, then their three rings
    assert [m for m, _ in bell.ring()] == [b"m1", b"m2", b"m3"]
    assert list(bell.ring()) == [] and list(bell.ring()) == [] and not waits
    assert list(bell.ring()) == [] and waits == [1]  # a ring ahead of its copy waits for it, once
    queue.append((b"m4", b"g"))
    assert [m for m, _ in bell.drain()] == [b"m4"] and bell.ahead == 0  # the late copy, taken by the spin's drain
    queue.append((b"m5", b"g"))
    assert [m for m, _ in bell.ring()] == [b"m5"] and waits == [1]  # and the next ring is its own message's

def test_the_gate_accepts_the_expected_writer_and_names_the_others():
    g = Gate(("pd/effort", "feedforward/effort"), ("/pd_controller", "/feedforward_controller"))
    assert g.start(0, [(b"A" * 16, "/pd_controller")]) == []
    assert g.start(1, [(b"B" * 16, "/feedforward_controller"), (b"C" * 16, "/feedforward_controller")]) == [
        "/feedforward_controller (second instance)"]
    assert g.known(0, b"A" * 16) is None and g.known(0, b"B" * 16) == "" and g.known(1, b"C" * 16).endswith("instance)")
    assert g.line(1, "/feedforward_controller (second instance)") == \
        "a second feedforward_controller publishes on feedforward/effort"
    name = g.learn(0, b"X" * 16, None)
    assert name.startswith("unknown publisher ") and g.count(0, name, 0.5) and not g.count(0, name, 0.6)
    g.rename(0, b"X" * 16, "/intruder")
    assert g.summary() == {"pd/effort": {"/intruder": 2}} and g.first_summary() == {"pd/effort": {"/intruder": 0.5}}
    assert g.line(0, "/intruder") == "unexpected publisher /intruder on pd/effort"


# --- secure mode ----------------------------------------------------------------------------------------------
def test_the_shipped_policy_is_the_contract_each_node_publishes_only_its_own_topics():
    assert (ROOT / "config" / "security" / "policy.xml").read_text() == security.policy_xml()
    tree = ET.fromstring(security.policy_xml())
    assert tree.tag == "policy" and tree.get("version") == "0.2.0"
    published: dict[str, list[str]] = {}
    for enclave in tree.iter("enclave"):
        profile = next(enclave.iter("profile"))  # its node's (the live view's taps come second)
        node = profile.get("node")
        assert enclave.get("path") == f"/adaptive_pendulum/{node}" and profile.get("ns") == "/"
        allowed = {(t.get("publish") and "publish") or (t.get("subscribe") and "subscribe"): [x.text for x in t]
                   for t in profile.iter("topics")}
        published[node] = allowed.get("publish", [])
        if node in NODE_TOPICS:
            assert sorted(allowed["publish"]) == sorted(set(NODE_TOPICS[node][0]) | set(SHARED)), node
            assert set(NODE_TOPICS[node][1]) <= set(allowed["subscribe"]), node
    assert set(published) == set(security.SECURE_NODES)
    for topic in {t for ts in published.values() for t in ts} - set(SHARED):  # one writer per contract topic
        assert len([n for n, ts in published.items() if topic in ts]) == 1, topic
    recorder = next(e for e in tree.iter("enclave") if e.get("path").endswith(MCAP_RECORDER))
    calls = [x.text for t in recorder.iter("services") if t.get("request") for x in t]
    assert "pd_controller/get_parameters" in calls and not any("set_" in c for c in calls)  # it only reads


def _profiles(text: str) -> dict[tuple[str, str], dict[str, list[str]]]:
    """(enclave path, profile node) -> kind -> names, from a policy's text."""
    out = {}
    for enclave in ET.fromstring(text).iter("enclave"):
        for profile in enclave.iter("profile"):
            kinds = {}
            for group in list(profile):
                (kind,) = [k for k in ("publish", "subscribe", "reply", "request") if group.get(k) == "ALLOW"]
                kinds[kind] = [x.text for x in group]
            out[(enclave.get("path"), profile.get("node"))] = kinds
    return out


def test_every_node_rclpy_creates_has_its_implicit_endpoints_and_its_own_enclave():
    """#22: /rosout, /parameter_events, the parameter services, ~/get_type_description and the sim-time clock for
    every node (the plant too, which publishes the clock and reads it for use_sim_time); the probe and the bring-up's
    watcher in enclaves of their own; the live view's taps node in the live view's participant."""
    profiles = _profiles((ROOT / "config" / "security" / "policy.xml").read_text())
    assert {node for _, node in profiles} == set(security.SECURE_NODES) | {security.TAPS}
    assert {path for path, _ in profiles} == {f"/adaptive_pendulum/{n}" for n in security.SECURE_NODES}
    assert ("/adaptive_pendulum/live_view", security.TAPS) in profiles
    services = ["describe_parameters", "get_parameter_types", "get_parameters", "list_parameters", "set_parameters",
                "set_parameters_atomically", "get_type_description"]
    lifecycle = [f"~/{s}" for s in security.LIFECYCLE_SERVICES]  # a managed node's (#25), not a plain node's
    plain = {security.PROBE, security.TAPS, "run_bringup"}
    for (_, node), kinds in profiles.items():
        assert {"/rosout", "/parameter_events"} <= set(kinds["publish"]), node
        assert "clock" in kinds["subscribe"], node
        assert sorted(kinds["reply"]) == sorted([f"~/{s}" for s in services] + (lifecycle if node not in plain
                                                                                  else [])), node
        assert ("~/transition_event" in kinds["publish"]) == (node not in plain), node
        if node in NODE_TOPICS:  # and its own topics, nothing else; the reports (end_with_run, the feedforward's gains)
            assert set(kinds["publish"]) == set(NODE_TOPICS[node][0]) | set(SHARED), node
            assert "diagnostics" in kinds["subscribe"], node
    assert set(profiles[("/adaptive_pendulum/run_bringup", "run_bringup")]["subscribe"]) == {"diagnostics", "clock"}
    assert "request" not in profiles[("/adaptive_pendulum/security_probe", "security_probe")]
    ns = _profiles(security.policy_xml("/exp2"))  # another namespace: the same grants, relative to it
    assert ns.keys() == profiles.keys() and all(ns[k] == profiles[k] for k in ns)
    text = security.policy_xml("/exp2")
    assert 'ns="/exp2"' in text and 'ns="/"' not in text


def test_the_permissions_check_names_the_node_and_what_its_grant_lacks(tmp_path):
    """check_permissions reads the DDS permissions an enclave's permissions.xml holds (as sros2 writes them)."""
    ks = keystore(tmp_path / "ks", ["pd_controller"])
    d = security.enclave_dir(ks, "pd_controller")
    allowed = {"publish": [], "subscribe": []}
    for kind, topic in security.needs("pd_controller"):
        allowed[kind].append(topic)

    def write(pub: list[str], sub: list[str], domain: int = 7) -> None:
        rule = "".join(f"<{k}><topics>{''.join(f'<topic>{t}</topic>' for t in ts)}</topics></{k}>"
                       for k, ts in (("publish", pub), ("subscribe", sub)))
        (d / "permissions.xml").write_text(
            f'<dds><permissions><grant name="/adaptive_pendulum/pd_controller"><subject_name>CN=/adaptive_pendulum/'
            f'pd_controller</subject_name><allow_rule><domains><id>{domain}</id></domains>{rule}</allow_rule>'
            f'<default>DENY</default></grant></permissions></dds>')

    write(allowed["publish"], allowed["subscribe"])
    security.check_permissions(ks, ["pd_controller"], "/", 7)
    assert "rt/pd/effort" in allowed["publish"]
    assert "rq/pd_controller/get_type_descriptionRequest" in allowed["subscribe"]
    with pytest.raises(BadInput, match="allow nothing in domain 8 .*ROS_DOMAIN_ID=8"):
        security.check_permissions(ks, ["pd_controller"], "/", 8)
    with pytest.raises(BadInput, match="permissions of pd_controller .* publish rt/exp2/pd/effort .*policy "
                                       "--namespace /exp2"):
        security.check_permissions(ks, ["pd_controller"], "/exp2", 7)
    write([t for t in allowed["publish"] if "get_type_description" not in t], allowed["subscribe"])
    with pytest.raises(BadInput, match="publish rr/pd_controller/get_type_descriptionReply"):
        security.check_permissions(ks, ["pd_controller"], "/", 7)
    write(["rt/*", "rr/*"], ["rt/*", "rq/*"])  # DDS fnmatch patterns, as in sros2's default policy
    security.check_permissions(ks, ["pd_controller"], "/exp2", 7)
    with pytest.raises(BadInput, match="not an absolute ROS namespace"):
        security.check_permissions(ks, ["pd_controller"], "exp2", 7)


def test_run_secure_checks_the_keystore_and_refuses_on_the_wheels_before_any_node(tmp_path, ros_env):
    missing = subprocess.run([sys.executable, "-m", "adaptive_pendulum", "run", *FAST, "--secure",
                              str(tmp_path / "none"), "--out", str(tmp_path / "a")], env=ros_env, capture_output=True,
                             text=True, timeout=60)
    assert missing.returncode == 2 and "not a keystore" in missing.stderr and not (tmp_path / "a").exists()
    ks = keystore(tmp_path / "ks", GRAPH + (MCAP_RECORDER, RUN_BRINGUP, security.PROBE))
    t0 = time.monotonic()
    run = RunProcess(["run", *FAST, "--duration", "1", "--secure", str(ks), "--out", str(tmp_path / "b")], ros_env)
    rc = run.wait(60)
    lines = [x for x in run.err if x.strip()]
    assert rc == 2, run.text
    assert len(lines) == 1 and "doesn't have the security libraries" in lines[0], lines  # one line, no traceback
    assert time.monotonic() - t0 < 30 and not (tmp_path / "b").exists()
    (security.enclave_dir(ks, "pd_controller") / "permissions.p7s").unlink()
    with pytest.raises(BadInput, match="enclave /adaptive_pendulum/pd_controller lacks permissions.p7s"):
        security.check_keystore(ks, GRAPH)


def test_the_bring_up_would_pass_each_node_its_enclave_in_enforce_mode(tmp_path, monkeypatch):
    from adaptive_pendulum.app import bringup

    ks = keystore(tmp_path / "ks", GRAPH + (MCAP_RECORDER, RUN_BRINGUP, security.PROBE))
    # the middleware of a real Jazzy install
    monkeypatch.setattr(security, "probe", lambda keystore, env=None, namespace=None: None)
    started = []
    monkeypatch.setattr(bringup.subprocess, "Popen", lambda cmd, **kw: started.append((cmd, kw["env"])) or object())
    b = bringup.Bringup(Scenario.load("paper_gas_compact", {"duration": 1.0}), tmp_path / "out", secure=ks)
    for name in GRAPH + (MCAP_RECORDER,):
        b.start(name, f"adaptive_pendulum.nodes.{name}", [])
    for (cmd, env), name in zip(started, GRAPH + (MCAP_RECORDER,)):
        assert cmd[cmd.index("--ros-args"):].count("--enclave") == 1, cmd
        assert cmd[cmd.index("--enclave") + 1] == f"/adaptive_pendulum/{name}"
        assert {k: env[k] for k in ("ROS_SECURITY_KEYSTORE", "ROS_SECURITY_ENABLE", "ROS_SECURITY_STRATEGY")} == {
            "ROS_SECURITY_KEYSTORE": str(ks.resolve()), "ROS_SECURITY_ENABLE": "true",
            "ROS_SECURITY_STRATEGY": "Enforce"}
    with pytest.raises(BadInput, match="--composed"):
        bringup.Bringup(Scenario.load("paper_gas_compact", {}), tmp_path / "o2", composed=True, secure=ks)


# --- intruders in another process -----------------------------------------------------------------------------
def test_an_intruder_on_pd_effort_stops_the_run_in_one_line_and_none_of_its_torque_is_summed(ros_env, tmp_path):
    out = tmp_path / "run"
    run = RunProcess(["run", *FAST, "--duration", "30", "--out", str(out)], ros_env)
    intr = None
    try:
        assert run.wait_for("progress t =", 90), run.text[-3000:]
        children = run.children()
        intr = intruder(ros_env)
        rc = run.wait(60)
    finally:
        if run.popen.poll() is None:
            run.popen.kill()
        sent = stop_intruder(intr) if intr else ""
    assert rc == 1, run.text[-3000:]
    assert "unexpected publisher /intruder on pd/effort" in run.text, run.text[-3000:]
    assert "Traceback" not in run.text
    assert not alive(children), "orphans"
    assert "intruder: sent" in sent  # the plant stops once the intruder's writer is matched, before or after its first
    m = json.loads((out / "metrics.json").read_text())
    assert m["stopped_early"] and "unexpected publisher /intruder on pd/effort" in m["stopped_early"]["reason"]
    assert m["events"]["intruders"]["messages"]["pd/effort"]["/intruder"] >= 1
    assert json.loads((out / "run_stats.json").read_text())["intruders"]["pd/effort"]["/intruder"] >= 1
    bag = Bag(out / "bag")
    assert bag.contents.complete
    final = final_report(out / "bag")
    assert final.values["state"] == status.FAILED and final.values["intruders"]["pd/effort"]["/intruder"] >= 1
    read = cdr.joint_state_reader()  # the torque the plant held over each sample (joint_states effort): no 1e6
    held = np.array([read(bytes(data))[3] for _, data in bag.topic("/joint_states", JOINT_STATE_TYPE).messages()][1:])
    assert held.shape[0] >= m["samples"] - 1 and np.max(np.abs(held)) < 1e3
    n = m["samples"]  # and every state up to the stop is the offline run's
    ref = Experiment.from_scenario(Scenario.load("paper_gas_compact", {"duration": 30.0, "dt": 0.001})).run()
    assert np.max(np.abs(load(out / "bag").state[:n] - ref.state[:n])) <= 1e-9


def test_ignored_intruder_is_counted_everywhere_and_the_run_equals_offline(ros_env, tmp_path, capsys):
    out = tmp_path / "run"  # the intruder is in the graph before sample 0, and sends all along
    run, rc, sent = run_beside_intruder([*FAST, "--duration", "2", "-p", "unexpected_publishers:=ignore", "--out",
                                         str(out)], ros_env)
    assert rc == 0, run.text[-3000:]
    assert "unexpected publisher /intruder on pd/effort" in run.text and "ignored" in run.text, run.text[-3000:]
    n_sent = int(sent.strip().splitlines()[-1].split()[-1])
    m = json.loads((out / "metrics.json").read_text())
    counted = m["events"]["intruders"]["messages"]["pd/effort"]["/intruder"]
    assert 0 < counted <= n_sent and m["stopped_early"] is None, (counted, n_sent)
    assert final_report(out / "bag").values["intruders"] == {"pd/effort": {"/intruder": counted}}
    reports = Bag(out / "bag", ["diagnostics"]).reports()
    assert any(r.level == status.WARN and "unexpected publisher /intruder" in r.message for r in reports)
    ref = Experiment.from_scenario(Scenario.load("paper_gas_compact", {"duration": 2.0, "dt": 0.001})).run()
    r = load(out / "bag")
    assert r.state.shape == ref.state.shape and np.max(np.abs(r.state - ref.state)) <= 1e-9
    assert np.max(np.abs(r.estimates - ref.estimates)) <= 1e-9
    from adaptive_pendulum.app import cli

    capsys.readouterr()
    assert cli.main(["analyze", str(out / "bag")]) == 0
    assert "event intruders" in capsys.readouterr().out


def test_a_second_pd_controller_stops_the_run_naming_it(ros_env, tmp_path):
    """Up before the run: the bring-up refuses to start beside it (#19); appearing mid-run: the plant stops."""
    out = tmp_path / "run"
    run, rc, _ = run_beside_intruder([*FAST, "--duration", "30", "--out", str(out)], ros_env,
                                     name="pd_controller")  # same node name and namespace as the graph's
    # the bring-up refuses when discovery has shown it the intruder within its claim wait (1 s); on a loaded machine
    # discovery may take longer, and then the plant refuses at sample 0: either way no sample runs, and it is named
    # (and in CI once, the plant's discovery showed it only at sample 760: then the plant stops there, naming it, as
    # for one that appears mid-run, below)
    if rc == 2:
        assert "graph nodes are already running in namespace /: /pd_controller" in run.text, run.text[-3000:]
        assert not (out / "bag").exists(), "no process of the refused run started"
    else:
        assert rc == 1, run.text[-3000:]
        assert "a second pd_controller publishes on pd/effort" in run.text, run.text[-3000:]
        if "run failed at sample 0" in run.text:
            assert "(in the graph at start)" in run.text, run.text[-3000:]
            states = Bag(out / "bag").topics.get("/joint_states")
            assert states is None or states.count == 0, states.count
        else:  # seen later: the run stopped at that sample, its messages refused, never summed
            assert "its messages are refused" in run.text, run.text[-3000:]
    out = tmp_path / "run2"
    run = RunProcess(["run", *FAST, "--duration", "30", "--out", str(out)], ros_env)
    intr = None
    try:
        assert run.wait_for("progress t =", 90), run.text[-3000:]
        intr = intruder(ros_env, name="pd_controller")
        rc = run.wait(60)
    finally:
        if run.popen.poll() is None:
            run.popen.kill()
        if intr:
            stop_intruder(intr)
    assert rc == 1, run.text[-3000:]
    assert "a second pd_controller publishes on pd/effort" in run.text, run.text[-3000:]
    stats = json.loads((out / "run_stats.json").read_text())
    assert "a second pd_controller publishes on pd/effort" in stats["stopped_early"]["reason"]
