"""Bags that end early (a stop, a killed node, a cut file) are analysed up to their last complete sample and say so:
never DIVERGED (that takes the plant's own report), never NaN, always valid JSON; the same for plot and compare."""

from __future__ import annotations

import json
import shutil

import pytest

from adaptive_pendulum.app import cli
from adaptive_pendulum.bag.reader import Bag
from adaptive_pendulum.bag.writer import BagWriter
from adaptive_pendulum.wire import status


def _strict_json(text: str):
    def no_nan(x):
        raise AssertionError(f"{x} in the JSON output")
    return json.loads(text, parse_constant=no_nan)


@pytest.fixture(scope="module")
def sim(tmp_path_factory):
    d = tmp_path_factory.mktemp("honest") / "sim"
    assert cli.main(["simulate", "--scenario", "paper_gas_neural", "--duration", "1.0", "--out", str(d)]) == 0
    return d


def _copy(src, dst, keep=lambda name, log, data: True, reports=True):
    """A bag rewritten message by message, keeping what `keep` says (as a stopped or killed graph would leave it)."""
    b = Bag(src)
    w = BagWriter(dst)
    for name, t in b.topics.items():
        if not reports and name.endswith("diagnostics"):
            continue
        cid = w.add_topic(name, t.type, b.offered_qos(name))
        for log, data in t.messages():
            if keep(name, log, data):
                w.write(cid, log, bytes(data))
    w.close()
    return dst


def _analyze(capsys, *args):
    capsys.readouterr()
    code = cli.main(["analyze", *map(str, args)])
    return code, capsys.readouterr().out


def test_a_topic_that_stops_early_ends_the_analysis_there(sim, tmp_path, capsys):
    cut = _copy(sim / "bag", tmp_path / "cut", keep=lambda name, log, data: name != "/pd/effort" or log <= 570_000_000)
    code, text = _analyze(capsys, cut)
    assert code == 0
    assert "ends at t = 0.570 s of 1.000 s: /pd/effort stops" in text and "DIVERGED" not in text
    code, raw = _analyze(capsys, cut, "--json")
    m = _strict_json(raw)
    assert m["diverged_at_s"] is None and m["samples"] == 5701
    assert m["stopped_early"]["at_s"] == 0.57 and "/pd/effort stops" in m["stopped_early"]["reason"]
    assert m["parameters"]["I1"]["rel_error"]["1.0"] is None and m["tracking_rms"]["0.0-1.0"] is None
    assert m["parameters"]["I1"]["final"] is not None and m["segments"][0]["end_s"] == 0.57
    assert cli.main(["plot", str(cut), "--out", str(tmp_path / "fig")]) == 0
    assert cli.main(["compare", str(cut), str(sim / "bag"), "--out", str(tmp_path / "cmp")]) == 0


@pytest.mark.parametrize("fraction", [0.7, 0.8, 0.9])
def test_a_cut_file_is_salvaged_up_to_its_last_complete_sample(sim, tmp_path, capsys, fraction):
    shutil.copytree(sim / "bag", tmp_path / "bag")
    f = next((tmp_path / "bag").glob("*.mcap"))
    data = f.read_bytes()
    f.write_bytes(data[:int(len(data) * fraction)])
    (tmp_path / "bag" / "metadata.yaml").unlink()  # a killed recorder writes none
    assert cli.main(["analyze", str(tmp_path / "bag")]) == 2  # truncated: refused without --salvage
    code, raw = _analyze(capsys, tmp_path / "bag", "--salvage", "--json")
    m = _strict_json(raw)
    assert code == 0 and m["diverged_at_s"] is None and 0 < m["samples"] < 10001
    assert m["stopped_early"]["at_s"] == round((m["samples"] - 1) * 1e-4, 9)
    code, text = _analyze(capsys, tmp_path / "bag", "--salvage")
    assert "ends at t =" in text and "salvaged a truncated bag" in text and "DIVERGED" not in text
    assert cli.main(["plot", str(tmp_path / "bag"), "--salvage", "--out", str(tmp_path / "fig")]) == 0


def test_diverged_only_where_the_plant_reported_it(tmp_path, capsys):
    scenario = tmp_path / "delta_1ms.yaml"
    scenario.write_text("/**:\n  ros__parameters:\n    dt: 0.001\n    duration: 2.0\n    learning_law: delta\n")
    assert cli.main(["simulate", "--scenario", str(scenario), "--out", str(tmp_path / "sim")]) == 1
    code, raw = _analyze(capsys, tmp_path / "sim" / "bag", "--json")
    m = _strict_json(raw)
    assert code == 1 and m["diverged_at_s"] is not None and m["stopped_early"] is None
    reports = [r for r in Bag(tmp_path / "sim" / "bag").reports() if r.kind == status.RUN]
    assert reports[-1].values["state"] == status.DIVERGED
    # the same data without the plant's report: it ends early, nothing more is known
    bare = _copy(tmp_path / "sim" / "bag", tmp_path / "bare", reports=False)
    code, raw = _analyze(capsys, bare, "--json")
    m2 = _strict_json(raw)
    assert code == 0 and m2["diverged_at_s"] is None and m2["samples"] == m["samples"]
    assert "stops" in m2["stopped_early"]["reason"]
