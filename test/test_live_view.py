"""live_view through the Foxglove WebSocket protocol, from another process as the Foxglove app and Lichtblick speak it
(subprotocol foxglove.sdk.v1, support/foxglove_client.py): the advertised channels and schemas, messages decoded equal
to the recorder's bag of the same run, the decimation rate and a live max_hz, parameter sets accepted and refused
with the node's reason, clients that stall or vanish and a stopped live view that never slow the graph, bad input."""

from __future__ import annotations

import json
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from adaptive_pendulum.core.model.pendulum import Pendulum
from adaptive_pendulum.core.model.trajectory import Schedule
from adaptive_pendulum.nodes.live_view import VIEWER_HOLD_S
from adaptive_pendulum.wire import topics as T
from foxglove_client import FoxgloveClient, port_of
from graph_harness import Watcher, start_node, stop
from run_harness import RunProcess

pytestmark = pytest.mark.timeout(240)

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "config" / "paper_gas_compact.yaml"
FAST = ["--scenario", "paper_gas_compact", "-p", "dt:=0.001"]
DATA_TOPICS = ["/" + t for t in T.PER_SAMPLE]


def _port(proc_text, timeout: float = 60.0) -> int:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        port = port_of(proc_text())
        if port:
            return port
        time.sleep(0.05)
    raise AssertionError(f"the live view did not say where it serves:\n{proc_text()[-3000:]}")


def _bag(path: Path) -> dict[str, dict[int, tuple[bytes, int]]]:
    """topic -> log time -> (raw CDR, publish time = the recorder's wall clock at receipt), with mcap's reader."""
    from mcap.reader import make_reader

    out: dict[str, dict[int, tuple[bytes, int]]] = {}
    with open(next(path.glob("*.mcap")), "rb") as f:
        for _, channel, m in make_reader(f).iter_messages():
            out.setdefault(channel.topic, {})[m.log_time] = (m.data, m.publish_time)
    return out


