"""juggle export: a run log as MCAP, read back with the mcap library."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from juggle.cli.main import main
from juggle.foxglove.export import ExportError, export_log, merged_order
from juggle.foxglove.topics import TOPICS
from juggle.model.kinematics import Kinematics
from juggle.runtime.logfiles import load_run
from juggle.runtime.records import MODES
from tests.sim.session_logs import sim_session_log


@pytest.fixture(scope="module")
def exported(sim_log, tmp_path_factory):
    out = tmp_path_factory.mktemp("mcap") / "sim.mcap"
    return export_log(sim_log, out), load_run(sim_log)


def _read(path, topics=None, decode=False):
    """(topic, schema, channel, log_time, data or decoded) of every message, in file order."""
    with Path(path).open("rb") as f:
        r = make_reader(f, decoder_factories=[DecoderFactory()] if decode else [])
        if decode:
            return [(c.topic, s, c, m.log_time, d) for s, c, m, d in
                    r.iter_decoded_messages(topics=topics, log_time_order=False)]
        return [(c.topic, s, c, m.log_time, m.data) for s, c, m in
                r.iter_messages(topics=topics, log_time_order=False)]


def test_a_sim_log_has_every_topic_with_the_schemas_named(exported):
    result, _ = exported
    with result.path.open("rb") as f:
        summary = make_reader(f).get_summary()
    channels = {c.topic: c for c in summary.channels.values()}
    assert set(channels) == set(TOPICS)
    for topic, (schema_name, _) in TOPICS.items():
        ch = channels[topic]
        schema = summary.schemas[ch.schema_id]
        assert schema.name == schema_name
        if schema_name.startswith("foxglove."):
            assert (ch.message_encoding, schema.encoding) == ("protobuf", "protobuf")
        else:
            assert (ch.message_encoding, schema.encoding) == ("json", "jsonschema")
            props = json.loads(schema.data)["properties"]
            first = next(d for t, *_, d in _read(result.path, [topic]))
            assert set(json.loads(first)) == set(props)


def test_message_counts_follow_the_log(exported):
    result, run = exported
    ch = run.channels
    counts = result.counts
    expected = {"/arm/control": len(ch["control"]), "/arm/joints": len(ch["control"]),
                "/tf": len(ch["control"]), "/arm/applied": len(ch["joints"]),
                "/planner/solves": len(ch["decisions"]), "/balls/tracks": len(ch["tracks"]),
                "/balls/touchdowns": len(ch["tracks"]), "/tracking/balls": len(ch["tracks"]),
                "/balls/truth": len(ch["truth"]), "/mocap/markers": len(ch["frames"]),
                "/plan/scene": len(ch["plans"]), "/planner/plans": len(ch["plans"]),
                "/log": len(ch["events"]) + len(ch["throws"]),
                "/scene/arm": 1, "/scene/setting": 1}
    for topic, n in expected.items():
        assert counts[topic] == n > 0, topic
    # the tracking error: every control tick in track mode once a plan is in effect
    track = int(np.sum(ch["control"]["mode"] == MODES.index("track")))
    assert 0 < counts["/arm/tracking_error"] <= track
    with result.path.open("rb") as f:
        stats = make_reader(f).get_summary().statistics
    assert stats.message_count == sum(counts.values())


def test_time_stamps_are_the_run_clock_and_monotonic(exported):
    result, run = exported
    msgs = _read(result.path)
    times = np.array([t for _, _, _, t, _ in msgs], dtype=np.int64)
    assert np.all(np.diff(times) >= 0)
    control = [t for topic, _, _, t, _ in msgs if topic == "/arm/control"]
    np.testing.assert_array_equal(control, np.round(run.channels["control"]["t"] * 1e9))
    assert result.span[0] == pytest.approx(0.0, abs=0.01)
    assert result.span[1] == pytest.approx(float(run.channels["control"]["t"][-1]), abs=0.01)


def test_a_balls_exported_position_is_the_logged_one(exported):
    result, run = exported
    tracks = run.channels["tracks"]
    k = int(np.flatnonzero(tracks["n"] >= 2)[len(np.flatnonzero(tracks["n"] >= 2)) // 2])
    rec = tracks[k]
    t_ns = round(float(rec["t"]) * 1e9)
    scene = [d for topic, _, _, t, d in _read(result.path, ["/balls/tracks"], decode=True)
             if t == t_ns]
    assert len(scene) == 1
    spheres = scene[0].entities[0].spheres
    got = np.array([[s.pose.position.x, s.pose.position.y, s.pose.position.z]
                    for s in spheres])
    np.testing.assert_array_equal(got, rec["pos"][:int(rec["n"])])
    texts = [x.text for x in scene[0].entities[0].texts]
    assert [int(s.lstrip("*").split()[0]) for s in texts] == list(rec["id"][:int(rec["n"])])
    plot = next(json.loads(d) for topic, _, _, t, d in _read(result.path, ["/tracking/balls"])
                if t == t_ns)
    np.testing.assert_array_equal([b["pos"] for b in plot["balls"]], rec["pos"][:int(rec["n"])])


def test_the_funnel_frame_is_where_the_kinematics_puts_it(exported, robot):
    result, run = exported
    control = run.channels["control"]
    kin = Kinematics(robot)
    tf = _read(result.path, ["/tf"], decode=True)
    for k in (0, len(control) // 3, len(control) - 1):
        frames = {x.child_frame_id: x for x in tf[k][4].transforms}
        p = frames["wam/funnel"].translation
        np.testing.assert_allclose([p.x, p.y, p.z], kin.pose(control["q"][k]).position,
                                   atol=1e-9)


def test_the_tracking_error_is_small_against_the_plan_in_effect(exported):
    """The reference is the plan the controller had in effect: with the wrong plan the error
    would be of the order of the motion (tenths of a radian), with the right one the PD's."""
    result, _ = exported
    err = np.array([json.loads(d)["q_error"] for *_, d in
                    _read(result.path, ["/arm/tracking_error"])], dtype=float)
    assert np.nanmax(np.abs(err)) < 0.05


