"""Resources and bad input, tried from outside (#20.8): real commands (`python -m adaptive_pendulum ...`) on real
files and real full file systems (a 3 MB tmpfs; skipped where mount is not permitted).

- every bad scenario file or value is one line naming the problem, exit 2, no traceback (or runs: `1e6` is a
  number);
- a plan that cannot fit in memory is refused before it starts, naming the figure; analysing a run stopped early
  takes memory for the samples it recorded, not for its plan (peak RSS measured with wait4);
- a full disk during simulate, plot, the recorder and run: one line naming the path and what was kept, exit 2, no
  traceback, nothing half-written left looking whole (JSON and figures whole or absent, the bag without footer or
  metadata.yaml and read by --salvage).
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "config" / "paper_gas_compact.yaml"
HUGE_PLAN = ["-p", "duration:=1000000.0", "-p", "dt:=0.000001"]  # 1e12 samples, inside the documented ranges


def _env(base: dict | None = None) -> dict:
    env = dict(base or os.environ)
    env["PYTHONUNBUFFERED"] = "1"
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT)] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
    return env


@dataclass
class Result:
    code: int
    out: str
    err: str
    peak_mb: float  # the process's peak RSS (wait4)
    wall_s: float

    @property
    def text(self) -> str:
        return self.out + self.err


# The command runs as a grandchild forked by a small Python: a process exec'd straight from pytest inherits pytest's
# own peak RSS (Linux keeps the old image's high-water mark across exec), which grows over a suite to ~900 MB.
_MEASURE = ("import os, sys\npid = os.fork()\n"
            "if pid == 0:\n    os.execv(sys.executable, [sys.executable] + sys.argv[2:])\n"
            "_, st, ru = os.wait4(pid, 0)\nopen(sys.argv[1], 'w').write(str(ru.ru_maxrss))\n"
            "code = os.waitstatus_to_exitcode(st)\nsys.exit(code if code >= 0 else 128 - code)\n")


def cli(*args, env: dict | None = None, cwd=None, timeout: float = 300) -> Result:
    """`python -m adaptive_pendulum ARGS` as a user runs it; its exit code, output and peak RSS (its own wait4)."""
    logs = Path(cwd or ".").resolve()
    with open(logs / ".out.log", "w+") as fo, open(logs / ".err.log", "w+") as fe:
        t0 = time.monotonic()
        p = subprocess.Popen([sys.executable, "-c", _MEASURE, str(logs / ".peak"), "-m", "adaptive_pendulum",
                              *map(str, args)], env=_env(env), cwd=cwd, stdout=fo, stderr=fe, start_new_session=True)
        timer = threading.Timer(timeout, lambda: os.killpg(p.pid, signal.SIGKILL))
        timer.start()
        try:
            p.wait()
        finally:
            timer.cancel()
        peak = logs / ".peak"
        peak_kb = float(peak.read_text()) if peak.exists() else float("nan")
        peak.unlink(missing_ok=True)
        fo.seek(0)
        fe.seek(0)
        return Result(p.returncode, fo.read(), fe.read(), peak_kb / 1024, time.monotonic() - t0)


def one_line_error(r: Result, verb: str, *words: str) -> str:
    """Exit 2, no traceback, and the error is one line naming the problem (with `words`); returns it."""
    assert r.code == 2, r.text[-3000:]
    assert "Traceback" not in r.text, r.text[-3000:]
    errors = [line for line in r.err.splitlines() if line.startswith(f"adaptive-pendulum {verb}: error:")]
    assert len(errors) == 1, r.err[-3000:]
    for w in words:
        assert w in errors[0], errors[0]
    return errors[0]


@pytest.fixture
def small_disk(tmp_path):
    """A 3 MB tmpfs (a small, really full file system), unmounted at teardown."""
    mnt = tmp_path / "disk"
    mnt.mkdir()
    if shutil.which("mount") is None:
        pytest.skip("no mount command here: cannot make a small file system")
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=3m", "tmpfs", str(mnt)], capture_output=True, text=True)
    if r.returncode != 0:
        pytest.skip(f"mounting a 3 MB tmpfs is not permitted here: {(r.stderr or r.stdout).strip()}")
    yield mnt
    if subprocess.run(["umount", str(mnt)], capture_output=True).returncode != 0:
        subprocess.run(["umount", "-l", str(mnt)], capture_output=True)


def fill(disk: Path, leave: int) -> None:
    """Fill `disk` until `leave` bytes are free."""
    st = os.statvfs(disk)
    with open(disk / "filler", "wb") as f:
        f.write(b"\0" * max(0, st.f_bavail * st.f_frsize - leave))


def no_temporaries(root: Path) -> None:
    left = [str(p) for p in root.rglob("*") if p.name.endswith((".tmp", ".tmp.png")) or ".tmp" in p.suffixes]
    assert not left, left


def mcap_messages(bag: Path) -> int:
    """Messages the mcap library's own stream reader finds before the cut (independent of our reader)."""
    from mcap.records import Message
    from mcap.stream_reader import StreamReader

    seen = 0
    with open(next(bag.glob("*.mcap")), "rb") as f:
        try:
            for record in StreamReader(f, skip_magic=False).records:
                seen += isinstance(record, Message)
        except Exception:  # noqa: BLE001 - the cut (no footer) ends the stream
            pass
    return seen


