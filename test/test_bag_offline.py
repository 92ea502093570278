"""Offline runs as bags (no ROS): the rosbag2 format, independent readers, analysis == simulate, figures, bad input."""

from __future__ import annotations

import collections
import json
import shutil

import numpy as np
import pytest
import yaml

from adaptive_pendulum.app import cli
from adaptive_pendulum.wire import topics as T
from adaptive_pendulum.bag import BagError
from adaptive_pendulum.bag.analysis import metrics_from_bag
from adaptive_pendulum.bag.reader import Bag

LAWS = ("paper_craig", "paper_gas_compact", "paper_gas_neural", "paper_delta")


@pytest.fixture(scope="module")
def sims(tmp_path_factory):
    """simulate (which also writes DIR/bag) for each law and Fig. 8's scenario, 0.25 s."""
    root = tmp_path_factory.mktemp("sims")
    out = {}
    for sc in LAWS + ("paper_non_pe",):
        d = root / sc
        assert cli.main(["simulate", "--scenario", sc, "--duration", "0.25", "--out", str(d)]) == 0
        out[sc] = d
    return out


@pytest.mark.parametrize("scenario", LAWS + ("paper_non_pe",))
def test_analysis_of_the_bag_equals_simulate(sims, scenario):
    d = sims[scenario]
    assert metrics_from_bag(d / "bag") == json.loads((d / "metrics.json").read_text())


