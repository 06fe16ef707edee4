"""Run logs: written as records arrive, read back in one call, tolerant of files cut by a crash."""

import json

import numpy as np
import pytest
import yaml

from juggle.config import load_config
from juggle.runtime import codec
from juggle.runtime.logfiles import LogError, LogWriter, event_dicts, load_run, write_channels
from juggle.runtime.records import (
    CONTROL,
    EVENT,
    FRAME,
    LOGGED,
    NOTE,
    THROW,
    channel_specs,
    text,
)
from juggle.sim.truth import SUCCESS, ThrowRecord
from juggle.tracking import Phase
from juggle.tracking.ballistics import Touchdown
from juggle.tracking.events import FlightSummary, PhaseEvent

CFG = load_config()
SPECS = channel_specs(CFG)

TD = Touchdown(1.4, np.array([0.45, 0.05, 0.9]), np.array([0.2, 0.0, -4.5]),
               np.array([0.01, 0.015]), 0.004)
EVENTS = [
    PhaseEvent(0.02, 1, None, Phase.HELD_BY_HUMAN),
    PhaseEvent(0.6, 1, Phase.HELD_BY_HUMAN, Phase.FLIGHT_TO_ROBOT),
    PhaseEvent(1.4, 1, Phase.FLIGHT_TO_ROBOT, Phase.HELD_BY_ROBOT, None,
               FlightSummary(0.6, 1.4, np.array([1.3, 0.0, 1.0]), np.array([-1.0, 0.1, 4.4]),
                             2.1, TD, 80)),
    PhaseEvent(3.0, 1, Phase.FLIGHT_TO_HUMAN, Phase.FELL_TO_GROUND, "partner_missed",
               FlightSummary(1.9, 3.0, np.zeros(3), np.ones(3), 2.0, None, 99)),
]


def same(a, b):
    """Structured arrays equal field by field (NaN equals NaN; padding bytes do not count)."""
    assert a.dtype == b.dtype and len(a) == len(b)
    for name in a.dtype.names:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)


def stamp(recs, t0=0.0, dt=0.01):
    recs["seq"] = np.arange(1, len(recs) + 1)
    recs["t"] = t0 + dt * np.arange(len(recs))
    return recs


def frame_records(rng, n):
    recs = np.zeros(n, FRAME)
    for i in range(n):
        codec.encode_frame(recs[i:i + 1], 0.01 * i, rng.normal(size=(i % 4, 3)))
    return stamp(recs)


def event_records(events=EVENTS):
    recs = np.zeros(len(events), EVENT)
    for i, e in enumerate(events):
        codec.encode_event(recs[i:i + 1], e)
    return stamp(recs)


def throw_records():
    rs = [ThrowRecord(0, 0.6, 0, np.array([0.5, 0.0, 0.9]), 1.4, t_caught=1.41,
                      outcome=SUCCESS, t_end=2.7),
          ThrowRecord(1, 3.5, 1, np.array([0.5, 0.1, 0.9]), 4.3, collided=True,
                      outcome="missed_catch", t_end=4.6)]
    recs = np.zeros(len(rs), THROW)
    for i, r in enumerate(rs):
        codec.encode_throw(recs[i:i + 1], r)
    return stamp(recs)


def note_records(*notes):
    recs = np.zeros(len(notes), NOTE)
    for i, (kind, proc, msg) in enumerate(notes):
        recs[i]["kind"], recs[i]["process"] = text(kind, 16), text(proc, 16)
        recs[i]["message"] = text(msg)
    return stamp(recs)


def control_records(n):
    recs = np.zeros(n, CONTROL)
    recs["t_tick"] = 0.002 * np.arange(n)
    recs["tau"] = np.linspace(-1, 1, 4 * n).reshape(n, 4)
    recs["stage"] = b"run"
    return stamp(recs, dt=0.002)


@pytest.fixture
def run_dir(tmp_path, rng):
    """A finished run directory, as the supervisor and the logger leave it."""
    write_channels(tmp_path, SPECS, LOGGED)
    w = LogWriter(tmp_path, LOGGED)
    w.write("frames", frame_records(rng, 10))
    w.write("frames", frame_records(rng, 5)[:0])  # an empty drain writes nothing
    w.write("events", event_records())
    w.write("throws", throw_records())
    w.write("notes", note_records(("start", "supervisor", "run started"),
                                  ("fault", "planning", "heartbeat stalled 0.5 s")))
    w.write("control", control_records(20))
    w.close()
    (tmp_path / "config.yaml").write_text(yaml.safe_dump({"control": {"rate_hz": 500.0}}))
    (tmp_path / "processes.json").write_text(json.dumps([{"name": "sim", "pid": 1}]))
    (tmp_path / "summary.json").write_text(json.dumps({"robot": {"throws": 2}}))
    return tmp_path