def scenario_file(path: Path, body: str) -> Path:
    path.write_text("/**:\n  ros__parameters:\n" + body)
    return path


# --- scenario files and values -------------------------------------------------------------------------------

def _binary(p: Path) -> Path:
    p.write_bytes(bytes(range(256)) * 8)
    return p


def _latin1(p: Path) -> Path:
    p.write_bytes("/**:\n  ros__parameters:\n    learning_law: craig  # \u00e9t\u00e9\n".encode("latin-1"))
    return p


def _directory(p: Path) -> Path:
    p.mkdir()
    return p


def _big_list(p: Path) -> Path:
    with open(p, "w") as f:  # 60 MB: a list of numbers under a parameter (PyYAML: minutes and GBs)
        f.write("/**:\n  ros__parameters:\n    kp: [")
        f.write("1.0, " * 12_000_000)
        f.write("1.0]\n")
    return p


def _duplicate(p: Path) -> Path:
    return scenario_file(p, "    dt: 0.001\n    dt: 0.002\n")


def _nested_and_dotted(p: Path) -> Path:
    return scenario_file(p, "    trajectory:\n      types: [paper_pe]\n    trajectory.types: [non_pe]\n")


@pytest.mark.timeout(240)
@pytest.mark.parametrize("make, words", [
    (_binary, ["bad.yaml", "not a text file"]),
    (_latin1, ["bad.yaml", "not UTF-8 text", "0xe9"]),
    (_directory, ["bad.yaml", "is a directory"]),
    (_big_list, ["bad.yaml", "57.2 MiB", "at most 1 MiB", "refused before parsing"]),
    (_duplicate, ["bad.yaml line 4", "'dt' is given twice", "first at line 3"]),
    (_nested_and_dotted, ["trajectory.types is given twice"]),
], ids=["binary", "latin1", "directory", "60MB-list", "duplicate-key", "nested-and-dotted"])
def test_a_bad_scenario_file_is_one_line(tmp_path, make, words):
    make(tmp_path / "bad.yaml")
    r = cli("simulate", "--scenario", "bad.yaml", "--out", "out", cwd=tmp_path, timeout=200)
    one_line_error(r, "simulate", *words)
    assert not (tmp_path / "out").exists()
    assert r.peak_mb < 600, f"{r.peak_mb:.0f} MB to refuse a scenario file"  # the 60 MB list is never parsed
    assert r.wall_s < 150


@pytest.mark.timeout(300)
def test_exponents_are_numbers_as_users_type_them(tmp_path):
    """`1e6` and `1.0e9` are numbers (YAML 1.2 and rcl read them so; PyYAML's YAML 1.1 reads strings)."""
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    r = cli("simulate", "-p", "duration:=5e-1", "-p", "dt:=1e-3", "-p", "state_bound:=1.0e9", "--out", "run",
            cwd=tmp_path)
    assert r.code == 0, r.text[-3000:]
    m = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert (m["duration"], m["dt"], m["samples"]) == (0.5, 0.001, 501)
    ts = get_typestore(Stores.ROS2_JAZZY)
    stored = {}
    with Reader(tmp_path / "run" / "bag") as reader:
        for conn, _, raw in reader.messages(connections=[c for c in reader.connections
                                                         if c.topic == "/parameter_events"]):
            msg = ts.deserialize_cdr(raw, conn.msgtype)
            stored[msg.node] = {p.name: p.value for p in msg.new_parameters}
    assert stored["/pendulum_plant"]["state_bound"].double_value == 1e9
    # 1e6 s at the scenario's 0.1 ms is a number too: refused for its size, not its type
    r = cli("simulate", "-p", "duration:=1e6", "--out", "big", cwd=tmp_path)
    one_line_error(r, "simulate", "10000000001 samples", "needs about", "TiB")
    assert "must be a number" not in r.err


