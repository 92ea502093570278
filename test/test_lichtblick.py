"""The live view in a real viewer: Lichtblick (built by scripts/build_lichtblick.sh) in headless Chromium, connected to
`run --live` and to `replay BAG --live`, with the shipped layout (layoutUrl=), at 1600x1000 and 1280x800. What a user
looks at: no alert, every panel with data and its own title, legends beside the curves with named series, the
estimates near their true values, the time following /clock, a gain set from the Parameters panel taking effect and a
refused one showing the node's reason. AP_VIEWER_SCREENSHOTS=DIR saves what the browser shows (doc/figures)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from foxglove_client import port_of
from graph_harness import Watcher
from lichtblick_harness import SIZES, Viewer, missing
from run_harness import RunProcess

pytestmark = [pytest.mark.timeout(1200), pytest.mark.skipif(missing() is not None, reason=str(missing()))]

ROOT = Path(__file__).resolve().parents[1]
LAYOUT = json.loads((ROOT / "config" / "foxglove_layout.json").read_text())
PANELS = LAYOUT["configById"]
PLOTS = [p for p in PANELS if p.startswith("Plot!")]
SCENARIO = ["--scenario", "paper_craig", "-p", "dt:=0.001"]  # Fig. 5's scenario, at 1 kHz
TRUE = {"I1": 1.33, "I2": 1.33, "b": 1.0, "k": 1.0}  # Table I; paper_craig starts 20-25 % off (0.8 / 1.0)


def _port(proc: RunProcess, timeout: float = 240.0) -> int:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if port := port_of(proc.text):
            return port
        time.sleep(0.1)
    raise AssertionError(f"no live view port:\n{proc.text[-3000:]}")


class _Clock:
    """The graph's /clock, heard by the test's own node."""

    def __init__(self, watcher: Watcher):
        from rosgraph_msgs.msg import Clock

        from adaptive_pendulum.nodes.qos import profile
        from adaptive_pendulum.wire import qos

        self.t = None
        watcher.node.create_subscription(Clock, "/clock", self._on, profile(qos.TAP))

    def _on(self, msg) -> None:
        self.t = msg.clock.sec + msg.clock.nanosec * 1e-9


def _number(text: str | None) -> float | None:
    try:
        return float(text)
    except (TypeError, ValueError):
        return None


def _has_data(v: Viewer, panel: str) -> bool:
    """Legend values where the panel shows them, and curve pixels of at least one series (the rest may lie under it:
    u = u_PD + u_FF)."""
    rows = v.legend(panel)
    if len(rows) != len(PANELS[panel]["paths"]):
        return False
    if PANELS[panel]["showPlotValuesInLegend"] and not all(_number(value) is not None for _, value, _ in rows):
        return False
    return max(v.curve_pixels(panel, [c for _, _, c in rows])) > 30


def _estimates(v: Viewer) -> dict[str, float]:
    return {label: _number(value) for label, value, _ in v.legend("Plot!estimates")}


def _looks_right(v: Viewer, name: str, clock: _Clock, report: str) -> None:
    """What every viewer of the layout shows, live or replayed (the window at SIZES[0], then each size); `report`: a
    run report the diagnostics panel shows."""
    v.wait("connected", lambda: v.driver.title.startswith(v.ws_url) and "adaptive_pendulum /live_view" in
           v.driver.title, 90)
    v.wait("every panel with data", lambda: all(_has_data(v, p) for p in PLOTS), 240, period=2.0)
    assert v.wait("the parameters and the reports", lambda: v.panel("Parameters!params").text.count("/") > 5 and
                  report in v.panel("DiagnosticSummary!diag").text, 60)
    assert v.alerts() == [], v.alerts()
    v.close_sidebar()
    for size in SIZES:
        v.resize(size)
        for panel, config in PANELS.items():
            if panel.startswith("DiagnosticSummary!"):  # its toolbar holds its filter instead of a title
                assert v.header(panel).startswith("OK"), v.header(panel)
            else:
                assert v.header(panel) == config["lichtblickPanelTitle"], (size, panel, v.header(panel))
        for panel in PLOTS:
            rows = v.legend(panel)
            assert [label for label, _, _ in rows] == [p["label"] for p in PANELS[panel]["paths"]], panel
            box = v.legend_box(panel)
            if PANELS[panel]["legendDisplay"] == "left":  # beside the curves, values not cut
                assert box["legend"][2] <= box["canvas"][0] + 4, (size, panel, box)
            else:
                assert box["legend"][3] <= box["canvas"][1] + 4, (size, panel, box)
            if PANELS[panel]["showPlotValuesInLegend"]:
                assert box["legendScroll"][0] <= box["legendScroll"][1] + 1, (size, panel, box)
            assert _has_data(v, panel), (size, panel)
        if (shots := os.environ.get("AP_VIEWER_SCREENSHOTS")) and size == SIZES[0]:
            assert v.screenshot(Path(shots) / f"lichtblick_{name}.png") < 400_000
    v.resize(SIZES[0])
    # the estimates near their true values (Table I), the true values shown as such
    est = v.wait("estimates", lambda: (e := _estimates(v)) and all(x is not None for x in e.values()) and e)
    for p, true in TRUE.items():
        assert est[f"{p} true"] == true and abs(est[p] - true) / true < 0.08, est
    # the time follows /clock: it moves on, and is the graph's simulated time
    t1 = v.wait("the time", v.app_time)
    time.sleep(3.0)
    t2, t_clock = v.app_time(), clock.t
    assert t2 > t1 and t_clock is not None and abs(t2 - t_clock) < 5.0, (t1, t2, t_clock)


def _set_and_refuse(v: Viewer, watcher: Watcher, accepted: tuple, refused: tuple, reason: str) -> None:
    """A set from the Parameters panel reaches the node through its service; a refused one leaves the value and
    shows the node's reason in the app's alerts."""
    node, name, value = accepted
    v.set_parameter(f"{node}.{name}", value)
    assert v.wait(f"{node} {name}", lambda: watcher.get_params(node, [name]) == {name: value}, 30)
    node, name, value = refused
    before = watcher.get_params(node, [name])
    v.set_parameter(f"{node}.{name}", value)
    alerts = v.wait("the refusal", lambda: [a for a in v.alerts() if reason in a], 30)
    assert f"refused {node}.{name}" in alerts[0], alerts
    assert watcher.get_params(node, [name]) == before
    v.close_sidebar()


def _stop(proc: RunProcess) -> None:
    if proc.popen.poll() is None:
        proc.popen.send_signal(signal.SIGINT)
    assert proc.wait(180) in (0, 130), proc.text[-3000:]


def test_lichtblick_shows_a_live_run_and_sets_its_gains(ros_env, tmp_path):
    run = RunProcess(["run", *SCENARIO, "--duration", "900", "--no-record", "--out", str(tmp_path / "run"),
                      "--live", "--live-port", "0"], ros_env)
    viewer = watcher = None
    try:
        port = _port(run)
        watcher = Watcher(ros_env, 1e-3, data="none")
        clock = _Clock(watcher)
        viewer = Viewer(f"ws://127.0.0.1:{port}")
        _looks_right(viewer, "run", clock, "/pendulum_plant: run")
        # learning on: the estimates move; Gamma = 0 from the panel: accepted, and the next estimates stay put
        first = _estimates(viewer)
        time.sleep(4.0)
        assert _estimates(viewer) != first
        direct = watcher.set_params("/pd_controller", {"kp": [-1.0, 1.0]})[0]
        assert not direct.successful and direct.reason
        _set_and_refuse(viewer, watcher, ("/feedforward_controller", "craig.gamma", [0.0, 0.0, 0.0, 0.0]),
                        ("/pd_controller", "kp", [-1.0, 1.0]), direct.reason)
        time.sleep(3.0)  # the set's sample is past, and its estimates are on the screen
        frozen = _estimates(viewer)
        t0 = viewer.app_time()
        time.sleep(4.0)
        assert viewer.app_time() > t0 and _estimates(viewer) == frozen
        assert viewer.parameter("/feedforward_controller.craig.gamma") == [0, 0, 0, 0]
        assert not [a for a in viewer.alerts() if "refused" not in a]
    finally:
        if viewer:
            viewer.close()
        if watcher:
            watcher.close()
        _stop(run)


def test_lichtblick_shows_a_replay(ros_env, tmp_path):
    """A replay has no controllers: the Parameters panel sets the live view's own max_hz."""
    sim = tmp_path / "sim"
    subprocess.run([sys.executable, "-m", "adaptive_pendulum", "simulate", *SCENARIO, "--duration", "150",
                    "--out", str(sim)], env=ros_env, check=True, capture_output=True)
    replay = RunProcess(["replay", str(sim / "bag"), "--rate", "1", "--live", "--live-port", "0"], ros_env)
    viewer = watcher = None
    try:
        port = _port(replay)
        watcher = Watcher(ros_env, 1e-3, data="none")
        clock = _Clock(watcher)
        viewer = Viewer(f"ws://127.0.0.1:{port}")
        # a simulate bag's reports are at its start (and its end): published before the viewer came, latched
        _looks_right(viewer, "replay", clock, "trajectory_generator: trajectory")
        _set_and_refuse(viewer, watcher, ("/live_view", "max_hz", 25.0), ("/live_view", "max_hz", 0.0),
                        "max_hz must be > 0")
        assert viewer.wait("data at 25 Hz", lambda: all(_has_data(viewer, p) for p in PLOTS), 60)
    finally:
        if viewer:
            viewer.close()
        if watcher:
            watcher.close()
        _stop(replay)