def _typestore_of(client: FoxgloveClient):
    """A rosbags typestore of the schemas the server advertised (nothing else: empty store)."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    ts = get_typestore(Stores.EMPTY)
    for c in client.channels.values():
        if c["schemaEncoding"] == "ros2msg":
            ts.register(get_types_from_msg(c["schema"], c["schemaName"]))
    return ts


def _fields(msg):
    """A deserialized rosbags message as plain nested Python values."""
    if hasattr(msg, "__dataclass_fields__"):
        return {k: _fields(getattr(msg, k)) for k in msg.__dataclass_fields__ if k != "__msgtype__"}
    if isinstance(msg, np.ndarray):
        return msg.tolist()
    if isinstance(msg, (list, tuple)):
        return [_fields(m) for m in msg]
    return msg


# -- a live run: what the client sees is the run's bag ---------------------------------------------------------------

def test_a_live_run_serves_every_topic_raw_with_its_schema_and_equal_to_the_bag(ros_env, tmp_path):
    from rosbags.typesys import Stores, get_typestore

    out = tmp_path / "run"
    run = RunProcess(["run", *FAST, "--duration", "10", "--out", str(out), "--live", "--live-port", "0"], ros_env)
    client = FoxgloveClient(_port(lambda: run.text))
    assert client.ws.subprotocol == "foxglove.sdk.v1"
    while run.popen.poll() is None:
        client.subscribe_new()
        time.sleep(0.2)
    assert run.wait(30) == 0, run.text[-3000:]
    client.close()
    info = client.info
    assert {"time", "parameters"} <= set(info["capabilities"]), info
    # every contract topic advertised with message encoding cdr and its ros2msg schema from the installed .msg files
    by_topic = {c["topic"]: c for c in client.channels.values()}
    share = Path(sys.prefix) / "share"
    for name, typ in T.TYPES.items():
        c = by_topic["/" + name]
        assert (c["encoding"], c["schemaEncoding"], c["schemaName"]) == ("cdr", "ros2msg", typ), c
        pkg, _, msg = typ.split("/")
        assert c["schema"].startswith((share / pkg / "msg" / f"{msg}.msg").read_text()), name
    assert "MSG: std_msgs/Header" in by_topic["/joint_states"]["schema"]
    bag = _bag(out / "bag")
    ours, jazzy = _typestore_of(client), get_typestore(Stores.ROS2_JAZZY)
    for topic in DATA_TOPICS + ["/clock"]:
        got = client.messages[topic]
        assert len(got) >= 5, (topic, len(got))
        typ = by_topic[topic]["schemaName"]
        for _, log, data in got:
            raw, _ = bag[topic][log]  # the same sample, at the same (simulated) log time
            assert data == raw, topic  # byte for byte
            assert _fields(ours.deserialize_cdr(data, typ)) == _fields(jazzy.deserialize_cdr(raw, typ))
    # /clock is the Foxglove time; each a /clock value of the run, in order
    assert len(client.times) >= 5 and client.times == sorted(client.times)
    assert set(client.times) <= set(bag["/clock"])
    # at most max_hz (50) per topic
    for topic in DATA_TOPICS:
        walls = [w for w, _, _ in client.messages[topic]]
        span = walls[-1] - walls[0]
        assert (len(walls) - 1) / span <= 50 * 1.1, (topic, len(walls), span)
    _check_derived(client, bag)


def _check_derived(client: FoxgloveClient, bag) -> None:
    """live_view/parameters and live_view/tracking against the bag: estimates and their true values (Table I),
    relative errors, and E = theta_d - theta from the bag's own desired blocks and joint_states."""
    from rosbags.typesys import Stores, get_typestore

    jazzy = get_typestore(Stores.ROS2_JAZZY)
    params = [json.loads(d) for _, _, d in client.messages["/live_view/parameters"]]
    tracking = [(log, json.loads(d)) for _, log, d in client.messages["/live_view/tracking"]]
    assert len(params) >= 5 and len(tracking) >= 5
    true = dict(zip(("I1", "I2", "b", "k"), Pendulum().compact()))
    est_by_time = {}
    for raw, _ in bag["/feedforward/estimates"].values():
        m = jazzy.deserialize_cdr(raw, T.MULTI_ARRAY_TYPE)
        est_by_time[round(m.data[0], 9)] = m.data[1:]
    for p in params:
        est = est_by_time[round(p["t"], 9)]
        assert p["true"] == pytest.approx(true) and p["physical"]["true"] == pytest.approx(true)
        for j, name in enumerate(("I1", "I2", "b", "k")):
            assert p["estimate"][name] == est[j]
            assert p["rel_error"][name] == pytest.approx((est[j] - true[name]) / true[name], rel=1e-12)
    desired = {}
    for raw, _ in bag["/desired"].values():
        m = jazzy.deserialize_cdr(raw, T.MULTI_ARRAY_TYPE)
        rows = m.data.reshape(m.layout.dim[0].size, m.layout.dim[1].size)
        desired.update({int(round(r[0] * 1000)): r[1:3] for r in rows})
    for log, e in tracking:
        state = jazzy.deserialize_cdr(bag["/joint_states"][log][0], T.JOINT_STATE_TYPE)
        k = int(round(e["t"] * 1000))
        assert [e["E1"], e["E2"]] == pytest.approx(list(desired[k] - state.position[:2]), abs=1e-12)
    assert Schedule().samples(0, 1, 1e-3)[0][:2] == pytest.approx(desired[0])


# -- decimation, live max_hz, through the Parameters capability: a replay as the source ------------------------------

def _rate(client: FoxgloveClient, topic: str, seconds: float) -> float:
    t0 = time.monotonic()
    time.sleep(seconds)
    with client.lock:
        n = sum(1 for w, _, _ in client.messages[topic] if w >= t0)
    return n / seconds


