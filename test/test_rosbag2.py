"""The real rosbag2 (Jazzy 0.26, built from its sources by scripts/build_rosbag2.sh; doc/rosbag2.md) on our bags, and
our tools on its bags. Skipped, with the reason, when the build is absent (CI does not build it).

- `ros2 bag info` of a bag of `simulate`, `run`, `run --composed` and of a run with a live law switch lists the
  topics, types and counts our reader reads: of the bag directory (metadata.yaml) and of the .mcap file alone (the
  MCAP storage plugin's reading of its summary and rosbag2 metadata record);
- `ros2 bag play` of a run's bag into our recorder (a process, as `ros2 run` starts it) gives a bag that `analyze`
  reads with the same numbers;
- a bag that `ros2 bag record -s mcap` recorded from a running graph (beside our recorder) is read by `analyze`
  (the numbers of our recorder's bag), `plot` and `replay`, and our `replay` of it into our recorder gives our
  numbers again.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from adaptive_pendulum.app import cli
from adaptive_pendulum.bag.reader import Bag
from rosbag2_harness import Rosbag2, graph_qos, keep_all_overrides, recorded_qos
from run_harness import RunProcess

pytestmark = pytest.mark.timeout(300)

SCENARIO = "paper_gas_compact"
FAST = ["--scenario", SCENARIO, "-p", "dt:=0.001"]
DURATION = "1.0"
GRAPH_NODES = "trajectory_generator,pd_controller,feedforward_controller,pendulum_plant"
#: what rosbag2 must have subscribed to before our recorder (and so the plant's sample 0) starts
PER_SAMPLE = ("/joint_states", "/joint_accelerations", "/pd/effort", "/feedforward/effort", "/feedforward/estimates")
ETA = "delta.eta:=[0.004, 0.004, 0.004, 0.004, 0.004, 0.004, 0.004, 0.004]"  # stable at 1 ms (paper-notes #17)


@pytest.fixture(scope="module")
def rosbag2() -> Rosbag2:
    found, why = Rosbag2.find()
    if found is None:
        pytest.skip(why)
    return found


def _env() -> dict:
    """A node environment in a domain of this test run's own (conftest's cycle)."""
    from conftest import _domains, ROOT

    import os

    env = dict(os.environ)
    env.update(ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=str(next(_domains)), PYTHONUNBUFFERED="1",
               PYTHONPATH=str(ROOT))
    return env


def _run(args: list[str], env: dict, timeout: float = 120) -> RunProcess:
    run = RunProcess(args, env)
    try:
        rc = run.wait(timeout)
    finally:
        if run.popen.poll() is None:
            run.popen.kill()
    assert rc == 0, run.text[-3000:]
    return run


def _recorder(out: Path, env: dict) -> subprocess.Popen:
    """Our mcap_recorder as its own process (what `ros2 run adaptive_pendulum mcap_recorder` starts)."""
    return subprocess.Popen([sys.executable, "-m", "adaptive_pendulum.nodes.mcap_recorder", "--ros-args",
                             "-p", f"output:={out}", "-p", f"scenario:={SCENARIO}"], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def _lines(proc: subprocess.Popen, into: list[str]) -> None:
    import threading

    threading.Thread(target=lambda: [into.append(x) for x in proc.stdout], daemon=True).start()


def _wait_text(lines: list[str], words, timeout: float, proc: subprocess.Popen | None = None) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        text = "".join(lines)
        if all(w in text for w in words):
            return True
        if proc is not None and proc.poll() is not None:
            time.sleep(0.2)
            return all(w in "".join(lines) for w in words)
        time.sleep(0.05)
    return False


def _metrics(bag) -> dict:
    from adaptive_pendulum.bag.analysis import metrics_from_bag

    return metrics_from_bag(bag)


def _ours(bag) -> dict[str, tuple[str, int]]:
    """{topic: (type, count)} as our reader reads the bag."""
    b = Bag(bag)
    return {name: (t.type, t.count) for name, t in b.topics.items()}


def _reports(bag, but_run: str | None = "") -> list[tuple]:
    """The bag's reports as (node, kind, level, message, values), in order; without those of run id `but_run` (None:
    the reports of a node outside any run, as the copying recorder's own lifecycle reports)."""
    import json

    return [(r.node, r.kind, r.level, r.message, json.dumps(r.values, sort_keys=True)) for r in Bag(bag).reports()
            if but_run == "" or r.values.get("run") != but_run]