@pytest.mark.timeout(300)
def test_a_csv_with_a_byte_order_mark_and_no_header_is_read_as_data(tmp_path):
    """Excel's "CSV UTF-8" starts with a BOM: the first row is data, not a header (the run equals the plain file's)."""
    import numpy as np

    t = np.arange(0, 0.5 + 1e-9, 0.01)
    rows = "".join(f"{a:.2f},{0.3 * np.sin(4 * a):.9f},{0.2 * np.cos(3 * a):.9f}\n" for a in t)
    (tmp_path / "plain.csv").write_text(rows)
    (tmp_path / "bom.csv").write_bytes(b"\xef\xbb\xbf" + rows.encode())
    metrics = {}
    for name in ("plain", "bom"):
        scenario_file(tmp_path / f"{name}.yaml", "    dt: 0.001\n    duration: 0.5\n    trajectory:\n"
                      "      types: [samples]\n      starts: [0.0]\n"
                      f"      segment1:\n        file: {tmp_path / name}.csv\n")
        r = cli("simulate", "--scenario", f"{name}.yaml", "--no-bag", "--out", name, cwd=tmp_path)
        assert r.code == 0, r.text[-3000:]
        m = json.loads((tmp_path / name / "metrics.json").read_text())
        metrics[name] = {k: v for k, v in m.items() if k not in ("scenario", "trajectory")}
    assert metrics["bom"] == metrics["plain"]


# --- memory --------------------------------------------------------------------------------------------------

@pytest.mark.timeout(300)
@pytest.mark.parametrize("verb", ["simulate", "run"])
def test_a_plan_that_cannot_fit_in_memory_is_refused_before_it_starts(ros_env, tmp_path, verb):
    r = cli(verb, *HUGE_PLAN, "--out", "out", env=ros_env, cwd=tmp_path)
    one_line_error(r, verb, "1000000000001 samples", "needs about", "TiB", "available here", "samples fit")
    assert not (tmp_path / "out").exists()
    assert r.peak_mb < 600 and r.wall_s < 150


@pytest.mark.timeout(200)
def test_a_bag_too_large_to_read_is_refused_before_reading(tmp_path):
    """A 10 TiB .mcap (sparse: nothing is written) is refused with the memory reading it would take, not a
    MemoryError traceback."""
    bag = tmp_path / "bag"
    bag.mkdir()
    (bag / "bag_0.mcap").touch()
    try:
        os.truncate(bag / "bag_0.mcap", 10 << 40)
    except OSError as exc:
        pytest.skip(f"this file system refuses a sparse 10 TiB file: {exc.strerror}")
    for verb in ("analyze", "plot"):
        r = cli(verb, bag, cwd=tmp_path)
        one_line_error(r, verb, "bag_0.mcap (10.0 TiB)", "needs about", "TiB of memory", "available here")
        assert r.peak_mb < 600


def _stop_run_after(args: list[str], env: dict, cwd: Path, seconds: float) -> tuple[int, str]:
    from run_harness import RunProcess

    run = RunProcess(args, env, cwd=cwd)
    try:
        assert run.wait_for("progress t =", 150), run.text[-3000:]
        time.sleep(seconds)
        run.popen.send_signal(signal.SIGINT)
        return run.wait(90), run.text
    finally:
        if run.popen.poll() is None:
            run.popen.kill()