def test_replay_live_decimates_to_max_hz_and_max_hz_is_live(ros_env, tmp_path):
    sim = tmp_path / "sim"
    subprocess.run([sys.executable, "-m", "adaptive_pendulum", "simulate", *FAST, "--duration", "30",
                    "--out", str(sim)], env=ros_env, check=True, capture_output=True)
    replay = RunProcess(["replay", str(sim / "bag"), "--rate", "1", "--live", "--live-port", "0"], ros_env)
    watcher = Watcher(ros_env, 1e-3, data="none")
    try:
        client = FoxgloveClient(_port(lambda: replay.text))
        client.subscribe(["/joint_states", "/feedforward/estimates", "/pd/effort", "/live_view/parameters"])
        # the first messages of a new subscription come VIEWER_HOLD_S later (Lichtblick's rate count: live_view._due)
        assert client.wait_for(lambda: all(client.messages[t] for t in ("/joint_states", "/pd/effort")),
                               VIEWER_HOLD_S + 15), replay.text[-2000:]
        assert client.set_parameters({"/live_view.max_hz": 5}, "hz5") == {"/live_view.max_hz": 5.0}
        assert watcher.get_params("/live_view", ["max_hz"]) == {"max_hz": 5.0}  # set through the node's service
        time.sleep(1.0)
        for topic in ("/joint_states", "/feedforward/estimates"):
            assert 2.5 <= _rate(client, topic, 3.0) <= 5.5, topic
        assert client.set_parameters({"/live_view.max_hz": 2.0}, "hz2") == {"/live_view.max_hz": 2.0}
        time.sleep(1.0)
        assert 1.0 <= _rate(client, "/pd/effort", 4.0) <= 2.5
        # refused by the node itself, with its reason; max_hz stays
        assert client.set_parameters({"/live_view.max_hz": 0}, "hz0") == {"/live_view.max_hz": 2.0}
        assert client.wait_for(lambda: any("max_hz must be > 0" in s["message"] for s in client.statuses), 5)
        # the true values came with the bag's parameter events (the player waited for the live view to hear them)
        derived = [json.loads(d) for _, _, d in client.messages["/live_view/parameters"]]
        assert derived and all(p["true"] == pytest.approx({"I1": 1.33, "I2": 1.33, "b": 1.0, "k": 1.0})
                               for p in derived)
        # the replay's /clock is the Foxglove time
        assert client.wait_for(lambda: len(client.times) > 3, 5) and client.times == sorted(client.times)
        client.close()
    finally:
        watcher.close()
        replay.popen.send_signal(signal.SIGINT)
        assert replay.wait(20) in (0, 130), replay.text[-2000:]
    assert "live_view: forwarded" in replay.text


# -- parameters: a set from the Foxglove panel goes through the node's parameter service ----------------------------

def test_parameters_are_set_through_the_nodes_services_and_refusals_carry_the_nodes_reason(ros_env):
    procs = {n: start_node(n, SCENARIO, ros_env) for n in ("pd_controller", "feedforward_controller")}
    procs["live_view"] = subprocess.Popen([sys.executable, "-m", "adaptive_pendulum.nodes.live_view", "--ros-args",
                                           "-p", "port:=0"], env=ros_env, stdout=subprocess.PIPE,
                                          stderr=subprocess.STDOUT, text=True)
    first = procs["live_view"].stdout.readline()
    watcher = Watcher(ros_env, 1e-3, data="none")
    try:
        client = FoxgloveClient(port_of(first))
        names = ["/feedforward_controller.learning_law", "/feedforward_controller.gas_compact.gamma",
                 "/pd_controller.kp", "/live_view.max_hz"]
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline:
            values = client.get_parameters([], f"all{time.monotonic()}")
            if set(names) <= set(values):
                break
            time.sleep(0.3)
        assert values["/feedforward_controller.learning_law"] == "gas_compact"
        assert values["/pd_controller.kp"] == [25.0, 25.0] and values["/live_view.max_hz"] == 50.0
        assert not any(n.startswith("/pendulum_plant.") for n in values)  # the controllers and the view only
        # accepted: the node has the value (asked through its own service, as `ros2 param get`)
        got = client.set_parameters({"/feedforward_controller.gas_compact.gamma": [4, 4, 8, 40]}, "gamma")
        assert got == {"/feedforward_controller.gas_compact.gamma": [4.0, 4.0, 8.0, 40.0]}
        assert watcher.get_params("/feedforward_controller", ["gas_compact.gamma"]) == \
            {"gas_compact.gamma": [4.0, 4.0, 8.0, 40.0]}
        # refused: the value stays, the client gets the node's own reason (the same as `ros2 param set` gets)
        direct = watcher.set_params("/feedforward_controller", {"learning_law": "bogus"})[0]
        assert not direct.successful and "learning_law 'bogus' is not one of" in direct.reason
        got = client.set_parameters({"/feedforward_controller.learning_law": "bogus"}, "law")
        assert got == {"/feedforward_controller.learning_law": "gas_compact"}
        assert client.wait_for(lambda: any(direct.reason in s["message"] and s["level"] == 1
                                           for s in client.statuses), 5), client.statuses
        got = client.set_parameters({"/pd_controller.kp": [-1.0, 1.0]}, "kp")
        assert got == {"/pd_controller.kp": [25.0, 25.0]}
        assert client.wait_for(lambda: any("kp" in s["message"] and ">= 0" in s["message"]
                                           for s in client.statuses), 5), client.statuses
        assert watcher.get_params("/pd_controller", ["kp"]) == {"kp": [25.0, 25.0]}
        # a change made elsewhere (ros2 param set) reaches a client subscribed to that parameter
        client.send({"op": "subscribeParameterUpdates", "parameterNames": ["/pd_controller.kp"]})
        time.sleep(0.5)
        assert watcher.set_params("/pd_controller", {"kp": [30.0, 30.0]})[0].successful
        assert client.wait_for(lambda: any(p["name"] == "/pd_controller.kp" and p["value"] == [30.0, 30.0]
                                           for u in client.updates for p in u["parameters"]), 5), client.updates
        client.close()
    finally:
        watcher.close()
        outputs = stop(procs)
    view = outputs["live_view"]
    assert "a client's set of /feedforward_controller.learning_law was refused" in view
    assert "Traceback" not in view and "has no attribute" not in view, view