def _same_copy(copy, original) -> None:
    """A played copy holds every topic's messages of the original, and on /diagnostics the original's reports plus
    the copying recorder's own (its lifecycle transitions: it runs outside the original's run)."""
    got, want = _ours(copy), _ours(original)
    own = [r for r in _reports(copy) if r[0] == "mcap_recorder" and '"run"' not in r[4]]
    assert {r[1] for r in own} == {"lifecycle"}, own
    assert got.pop("/diagnostics")[1] == want.pop("/diagnostics")[1] + len(own)
    assert got == want
    assert sorted(_reports(copy, but_run=None)) == sorted(_reports(original))


# --- the bags ----------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def bags(tmp_path_factory, rosbag2) -> dict[str, Path]:
    """simulate, run and run --composed of 1 s at 1 ms."""
    root = tmp_path_factory.mktemp("rosbag2")
    assert cli.main(["simulate", *FAST, "--duration", DURATION, "--out", str(root / "simulate")]) == 0
    _run(["run", *FAST, "--duration", DURATION, "--out", str(root / "run")], _env())
    _run(["run", *FAST, "--duration", DURATION, "--composed", "--out", str(root / "composed")], _env())
    return {name: root / name / "bag" for name in ("simulate", "run", "composed")}


@pytest.fixture(scope="module")
def recorded(tmp_path_factory, rosbag2) -> dict:
    """A graph run with a live law switch (gas_compact -> delta, set through the parameter service from this process),
    recorded by `ros2 bag record -a -s mcap` and by our recorder side by side.

    rosbag2 subscribes to what it discovers: the graph's nodes start first (`run --nodes`: the graph without our
    recorder, which the graph then waits for), then `ros2 bag record`, and our recorder only once rosbag2 has
    subscribed to every per-sample topic, so no sample goes out before both recorders hear it."""
    from graph_harness import Watcher

    root = tmp_path_factory.mktemp("recorded")
    env = _env()
    domain = env["ROS_DOMAIN_ID"]
    ours, theirs = root / "ours", root / "rosbag2"
    run = RunProcess(["run", *FAST, "-p", ETA, "--duration", "3.0", "--nodes", GRAPH_NODES, "--out",
                      str(root / "run")], env)
    overrides = keep_all_overrides(root / "qos.yaml", graph_qos())
    record = rosbag2.popen(["record", "-a", "-s", "mcap", "-o", theirs, "--disable-keyboard-controls",
                            "--qos-profile-overrides-path", overrides,
                            "--polling-interval", "20", "--custom-data", f"scenario={SCENARIO}"], domain)
    rec_lines: list[str] = []
    _lines(record, rec_lines)
    recorder = None
    watcher = None
    try:
        subscribed = [f"Subscribed to topic '{t}'" for t in PER_SAMPLE + ("/desired", "/diagnostics", "/clock")]
        assert _wait_text(rec_lines, subscribed, 60, record), "".join(rec_lines)[-3000:] + run.text[-2000:]
        time.sleep(0.5)  # the writers match rosbag2's new readers
        recorder = _recorder(ours, env)
        watcher = Watcher(env, 1e-3, data="none")
        assert run.wait_for("progress t =", 90), run.text[-3000:]
        assert watcher.set_params("feedforward_controller", {"learning_law": "delta"})[0].successful
        assert watcher.wait_for(lambda: any(r.values.get("law") == "delta" for r in list(watcher.reports)), 30)
        assert run.wait(120) == 0, run.text[-3000:]
        out, _ = recorder.communicate(timeout=60)
        assert recorder.returncode == 0, out
        time.sleep(1.0)  # what is in flight reaches rosbag2 too
        record.send_signal(signal.SIGINT)
        record.wait(timeout=30)
        assert record.returncode == 0, "".join(rec_lines)[-3000:]
    finally:
        if watcher is not None:
            watcher.close()
        for p in (run.popen, record, recorder):
            if p is not None and p.poll() is None:
                p.kill()
    return {"ours": ours, "rosbag2": theirs, "root": root, "domain": domain, "record_log": "".join(rec_lines)}