@pytest.mark.graph
@pytest.mark.timeout(400)
def test_analysis_of_a_long_plan_stopped_early_takes_memory_for_its_samples(ros_env, tmp_path):
    """Planned for 20 000 s (1e7 samples: at least 1.4 GB of arrays for the plan), stopped after a few seconds:
    analyze, plot and the run's own metrics take memory for the samples recorded."""
    code, text = _stop_run_after(["run", "-p", "duration:=20000.0", "-p", "dt:=0.002", "--out", "run"], ros_env,
                                 tmp_path, 3.0)
    assert code == 130, text[-3000:]
    assert "Traceback" not in text
    m = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert m["duration"] == 20000.0 and 0 < m["samples"] < 100_000 and m["stopped_early"]
    r = cli("analyze", tmp_path / "run" / "bag", cwd=tmp_path)
    assert r.code == 0, r.text[-3000:]
    assert "of 20000.000 s" in r.out
    assert r.peak_mb < 700, f"analyze of {m['samples']} samples: {r.peak_mb:.0f} MB peak RSS"


@pytest.mark.graph
@pytest.mark.slow
@pytest.mark.timeout(400)
def test_analyze_reads_a_bag_of_a_huge_plan_stopped_early(ros_env, tmp_path):
    """The 1e12-sample plan is refused by run and simulate; nodes started by hand do run it: its bag, stopped after
    a few seconds, analyses with memory for its samples, not a 7.3 TiB traceback."""
    import graph_harness as gh

    bag = tmp_path / "bag"
    huge = {"duration": 1000000.0, "dt": 0.000001}
    procs = {"mcap_recorder": gh.start_recorder(bag, SCENARIO, ros_env)}
    for name in gh.NODES:
        waits = {} if name == "trajectory_generator" else gh.RECORDER  # it has no wait_for_nodes
        procs[name] = gh.start_node(name, SCENARIO, ros_env, {**huge, **waits})
    try:
        deadline = time.monotonic() + 150
        while sum(f.stat().st_size for f in bag.glob("*.mcap")) < 300_000:
            assert time.monotonic() < deadline, "no data reached the bag"
            assert all(p.poll() is None for p in procs.values()), {n: p.poll() for n, p in procs.items()}
            time.sleep(0.2)
    finally:
        out = gh.stop(procs, timeout=30)
    assert (bag / "metadata.yaml").is_file(), out.get("mcap_recorder", "")[-2000:]
    r = cli("analyze", bag, cwd=tmp_path)
    assert r.code == 0, r.text[-3000:]
    assert "of 1000000.000 s" in r.out and "Traceback" not in r.text
    assert r.peak_mb < 700, f"{r.peak_mb:.0f} MB peak RSS"


# --- a full disk ---------------------------------------------------------------------------------------------

@pytest.mark.timeout(300)
def test_simulate_on_a_full_disk_keeps_metrics_and_a_salvageable_bag(small_disk, tmp_path):
    out = small_disk / "run"
    r = cli("simulate", "--duration", "2", "--out", out, cwd=tmp_path)
    line = one_line_error(r, "simulate", "No space left on device", str(out / "bag"), "--salvage",
                          f"kept {out / 'metrics.json'}")
    assert "chunk" in line
    assert json.loads((out / "metrics.json").read_text())["samples"] == 20001  # whole
    assert not (out / "bag" / "metadata.yaml").exists()
    no_temporaries(small_disk)
    assert mcap_messages(out / "bag") > 0
    one_line_error(cli("analyze", out / "bag", cwd=tmp_path), "analyze", "truncated", "--salvage")
    r = cli("analyze", "--salvage", out / "bag", cwd=tmp_path)
    assert r.code == 0, r.text[-3000:]
    assert "salvaged a truncated bag" in r.out


@pytest.mark.timeout(300)
def test_simulate_with_no_room_for_metrics_leaves_no_half_file(small_disk, tmp_path):
    out = small_disk / "run"
    out.mkdir()
    fill(small_disk, 0)
    r = cli("simulate", "--duration", "0.2", "--out", out, cwd=tmp_path)
    one_line_error(r, "simulate", f"cannot write {out / 'metrics.json'}", "No space left on device", "nothing kept")
    assert sorted(p.name for p in out.iterdir()) == []


@pytest.mark.timeout(300)
def test_plot_on_a_full_disk_keeps_whole_figures_only(small_disk, tmp_path):
    from matplotlib.image import imread

    assert cli("simulate", "--duration", "1", "--out", "sim", cwd=tmp_path).code == 0
    fill(small_disk, 100_000)  # room for one figure
    figs = small_disk / "figs"
    r = cli("plot", tmp_path / "sim" / "bag", "--out", figs, cwd=tmp_path)
    line = one_line_error(r, "plot", "cannot write", ".png", "No space left on device", "kept")
    kept = sorted(figs.glob("*.png"))
    assert kept and all(str(p) in line for p in kept)
    for p in kept:
        assert imread(p).size > 0  # each one whole
    no_temporaries(small_disk)