# -- a client that stalls or vanishes, a live view that stops: the graph does not slow down --------------------------

def test_stalled_and_vanished_clients_and_a_stopped_live_view_never_slow_the_graph(ros_env, tmp_path):
    out = tmp_path / "run"
    run = RunProcess(["run", *FAST, "--duration", "30", "--out", str(out), "--live", "--live-port", "0"], ros_env)
    port = _port(lambda: run.text)
    stalled, vanishing = FoxgloveClient(port), FoxgloveClient(port)
    # every data topic advertised (a count is not enough: the managed nodes' transition_event topics come first)
    data = {"/" + t for t in T.TYPES if t != T.PROGRESS}
    assert stalled.wait_for(lambda: data <= {c["topic"] for c in list(stalled.channels.values())}, 60), \
        sorted(c["topic"] for c in list(stalled.channels.values()))
    assert vanishing.wait_for(lambda: data <= {c["topic"] for c in list(vanishing.channels.values())}, 10)
    for c in (stalled, vanishing):
        c.subscribe_new()  # every channel, the derived ones too
    assert vanishing.wait_for(lambda: len(vanishing.messages["/joint_states"]) > 3, 45), run.text[-2000:]
    stalled.stall()  # reads nothing more; the connection stays open
    vanishing.close(abruptly=True)
    view = run.child("adaptive_pendulum.nodes.live_view")
    time.sleep(0.5)
    view.suspend()  # the live view itself stops (SIGSTOP): its taps stay matched (a RELIABLE one stops the run)
    stop_from = time.time_ns()
    time.sleep(7.0)
    stop_to = time.time_ns()
    view.resume()
    after = FoxgloveClient(port)  # it serves again
    after.subscribe(["/joint_states"])
    assert after.wait_for(lambda: len(after.messages["/joint_states"]) > 3, 20), run.text[-2000:]
    after.close()
    assert run.wait(120) == 0, run.text[-3000:]
    stalled.close()
    assert "waits for a reader" not in run.text, run.text[-3000:]
    stats = json.loads((out / "run_stats.json").read_text())
    assert stats["completed"] and not stats["held"], stats
    assert stats["processes"]["live_view"]["exit_code"] == 0
    # the plant kept its pace while the live view was stopped: the recorder's receipt times of joint_states
    states = sorted((pub, log) for log, (_, pub) in _bag(out / "bag")["/joint_states"].items())
    during = [log for pub, log in states if stop_from <= pub <= stop_to]
    assert during, "no sample was recorded while the live view was stopped"
    sim_during = (during[-1] - during[0]) * 1e-9
    overall = (states[-1][1] - states[0][1]) / (states[-1][0] - states[0][0])  # sim s per wall s over the run
    assert sim_during >= 0.5 * overall * (stop_to - stop_from) * 1e-9, (sim_during, overall)
    assert len(states) == 30001  # every sample in the bag


# -- bad input: one line, exit code 2 ---------------------------------------------------------------------------------

def test_a_port_in_use_and_a_max_hz_of_zero_are_one_line_and_exit_2(ros_env, tmp_path):
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        cli = subprocess.run([sys.executable, "-m", "adaptive_pendulum", "run", *FAST, "--duration", "1",
                              "--out", str(tmp_path / "r"), "--live", "--live-port", str(port)],
                             env=ros_env, capture_output=True, text=True, timeout=60)
        node = subprocess.run([sys.executable, "-m", "adaptive_pendulum.nodes.live_view", "--ros-args",
                               "-p", f"port:={port}"], env=ros_env, capture_output=True, text=True, timeout=60)
    assert not (tmp_path / "r").exists()  # refused before anything started
    hz = subprocess.run([sys.executable, "-m", "adaptive_pendulum.nodes.live_view", "--ros-args", "-p", "max_hz:=0.0"],
                        env=ros_env, capture_output=True, text=True, timeout=60)
    cli_hz = subprocess.run([sys.executable, "-m", "adaptive_pendulum", "replay", str(tmp_path / "none"),
                             "--live", "--live-max-hz", "0"], env=ros_env, capture_output=True, text=True, timeout=60)
    for proc, words in ((cli, f"--live-port {port}: address already in use"),
                        (node, f"cannot serve the live view on 127.0.0.1:{port}"), (hz, "max_hz must be > 0"),
                        (cli_hz, "--live-max-hz: max_hz must be > 0")):
        text = (proc.stdout + proc.stderr).strip()
        assert proc.returncode == 2, text
        assert len(text.splitlines()) == 1 and "error" in text and words in text, text