def test_channels_json_describes_only_the_logged_channels(tmp_path):
    write_channels(tmp_path, SPECS, LOGGED)
    table = json.loads((tmp_path / "channels.json").read_text())
    assert sorted(table) == sorted(LOGGED)
    by_name = {s.name: s for s in SPECS}
    for name, entry in table.items():
        assert entry["itemsize"] == by_name[name].dtype.itemsize


def test_writer_counts_records_and_bytes(tmp_path, rng):
    w = LogWriter(tmp_path, ["frames", "events"])
    fr = frame_records(rng, 7)
    w.write("frames", fr)
    w.write("events", event_records())
    w.close()
    assert w.records == 7 + len(EVENTS)
    assert w.bytes == fr.nbytes + len(EVENTS) * EVENT.itemsize
    assert (tmp_path / "frames.bin").stat().st_size == fr.nbytes
    w.close()  # a second close is harmless


def test_short_writes_are_completed(tmp_path, rng, monkeypatch):
    """os.write may write less than asked (a signal, a nearly full disk): the rest follows."""
    import juggle.runtime.logfiles as lf

    real = lf.os.write
    monkeypatch.setattr(lf.os, "write", lambda fd, data: real(fd, bytes(data[:100])))
    write_channels(tmp_path, SPECS, LOGGED)
    w = LogWriter(tmp_path, LOGGED)
    fr = frame_records(rng, 4)
    w.write("frames", fr)
    w.write("events", event_records())
    w.close()
    monkeypatch.undo()
    run = load_run(tmp_path)
    assert run.truncated == []
    same(run.channels["frames"], fr)
    assert [e["kind"] for e in run.events] == ["phase"] * len(EVENTS)


def test_writer_appends_to_existing_files(tmp_path, rng):
    write_channels(tmp_path, SPECS, ["frames"])
    fr = frame_records(rng, 6)
    for part in (fr[:2], fr[2:]):
        w = LogWriter(tmp_path, ["frames"])
        w.write("frames", part)
        w.close()
    same(load_run(tmp_path).channels["frames"], fr)


def test_load_run_reads_everything_back(run_dir, rng):
    run = load_run(run_dir)
    assert run.path == run_dir and run.truncated == []
    assert run.config == {"control": {"rate_hz": 500.0}}
    assert run.processes == [{"name": "sim", "pid": 1}]
    assert run.summary == {"robot": {"throws": 2}}
    assert sorted(run.channels) == sorted(LOGGED)
    assert len(run.channels["frames"]) == 10
    assert run.channels["frames"].dtype == next(s.dtype for s in SPECS if s.name == "frames")
    same(run.channels["throws"], throw_records())
    same(run.channels["control"], control_records(20))
    for name in ("tracks", "plans", "decisions"):  # never written: empty, not missing
        assert len(run.channels[name]) == 0


def test_events_jsonl_lines(run_dir):
    run = load_run(run_dir)
    kinds = [e["kind"] for e in run.events]
    assert kinds == ["phase"] * 4 + ["throw"] * 2 + ["start", "fault"]
    born = run.events[0]
    assert born == {"kind": "phase", "t": 0.02, "track": 1, "old": None,
                    "new": "held_by_human", "cause": None}
    assert run.events[3]["cause"] == "partner_missed"
    throw = run.events[4]
    assert throw == {"kind": "throw", "t": 2.7, "index": 0, "t_throw": 0.6,
                     "outcome": SUCCESS, "caught": True, "collided": False}
    assert run.events[5]["outcome"] == "missed_catch" and run.events[5]["collided"]
    assert run.events[7] == {"kind": "fault", "t": 0.01, "process": "planning",
                             "message": "heartbeat stalled 0.5 s"}


def test_event_dicts_turn_nan_into_null():
    recs = throw_records()
    recs["t_end"][1] = np.nan
    assert event_dicts("throws", recs)[1]["t"] is None
    assert event_dicts("frames", recs[:0]) == []
    assert event_dicts("control", control_records(3)) == []  # not an event channel