@pytest.mark.graph
@pytest.mark.timeout(300)
def test_recorder_on_a_full_disk_keeps_its_chunks_and_exits_2(ros_env, small_disk):
    from test_bag_recorder import _publisher, _recorder, _wait_ready

    from adaptive_pendulum.bag.reader import Bag

    bag = small_disk / "bag"
    rec = _recorder(ros_env, bag)
    _wait_ready(rec, bag)
    pub = _publisher(ros_env, 60000)
    try:
        out, err = rec.communicate(timeout=200)
    finally:
        pub.kill()
        pub.communicate()
    assert rec.returncode == 2, err[-3000:]
    assert "Traceback" not in out + err
    errors = [line for line in err.splitlines() if "ERROR" in line or "FATAL" in line]
    assert len(errors) == 1, err[-3000:]
    for w in ("cannot write the bag", str(bag), "No space left on device", "chunks", "--salvage"):
        assert w in errors[0], errors[0]
    assert not (bag / "metadata.yaml").exists()
    salvaged = Bag(bag, salvage=True)
    assert not salvaged.contents.complete and salvaged.topics["/joint_states"].count > 0
    assert mcap_messages(bag) >= sum(t.count for t in salvaged.topics.values())


@pytest.mark.graph
@pytest.mark.slow
@pytest.mark.timeout(400)
def test_run_on_a_full_disk_reports_what_it_kept_and_exits_2(ros_env, small_disk, tmp_path):
    from run_harness import RunProcess, alive

    out = small_disk / "run"
    run = RunProcess(["run", "--duration", "4", "--out", str(out), "-p", "learning_law:=craig"], _env(ros_env),
                     cwd=tmp_path)
    try:
        assert run.wait_for("No space left on device", 200), run.text[-3000:]
        children = run.children()
        code = run.wait(120)
    finally:
        if run.popen.poll() is None:
            run.popen.kill()
    r = Result(code, "".join(run.out), "".join(run.err), 0.0, 0.0)
    line = one_line_error(r, "run", "mcap_recorder", "No space left on device", str(out / "bag"), "--salvage",
                          str(out / "metrics.json"))
    assert not alive(children)
    assert "remap rule" not in r.text  # the bring-up's rclpy does not read its command line
    stats = json.loads((out / "run_stats.json").read_text())  # whole
    assert stats["processes"]["mcap_recorder"]["exit_code"] == 2 and not stats["completed"]
    m = json.loads((out / "metrics.json").read_text())
    assert 0 < m["samples"] < 40001 and m["stopped_early"], line
    no_temporaries(small_disk)
    r = cli("analyze", "--salvage", out / "bag", cwd=tmp_path)
    assert r.code == 0 and "salvaged a truncated bag" in r.out, r.text[-3000:]


@pytest.mark.graph
@pytest.mark.timeout(300)
def test_run_with_no_room_for_run_stats_leaves_no_half_file(ros_env, small_disk, tmp_path):
    out = small_disk / "run"
    out.mkdir()
    fill(small_disk, 0)
    r = cli("run", "--no-record", "--duration", "0.05", "-p", "dt:=0.001", "-p", "learning_law:=craig", "--out", out,
            env=ros_env, cwd=tmp_path)
    one_line_error(r, "run", f"cannot write {out / 'run_stats.json'}", "No space left on device", "kept nothing")
    assert sorted(p.name for p in out.iterdir()) == []
    assert "remap rule" not in r.text


@pytest.mark.graph
@pytest.mark.timeout(300)
def test_run_hands_rclpy_no_remap_rules_of_its_command_line(ros_env, tmp_path):
    """`-p learning_law:=craig` on run's command line is not an rcl remap rule (no deprecation warning)."""
    r = cli("run", "--no-record", "--duration", "0.05", "-p", "dt:=0.001", "-p", "learning_law:=craig", "-p",
            "integrator:=rk4", "--out", "run", env=ros_env, cwd=tmp_path)
    assert r.code == 0, r.text[-3000:]
    assert "remap rule" not in r.text and "deprecated" not in r.text, r.text[-3000:]
    json.loads((tmp_path / "run" / "run_stats.json").read_text())