# --- without the build: what rosbag2's recorder does differently, on a bag of our own -------------------------

def _rewrite(src: Bag, dst: Path, log=lambda i, t: t, skip=(), extra=()) -> Path:
    """`src` message by message into a new bag: log times through `log`, without the topics in `skip`, plus
    (topic, type, log time, data) messages `extra`."""
    from adaptive_pendulum.bag.writer import BagWriter

    w = BagWriter(dst, custom_data=dict(src.metadata["custom_data"]))
    for name, t in src.topics.items():
        if name not in skip:
            cid = w.add_topic(name, t.type, src.offered_qos(name))
            for i, (t_ns, data) in enumerate(t.messages()):
                w.write(cid, log(i, t_ns), bytes(data))
    for name, typ, t_ns, data in extra:
        w.write(w.add_topic(name, typ), t_ns, data)
    w.close()
    return dst


@pytest.fixture(scope="module")
def short_sim(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("short") / "sim"
    assert cli.main(["simulate", *FAST, "--duration", "0.3", "--out", str(d)]) == 0
    return d / "bag"


def test_log_times_of_receipt_analyse_to_the_same_numbers(short_sim, tmp_path):
    """`ros2 bag record` logs each message at its receive time (wall clock, or /clock with --use-sim-time), not at
    the sample time as our recorder does: the analysis takes every sample index from the messages themselves."""
    wall0 = 1_781_000_000_123_456_789
    got = _rewrite(Bag(short_sim), tmp_path / "received",
                   log=lambda i, t: wall0 + 3 * t + (7919 * i) % 100_000)  # late, slow and jittery
    assert _metrics(got) == _metrics(short_sim)


def test_the_declared_reports_stand_in_for_announcements_rosbag2_missed(short_sim, tmp_path):
    """A node announces its parameters on /parameter_events (volatile) as it starts, before `ros2 bag record` has
    matched it; its latched `declared` report on diagnostics still reaches the bag, and the analysis reads it."""
    from adaptive_pendulum.bag.analysis import load
    from adaptive_pendulum.bag import BagError
    from adaptive_pendulum.wire import status
    from adaptive_pendulum.wire import topics as T

    src = Bag(short_sim)
    declared = [status.Report(fqn.rsplit("/", 1)[-1], status.DECLARED, values=values)
                for fqn, values in src.initial_parameters().items()]
    missed = _rewrite(src, tmp_path / "missed", skip=("/parameter_events",))
    with pytest.raises(BagError, match="no parameters of pendulum_plant"):
        load(missed)
    got = _rewrite(src, tmp_path / "declared", skip=("/parameter_events",),
                   extra=[("/diagnostics", T.DIAGNOSTIC_TYPE, 0, status.encode(declared, 0))])
    assert _metrics(got) == _metrics(short_sim)


# --- ros2 bag info ------------------------------------------------------------------------------------------

def _check_info(rosbag2: Rosbag2, bag: Path) -> None:
    """`ros2 bag info` of the directory (metadata.yaml) and of the .mcap alone (the MCAP storage plugin's reading of
    its summary, statistics and rosbag2 metadata record) against our reader and `analyze --json`."""
    b = Bag(bag)
    ours = {name: (t.type, t.count) for name, t in b.topics.items()}
    m = _metrics(bag)
    assert ours["/joint_states"][1] == m["samples"] == round(m["duration"] / m["dt"]) + 1
    for path in (bag, b.file):
        info = rosbag2.info(path)
        assert {t: (x.type, x.count) for t, x in info.topics.items()} == ours, (path, info.text)
        assert info.messages == sum(n for _, n in ours.values()), info.text
        assert info.fields["Storage id"] == "mcap" and info.fields["ROS Distro"] == "jazzy", info.text
        assert info.fields["Duration"] == f"{b.metadata['duration']['nanoseconds'] * 1e-9:.9f}s", info.text


@pytest.mark.parametrize("which", ["simulate", "run", "composed"])
def test_info_lists_the_topics_types_and_counts_of_our_reader(rosbag2, bags, which):
    _check_info(rosbag2, bags[which])


def test_info_of_a_run_with_a_live_law_switch(rosbag2, recorded):
    _check_info(rosbag2, recorded["ours"])
    m = _metrics(recorded["ours"])
    assert [s["law"] for s in m["segments"]] == ["gas_compact", "delta"], m["segments"]


# --- ros2 bag play into our recorder -----------------------------------------------------------------------

def _play(rosbag2: Rosbag2, bag: Path, out: Path, args: list[str], env: dict,
          readers: dict[str, list[str]] | None = None, writers: dict[str, list[str]] | None = None) -> None:
    """Our recorder, then `ros2 bag play BAG ARGS --start-paused` with KEEP_ALL overrides (the reliable player is
    held back by its slowest reader), resumed once every reader (default: the recorder) has matched it; until the
    recorder closes the copy (after the played end-of-run report and every last sample).
    writers: {node: topics}, one player per node, named as that node (`-m __node:=NODE`) and playing its topics:
    a controller takes its inputs only from the node that writes them in the graph (nodes/inputs.py)."""
    rec = _recorder(out, env)
    lines: list[str] = []
    _lines(rec, lines)
    qos = recorded_qos(bag)
    overrides = keep_all_overrides(out.parent / f"{out.name}-qos.yaml", qos)
    groups = writers or {"rosbag2_player": [t for t in qos if "--topics" not in args or t in args]}
    domain = env["ROS_DOMAIN_ID"]
    common = ["play", bag, "--disable-keyboard-controls", "--start-paused", "--qos-profile-overrides-path", overrides,
              "--wait-for-all-acked", "10000", *args]
    plays = [rosbag2.popen(common + (["--topics", *topics, "--remap", f"__node:={node}"] if writers else []), domain)
             for node, topics in groups.items()]
    try:
        rosbag2.resume_player({t: ["mcap_recorder"] + (readers or {}).get(t, []) for ts in groups.values() for t in ts},
                              domain, players=tuple(groups))
        for play in plays:
            text = play.communicate(timeout=120)[0]
            assert play.returncode == 0, text
        try:
            rec.wait(timeout=60)
        except subprocess.TimeoutExpired:  # a SIGINT makes it close the bag and say what it lacks
            rec.send_signal(signal.SIGINT)
            rec.wait(timeout=30)
            pytest.fail("our recorder did not end after the play: " + "".join(lines)[-3000:])
    finally:
        for p in (*plays, rec):
            if p.poll() is None:
                p.kill()
    assert rec.returncode == 0, "".join(lines)


def test_play_into_our_recorder_gives_the_same_analysis(rosbag2, bags, tmp_path):
    """With KEEP_ALL overrides every message arrives, also at --rate 20 (with the player's own KEEP_LAST 10 our
    recorder lost 292 of 1001 samples at --rate 5 on this machine: doc/rosbag2.md)."""
    copy = tmp_path / "copy"
    _play(rosbag2, bags["run"], copy, ["--rate", "20"], _env())
    _same_copy(copy, bags["run"])
    assert _metrics(copy) == _metrics(bags["run"])


def test_play_into_live_controllers_gives_the_same_run(rosbag2, bags, tmp_path):
    """A live graph's analysis of a played bag: the plant's side of a run (desired, joint_states, accelerations,
    /clock, reports, parameter events) played into live pd_controller and feedforward_controller processes, which
    recompute every contribution and estimate (the adaptive law, (44)) as the samples arrive, at --rate 1; our
    recorder takes both sides: the same numbers as the original run."""
    from graph_harness import start_node, stop

    from adaptive_pendulum.core.params.scenario import Scenario

    env = _env()
    scenario = Scenario.load(SCENARIO).path
    # end_with_run false: a controller ends at its plant's end-of-run report, which in a graph comes after its last
    # sample (lockstep); a player only keeps the original's timing, so a controller still behind on the last samples
    # (a busy machine) would end before them. (With end_with_run true it passed here too, once.)
    params = {"dt": 0.001, "duration": float(DURATION), "end_with_run": False}
    nodes = {name: start_node(name, scenario, env, params) for name in ("pd_controller", "feedforward_controller")}
    copy = tmp_path / "copy"
    writers = {"trajectory_generator": ["/desired"], "pendulum_plant": ["/joint_states", "/joint_accelerations",
                                                                        "/clock", "/diagnostics", "/parameter_events"]}
    try:
        _play(rosbag2, bags["run"], copy, ["--rate", "1"], env,
              readers={"/desired": ["pd_controller", "feedforward_controller"],
                       "/joint_states": ["pd_controller", "feedforward_controller"],
                       "/joint_accelerations": ["feedforward_controller"]}, writers=writers)
    finally:
        out = stop(nodes)
        print({name: text[-3000:] for name, text in out.items()})  # shown when the test fails
    original, again = Bag(bags["run"]), Bag(copy)
    for topic in ("/pd/effort", "/feedforward/effort", "/feedforward/estimates"):  # recomputed, byte for byte
        assert [bytes(m) for _, m in again.topics[topic].messages()] == \
            [bytes(m) for _, m in original.topics[topic].messages()], (topic, out)
    assert _metrics(copy) == _metrics(bags["run"])


# --- ros2 bag record: our tools on its bag ------------------------------------------------------------------

def test_a_rosbag2_recorded_bag_analyses_to_our_recorders_numbers(rosbag2, recorded):
    """Every sample in both bags, the same metrics (the switch's segments among them); rosbag2 stored the same type
    hashes and offered QoS as our recorder (it lists the publishers it saw when it subscribed, ours all)."""
    theirs, ours = Bag(recorded["rosbag2"]), Bag(recorded["ours"])
    assert rosbag2.info(recorded["rosbag2"]).topics["/joint_states"].count == ours.topics["/joint_states"].count
    m = _metrics(recorded["rosbag2"])
    assert m == _metrics(recorded["ours"])
    assert [s["law"] for s in m["segments"]] == ["gas_compact", "delta"]
    meta = {b: {e["topic_metadata"]["name"]: e["topic_metadata"] for e in b.metadata["topics_with_message_count"]}
            for b in (theirs, ours)}
    for name, ts in meta[ours].items():
        assert meta[theirs][name]["type_description_hash"] == ts["type_description_hash"], name
        assert all(q in ts["offered_qos_profiles"] for q in meta[theirs][name]["offered_qos_profiles"]), name


def test_plot_and_analyze_read_a_rosbag2_recorded_bag(recorded, tmp_path, capsys):
    assert cli.main(["analyze", str(recorded["rosbag2"])]) == 0
    text = capsys.readouterr().out
    assert "gas_compact -> delta" in text
    assert cli.main(["plot", str(recorded["rosbag2"]), "--out", str(tmp_path / "fig")]) == 0
    figs = sorted(p.name for p in (tmp_path / "fig").iterdir())
    assert figs and all(n.endswith(".png") for n in figs)


def test_our_replay_of_a_rosbag2_recorded_bag_gives_our_numbers(recorded, tmp_path):
    env = _env()
    copy = tmp_path / "copy"
    rec = _recorder(copy, env)
    lines: list[str] = []
    _lines(rec, lines)
    try:
        assert _wait_text(lines, ["recording"], 30, rec), "".join(lines)
        play = subprocess.run([sys.executable, "-m", "adaptive_pendulum.app.cli", "replay", str(recorded["rosbag2"]),
                               "--rate", "0", "--wait-for-subscribers", "1"], env=env, capture_output=True,
                              text=True, timeout=120)
        assert play.returncode == 0, play.stdout + play.stderr
        try:
            rec.wait(timeout=60)
        except subprocess.TimeoutExpired:
            raise AssertionError("the recorder did not end with the replayed run within 60 s: "
                                 + "".join(lines)[-3000:] + play.stdout[-1500:] + play.stderr[-1500:]) from None
    finally:
        if rec.poll() is None:
            rec.kill()
    assert rec.returncode == 0, "".join(lines)
    assert _metrics(copy) == _metrics(recorded["ours"])