def test_merged_order_is_by_time_then_channel(exported):
    _, run = exported
    names, which, index = merged_order(run.channels)
    t = np.array([run.channels[names[c]]["t"][i] for c, i in zip(which, index, strict=True)])
    assert np.all(np.diff(t) >= 0)
    assert len(t) == sum(len(run.channels[n]) for n in names)


def test_export_refuses_what_it_cannot_write(sim_log, tmp_path):
    out = tmp_path / "a.mcap"
    out.write_bytes(b"x")
    with pytest.raises(ExportError, match="exists"):
        export_log(sim_log, out)
    with pytest.raises(ExportError, match=r"not a run log \(no channels\.json\)"):
        export_log(tmp_path, tmp_path / "b.mcap")
    bare = sim_session_log(tmp_path / "bare", throws=1, series=False)
    with pytest.raises(ExportError, match=r"logging\.series false"):
        export_log(bare, tmp_path / "c.mcap")


def test_juggle_export_writes_the_file_and_names_a_bad_directory(sim_log, tmp_path, capsys):
    out = tmp_path / "cli.mcap"
    assert main(["export", str(sim_log), "--out", str(out)]) == 0
    assert out.stat().st_size > 0 and "/arm/control" in capsys.readouterr().out
    assert main(["export", str(tmp_path / "missing")]) == 2
    assert "missing" in capsys.readouterr().err


def test_a_live_run_log_exports_with_its_supervisor_notes(live_run, tmp_path):
    run = load_run(live_run.run_dir)
    result = export_log(live_run.run_dir, tmp_path / "live.mcap")
    ch = run.channels
    assert result.counts["/arm/control"] == len(ch["control"]) > 0
    assert result.counts["/planner/solves"] == len(ch["decisions"]) > 0
    assert result.counts["/balls/tracks"] == len(ch["tracks"]) > 0
    assert result.counts["/log"] == len(ch["events"]) + len(ch["throws"]) + len(ch["notes"])
    assert len(ch["notes"]) > 0  # the supervisor's start and end at least
    msgs = _read(result.path)
    times = np.array([t for *_, t, _ in msgs], dtype=np.int64)
    assert np.all(np.diff(times) >= 0)
    logs = [d.message for topic, *_, d in _read(result.path, ["/log"], decode=True)]
    assert any(m.startswith("throw ") for m in logs) and any("track " in m for m in logs)
    tracks = ch["tracks"]
    k = int(np.flatnonzero(tracks["n"] >= 1)[-1])
    t_ns = round(float(tracks["t"][k]) * 1e9)
    scene = next(d for _, _, _, t, d in _read(result.path, ["/balls/tracks"], decode=True)
                 if t == t_ns)
    got = [[s.pose.position.x, s.pose.position.y, s.pose.position.z]
           for s in scene.entities[0].spheres]
    np.testing.assert_array_equal(got, tracks["pos"][k][:int(tracks["n"][k])])