def test_analyze_cli_prints_the_table_and_json(sims, capsys):
    d = sims["paper_gas_compact"]
    assert cli.main(["analyze", str(d / "bag"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == json.loads((d / "metrics.json").read_text())
    assert cli.main(["analyze", str(d / "bag")]) == 0
    out = capsys.readouterr().out
    assert "law gas_compact" in out and "I1" in out and "/pendulum_plant" in out


def test_bag_has_the_graph_topics_layouts_and_counts(sims):
    d = sims["paper_gas_neural"]
    n = 2501
    bag = Bag(d / "bag")
    want = {"/" + k: v for k, v in T.TYPES.items() if k != T.PROGRESS} | {"/parameter_events": T.PARAMETER_EVENT_TYPE}
    assert sorted(want) == sorted("/" + t.lstrip("/") for t in T.recorded())  # what the graph's recorder records
    assert bag.types == want
    counts = {k: t.count for k, t in bag.topics.items()}
    from adaptive_pendulum.core.params.table import BY_NAME

    blocks = -(-n // BY_NAME["block_size"].default)  # ceil: the last block is shorter
    assert counts == {"/desired": blocks, "/joint_states": n, "/joint_accelerations": n, "/pd/effort": n,
                      "/feedforward/effort": n, "/feedforward/estimates": n, "/clock": 251, "/parameter_events": 4,
                      "/diagnostics": 4,  # the trajectory, the pd and feedforward configurations, the end of the run
                      # the monitors: one row per full 0.1 s block (10 Hz), V every 100 samples (100 Hz) from k = 0
                      "/feedforward/excitation": 2, "/feedforward/lyapunov": 26}
    params = bag.parameters()
    assert params["/feedforward_controller"]["learning_law"] == "gas_neural"
    assert (params["/pendulum_plant"]["dt"] == 1e-4
            and params["/trajectory_generator"]["trajectory.types"] == ["paper_pe"])
    assert params["/feedforward_controller"]["gas_neural.gamma"] == [1.0, 5.0, 100.0, 50.0, 1.0, 5.0, 50.0, 100.0]


def test_rosbags_reads_every_message_strictly(sims):
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    d = sims["paper_craig"]
    ts = get_typestore(Stores.ROS2_JAZZY)
    counts = collections.Counter()
    with Reader(d / "bag") as r:
        assert {c.topic: c.msgtype for c in r.connections} == Bag(d / "bag").types
        expected = {c.topic: c.msgcount for c in r.connections}
        for conn, t, raw in r.messages():
            msg = ts.deserialize_cdr(raw, conn.msgtype)
            counts[conn.topic] += 1
            if conn.topic == "/joint_states":
                assert t == msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
                assert list(msg.name) == list(T.JOINT_NAMES)
            if conn.topic == "/feedforward/estimates":
                assert msg.layout.dim[0].label == "t,I1,I2,b,k" and round(msg.data[0] * 1e9) == t
    # Craig has no V of (20): its feedforward/lyapunov topic is there (the node publishes it) but empty
    assert expected["/feedforward/lyapunov"] == 0
    assert dict(counts) == {k: v for k, v in expected.items() if v}


def test_mcap_reader_and_rosbag2_records(sims):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    d = sims["paper_delta"]
    bag = d / "bag"
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9 and meta["storage_identifier"] == "mcap" and meta["ros_distro"] == "jazzy"
    assert meta["relative_file_paths"] == ["bag_0.mcap"] and meta["files"][0]["message_count"] == meta["message_count"]
    qos = meta["topics_with_message_count"][0]["topic_metadata"]["offered_qos_profiles"]
    assert isinstance(qos, list) and qos[0]["reliability"] == "reliable"
    with open(bag / "bag_0.mcap", "rb") as f:
        r = make_reader(f, decoder_factories=[DecoderFactory()])
        assert r.get_header().profile == "ros2"
        s = r.get_summary()
        assert s.statistics.message_count == meta["message_count"]
        schemas = {x.name: x for x in s.schemas.values()}
        js = schemas["sensor_msgs/msg/JointState"]
        assert js.encoding == "ros2msg" and b"\n" + b"=" * 80 + b"\nMSG: std_msgs/Header\n" in js.data
        for ch in s.channels.values():
            assert ch.message_encoding == "cdr"
            assert yaml.safe_load(ch.metadata["offered_qos_profiles"])[0]["history"] in ("keep_all", "keep_last")
            assert ch.metadata["topic_type_hash"].startswith("RIHS01_")
        rec = {m.name: m.metadata for m in r.iter_metadata()}
        assert yaml.safe_load(rec["rosbag2"]["serialized_metadata"]) == meta
        n = collections.Counter(ch.topic for _, ch, _, _ in r.iter_decoded_messages())
        assert sum(n.values()) == meta["message_count"]


def test_plot_and_compare_write_the_figures(sims, tmp_path, capsys):
    from PIL import Image

    assert cli.main(["plot", str(sims["paper_non_pe"] / "bag"), "--out", str(tmp_path / "np")]) == 0
    assert cli.main(["plot", str(sims["paper_craig"] / "bag"), "--out", str(tmp_path / "c")]) == 0
    assert cli.main(["compare"] + [str(sims[s] / "bag") for s in LAWS] + ["--out", str(tmp_path / "cmp")]) == 0
    files = ["np/inertia_error.png", "np/parameter_errors.png", "np/fig8.png", "c/inertia_error.png",
             "c/parameter_errors.png", "cmp/compare_inertia_error.png", "cmp/compare_parameter_errors.png"]
    for f in files:
        with Image.open(tmp_path / f) as im:
            assert im.size[0] > 600 and im.size[1] > 300
    assert not (tmp_path / "c" / "fig8.png").exists()  # Fig. 8's panels only for the non-PE run


def test_bag_without_metadata_yaml_is_read_from_the_mcap(sims, tmp_path):
    d = sims["paper_gas_compact"]
    shutil.copytree(d / "bag", tmp_path / "bag")
    (tmp_path / "bag" / "metadata.yaml").unlink()
    assert metrics_from_bag(tmp_path / "bag") == json.loads((d / "metrics.json").read_text())
    assert metrics_from_bag(tmp_path / "bag" / "bag_0.mcap")["law"] == "gas_compact"


def _error(capsys, argv) -> str:
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    return err


def test_bad_inputs_give_one_line_errors(sims, tmp_path, capsys):
    good = sims["paper_gas_compact"] / "bag"
    assert "does not exist" in _error(capsys, ["analyze", str(tmp_path / "nope")])
    (tmp_path / "empty").mkdir()
    assert "is not a bag" in _error(capsys, ["analyze", str(tmp_path / "empty")])
    (tmp_path / "notes.txt").write_text("hello")
    assert "is not a bag" in _error(capsys, ["analyze", str(tmp_path / "notes.txt")])
    (tmp_path / "junk.mcap").write_bytes(b"not an mcap at all")
    assert "not an MCAP file" in _error(capsys, ["analyze", str(tmp_path / "junk.mcap")])
    # a truncated .mcap (a killed writer): named, and --salvage reads the complete chunks
    cut = tmp_path / "cut"
    shutil.copytree(good, cut)
    data = (cut / "bag_0.mcap").read_bytes()
    (cut / "bag_0.mcap").write_bytes(data[: len(data) * 2 // 3])
    err = _error(capsys, ["analyze", str(cut)])
    assert "truncated" in err and "adaptive-pendulum analyze: error:" in err
    salvaged = Bag(cut, salvage=True)  # an offline bag is written topic by topic
    assert not salvaged.contents.complete and salvaged.contents.chunks_read >= 1
    assert 0 < salvaged.topics["/joint_states"].count <= 2501 and salvaged.parameters()["/pendulum_plant"]["dt"] == 1e-4
    if salvaged.topics["/feedforward/estimates"].count == 0:
        assert "no messages on /feedforward/estimates" in _error(capsys, ["analyze", str(cut), "--salvage"])
    # metadata.yaml that is not rosbag2's / names a missing file / disagrees with the .mcap
    bad = tmp_path / "badmeta"
    shutil.copytree(good, bad)
    (bad / "metadata.yaml").write_text("just: [a, list")
    assert "not rosbag2 metadata" in _error(capsys, ["analyze", str(bad)])
    meta = yaml.safe_load((good / "metadata.yaml").read_text())
    meta["rosbag2_bagfile_information"]["relative_file_paths"] = ["other_0.mcap"]
    (bad / "metadata.yaml").write_text(yaml.safe_dump(meta))
    assert "other_0.mcap, which is missing" in _error(capsys, ["analyze", str(bad)])
    meta = yaml.safe_load((good / "metadata.yaml").read_text())
    meta["rosbag2_bagfile_information"]["topics_with_message_count"][1]["message_count"] += 1
    (bad / "metadata.yaml").write_text(yaml.safe_dump(meta))
    assert "metadata.yaml says" in _error(capsys, ["analyze", str(bad)])
    # a bag without the topics the analysis needs, and one without the nodes' parameters
    from adaptive_pendulum.bag.writer import BagWriter
    from adaptive_pendulum.wire import cdr

    w = BagWriter(tmp_path / "clock_only")
    cid = w.add_topic("/clock", T.TYPES[T.CLOCK])
    w.write_many(cid, np.arange(10) * 100_000, cdr.clocks(np.arange(10) * 100_000))
    w.close()
    assert "no parameters of pendulum_plant" in _error(capsys, ["analyze", str(tmp_path / "clock_only")])
    src = Bag(good)
    w = BagWriter(tmp_path / "no_states")
    for name in ("/parameter_events", "/desired", "/clock"):
        t = src.topics[name]
        c = w.add_topic(name, t.type)
        for log, data in t.messages():
            w.write(c, log, bytes(data))
    w.close()
    err = _error(capsys, ["analyze", str(tmp_path / "no_states")])
    assert "no joint_states topic" in err
    assert "no joint_states topic" in _error(capsys, ["plot", str(tmp_path / "no_states")])


def test_lost_messages_are_reported_not_analysed(sims, tmp_path):
    src = Bag(sims["paper_gas_compact"] / "bag")
    from adaptive_pendulum.bag.writer import BagWriter

    w = BagWriter(tmp_path / "gap")
    for name, t in src.topics.items():
        c = w.add_topic(name, t.type)
        for i, (log, data) in enumerate(t.messages()):
            if not (name == "/joint_states" and i == 100):
                w.write(c, log, bytes(data))
    w.close()
    with pytest.raises(BagError, match="1 samples missing .* lost"):
        metrics_from_bag(tmp_path / "gap")


def test_writer_counts_and_times_span_written_and_open_chunks(tmp_path):
    from mcap.reader import make_reader

    from adaptive_pendulum.bag.mcap_io import McapWriter

    w = McapWriter(tmp_path / "x.mcap", chunk_size=4096)
    a = w.register_channel("/a", "cdr", 0, {})
    b = w.register_channel("/b", "cdr", 0, {})
    put_a, put_b = w.appender(a), w.appender(b)
    assert (w.message_count, w.start_time, w.end_time, w.last_time(a)) == (0, None, 0, None)
    for k in range(1000):
        put_a(5_000 + k, bytes(40), 7)
        if k % 3 == 0:
            put_b(10 * k, bytes(8))
    assert w.chunk_count > 5 and w.pending > 0  # some messages written, some still open
    assert w.counts == {a: 1000, b: 334}
    assert (w.message_count, w.start_time, w.end_time, w.last_time(a), w.last_time(b)) == (1334, 0, 9990, 5999, 9990)
    w.flush()
    assert w.last_time(a) == 5999 and w.pending == 0
    w.add(a, 1, b"z")
    w.finish()
    with open(tmp_path / "x.mcap", "rb") as f:
        r = make_reader(f)
        st = r.get_summary().statistics
        assert (st.message_count, st.message_start_time, st.message_end_time) == (1335, 0, 9990)
        assert st.channel_message_counts == {a: 1001, b: 334}
        got = collections.defaultdict(list)
        for _, ch, m in r.iter_messages(log_time_order=False):
            got[ch.topic].append(m.log_time)
    assert got["/a"] == [5_000 + k for k in range(1000)] + [1]
    assert got["/b"] == [10 * k for k in range(0, 1000, 3)]