def test_clients_offering_only_the_old_subprotocol_are_refused_with_http_400(ros_env):
    import websocket

    view = subprocess.Popen([sys.executable, "-m", "adaptive_pendulum.nodes.live_view", "--ros-args", "-p", "port:=0"],
                            env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        port = port_of(view.stdout.readline())
        with pytest.raises(websocket.WebSocketBadStatusException) as err:
            FoxgloveClient(port, subprotocols=("foxglove.websocket.v1",), timeout=5)
        assert err.value.status_code == 400
        both = FoxgloveClient(port, subprotocols=("foxglove.websocket.v1", "foxglove.sdk.v1"))
        assert both.ws.subprotocol == "foxglove.sdk.v1" and both.wait_for(lambda: both.info is not None, 5)
        both.close()
    finally:
        view.send_signal(signal.SIGINT)
        assert view.wait(20) == 0


# -- the shipped layout ------------------------------------------------------------------------------------------------

def _leaves(node):
    return [node] if isinstance(node, str) else _leaves(node["first"]) + _leaves(node["second"])


def _walk(doc, fields: str):
    for f in fields.split("."):
        doc = doc[f]
    return doc


def test_the_foxglove_layout_plots_what_the_live_view_serves():
    from adaptive_pendulum.core.analysis.live_series import Monitor
    from adaptive_pendulum.core.model.pendulum import COMPACT_LABELS, WEIGHT_LABELS
    from adaptive_pendulum.wire.live import PARAMETERS_TOPIC, TRACKING_TOPIC

    layout = json.loads((ROOT / "config" / "foxglove_layout.json").read_text())
    panels = layout["configById"]
    assert sorted(_leaves(layout["layout"])) == sorted(panels)  # every panel placed, once
    derived = {f"/live_view/{PARAMETERS_TOPIC}", f"/live_view/{TRACKING_TOPIC}"}
    served = {"/" + t for t in T.TYPES} | derived
    announced = {"/feedforward/excitation"}  # published by default (excitation.rate 10 Hz) for every law
    m = Monitor(Pendulum(), Schedule(), 1e-3)
    params = m.parameters(("t",) + COMPACT_LABELS, [0.0, 1.0, 1.0, 0.8, 0.8])
    params["estimate"].update(m.parameters(("t",) + WEIGHT_LABELS, [0.0] + [1.0] * 8)["estimate"])
    docs = {f"/live_view/{PARAMETERS_TOPIC}": params, f"/live_view/{TRACKING_TOPIC}": m.tracking(0.0, [0.0, 0.0])}
    paths = [p["value"] for c in panels.values() for p in c.get("paths", [])]
    paths += [c[k] for c in panels.values() for k in ("topicPath", "topicToRender") if k in c]
    plotted = set()
    for path in paths:
        topic, _, fields = path.partition(".")
        assert topic in served | announced, path
        plotted.add(topic)
        if topic in derived:
            assert isinstance(_walk(docs[topic], fields), float), path
    assert {"/joint_states", "/pd/effort", "/feedforward/effort", "/diagnostics"} | derived | announced <= plotted
    kinds = {p.split("!")[0] for p in panels}
    assert {"Plot", "Parameters", "DiagnosticSummary"} <= kinds
    # what a viewer shows: each panel's own title in both apps' keys, named series, legends beside the curves
    titles = [c.get("foxglovePanelTitle") for c in panels.values()]
    assert all(titles) and len(set(titles)) == len(titles)
    assert all(c["lichtblickPanelTitle"] == c["foxglovePanelTitle"] for c in panels.values())
    for name, c in panels.items():
        labels = [p.get("label") for p in c.get("paths", [])]
        assert all(labels) and len(set(labels)) == len(labels), name
        assert not any("[" in label or label.startswith("/") for label in labels), name
        if name.startswith("Plot!"):  # beside or above the curves, never floating over them
            assert c["legendDisplay"] in ("left", "top"), name
    assert all(panels[p]["showPlotValuesInLegend"] for p in ("Plot!estimates", "Plot!relerrors"))