def test_notes_by_kind(run_dir):
    run = load_run(run_dir)
    assert [n["kind"] for n in run.notes()] == ["start", "fault"]
    assert [n["process"] for n in run.notes("fault")] == ["planning"]
    assert run.notes("safe_stop") == []


def test_phase_events_are_library_values(run_dir):
    back = load_run(run_dir).phase_events()
    assert len(back) == len(EVENTS)
    for a, b in zip(back, EVENTS, strict=True):
        assert (a.t, a.track, a.old, a.new, a.cause) == (b.t, b.track, b.old, b.new, b.cause)
        assert (a.flight is None) == (b.flight is None)
    assert back[2].flight is not None and back[2].flight.touchdown is not None
    np.testing.assert_array_equal(back[2].flight.touchdown.position, TD.position)
    assert back[2].flight.samples == 80


def test_table_flattens_arrays_and_decodes_text(run_dir):
    run = load_run(run_dir)
    cols = run.table("control")
    for j in range(4):
        np.testing.assert_array_equal(cols[f"tau_{j}"], run.channels["control"]["tau"][:, j])
    assert "tau" not in cols and "q_3" in cols and "q_4" not in cols
    assert list(cols["stage"]) == ["run"] * 20
    assert len(cols["t"]) == 20
    fr = run.table("frames")
    assert f"markers_{32 * 3 - 1}" in fr  # a (32, 3) field: 96 columns
    notes = run.table("notes")
    assert list(notes["kind"]) == ["start", "fault"]


def test_table_of_an_empty_channel(run_dir):
    cols = load_run(run_dir).table("plans")  # array fields, no records
    assert len(cols["knots_0"]) == 0 and len(cols["t"]) == 0
    assert len(cols["states_0"]) == 0


def test_a_bin_cut_mid_record_keeps_the_whole_records(run_dir):
    f = run_dir / "frames.bin"
    whole = f.read_bytes()
    size = FRAME.itemsize
    f.write_bytes(whole[:7 * size + size // 3])  # a crash in the middle of record 8
    run = load_run(run_dir)
    assert run.truncated == ["frames"]
    assert len(run.channels["frames"]) == 7
    same(run.channels["frames"], np.frombuffer(whole, FRAME)[:7])
    assert len(run.channels["control"]) == 20  # the other channels are untouched


def test_a_bin_shorter_than_one_record(run_dir):
    f = run_dir / "throws.bin"
    f.write_bytes(f.read_bytes()[:5])
    run = load_run(run_dir)
    assert run.truncated == ["throws"] and len(run.channels["throws"]) == 0


def test_events_jsonl_cut_mid_line_keeps_the_whole_lines(run_dir):
    ev = run_dir / "events.jsonl"
    lines = ev.read_text().splitlines(keepends=True)
    ev.write_text("".join(lines[:-1]) + lines[-1][: len(lines[-1]) // 2])
    run = load_run(run_dir)
    assert len(run.events) == len(lines) - 1
    assert [e["kind"] for e in run.events][-1] == "start"
    assert run.truncated == []  # the channel files are whole


def test_a_garbled_events_line_is_skipped(run_dir):
    ev = run_dir / "events.jsonl"
    lines = ev.read_bytes().splitlines()
    lines.insert(2, b'{"kind": "phase", "t": 1.0, "tr\xff\xfe')  # cut, and not even UTF-8
    ev.write_bytes(b"\n".join(lines) + b"\n")
    run = load_run(run_dir)
    assert len(run.events) == len(lines) - 1
    assert [e["kind"] for e in run.events][:3] == ["phase"] * 3


def test_a_run_without_side_files(tmp_path, rng):
    write_channels(tmp_path, SPECS, ["frames"])
    w = LogWriter(tmp_path, ["frames"])
    w.write("frames", frame_records(rng, 3))
    w.close()
    (tmp_path / "summary.json").write_text('{"robot": ')  # cut while being written
    run = load_run(tmp_path)
    assert run.config == {} and run.processes == [] and run.summary is None
    assert run.events == [] and run.notes() == [] and run.phase_events() == []
    assert len(run.channels["frames"]) == 3


def test_a_missing_events_file(tmp_path):
    write_channels(tmp_path, SPECS, ["frames"])
    run = load_run(tmp_path)
    assert run.events == [] and len(run.channels["frames"]) == 0


def test_not_a_run_log(tmp_path):
    with pytest.raises(LogError, match="not a run log"):
        load_run(tmp_path)
