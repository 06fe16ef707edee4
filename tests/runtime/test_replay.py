"""`juggle replay`: a live run's log through tracking and planning again, compared with the log.

The shared 12 s live run (``live_run``) is replayed a few times only (the planner is the slow
part): unchanged (it must reproduce every recorded output exactly), with a planner change
(through the CLI, ``--strict``), and cut as by a crash (library and CLI). Its directory is
never modified: the cut log is a copy.
"""

from __future__ import annotations

import io
import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest
from rich.console import Console

from juggle.cli.replay_cmd import print_result
from juggle.config.loader import REPO_ROOT
from juggle.runtime.logfiles import LogError, load_run
from juggle.runtime.records import DECISIONS
from juggle.runtime.replay import replay, replay_config


def juggle(*args: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"),
               OPENBLAS_NUM_THREADS="1")
    return subprocess.run([sys.executable, "-m", "juggle.cli.main", *args], capture_output=True,
                          text=True, env=env, cwd=REPO_ROOT, timeout=300)


@pytest.fixture(scope="module")
def unchanged(live_run):
    """The live run replayed with its own configuration (and its progress calls)."""
    calls = []
    result = replay(load_run(live_run.run_dir), progress=lambda d, t: calls.append((d, t)))
    return result, calls


@pytest.fixture(scope="module")
def cut_log(live_run, tmp_path_factory):
    """A copy of the live run's log with frames.bin cut mid-record after the frame of its
    middle planner call and events.jsonl cut mid-line, as a crash leaves them; returns
    (directory, whole frames kept)."""
    run = load_run(live_run.run_dir)
    frames, tracks, dec = (run.channels[c] for c in ("frames", "tracks", "decisions"))
    frame_of = dict(zip(tracks["seq"].tolist(), tracks["frame_seq"].tolist(), strict=True))
    middle = frame_of[int(dec["balls_seq"][len(dec) // 2])]
    keep = int(np.searchsorted(frames["seq"], middle)) + 1  # frames up to that one
    assert keep < len(frames)
    d = tmp_path_factory.mktemp("cut") / "run"
    shutil.copytree(live_run.run_dir, d)
    size = json.loads((d / "channels.json").read_text())["frames"]["itemsize"]
    raw = (d / "frames.bin").read_bytes()
    (d / "frames.bin").write_bytes(raw[:keep * size + size // 3])
    text = (d / "events.jsonl").read_text()
    lines = text.splitlines(keepends=True)
    half = len(lines) // 2
    (d / "events.jsonl").write_text("".join(lines[:half]) + lines[half][:len(lines[half]) // 2])
    return d, keep


def test_unchanged_replay_reproduces_the_log_exactly(live_run, unchanged):
    result, _ = unchanged
    run = load_run(live_run.run_dir)
    n_frames, n_tracks = len(run.channels["frames"]), len(run.channels["tracks"])
    t, p = result.tracker, result.planner
    # the run exercised what is compared: tracks, events, planner calls, plans
    assert n_tracks > 0.9 * n_frames and t.events_recorded > 0 and p.plans_compared > 0
    assert t.frames == n_frames and t.compared == n_tracks and t.gaps == 0
    assert t.differing == 0 and t.by_kind == {}, result.differences
    assert t.events_compared == t.events_recorded == t.events_replayed
    assert t.events_differing == 0
    assert p.replayed == p.decisions == len(run.channels["decisions"]) and p.unmatched == 0
    assert p.differing == 0 and p.by_kind == {}, result.differences
    assert p.replayed_counts == p.recorded
    planner = run.summary["planner"]
    assert sum(p.recorded.values()) == planner["calls"]
    assert p.recorded.get("planned", 0) == planner["plans"] == p.plans_compared
    assert p.recorded.get("failed", 0) == planner["failed"]
    assert p.recorded.get("skipped", 0) == planner["skipped"]
    assert p.max_state == p.max_t_catch == p.max_knot == 0.0
    assert p.plans_missing == 0
    assert result.identical and result.total_differences == 0 and not result.differences
    assert result.metrics_equal and result.replayed_metrics == result.recorded_metrics
    tracked = dict(run.summary["tracked"])
    assert {k: v for k, v in result.replayed_metrics.items() if k != "cycles"} == tracked
    assert result.robot == run.summary["robot"]
    assert result.notes == () and result.truncated == ()


def test_progress_reaches_every_frame_and_call(unchanged):
    result, calls = unchanged
    total = result.tracker.frames + result.planner.decisions
    assert calls and calls[-1] == (total, total)
    assert [d for d, _ in calls] == sorted(d for d, _ in calls)


def test_report_prints_and_serialises(unchanged):
    result, _ = unchanged
    buf = io.StringIO()
    print_result(Console(file=buf, width=120), result)
    text = buf.getvalue()
    for words in ("Replay of", "Tracker", "Planner", "Trial summary", "identical",
                  "ground truth"):
        assert words in text
    data = json.loads(json.dumps(result.as_dict(), allow_nan=False))
    assert data["identical"] is True and data["tracker"]["differing"] == 0


def test_planner_change_shows_as_plan_differences_and_strict_exits_1(live_run, unchanged):
    proc = juggle("replay", str(live_run.run_dir), "--json", "--strict", "--max-diffs", "5",
                  "--set", "planner.jerk_weight=0.02")
    assert proc.returncode == 1, proc.stderr
    data = json.loads(proc.stdout)
    assert data["identical"] is False
    assert data["overrides"] == ["planner.jerk_weight=0.02"]
    assert data["tracker"]["differing"] == 0  # the tracker does not use the planner's settings
    p = data["planner"]
    assert p["by_kind"].get("plan", 0) > 0 and p["max_state"] > 1e-6
    assert 0 < len(data["differences"]) <= 5
    assert {d["kind"] for d in data["differences"]} <= {"input", "decision", "plan",
                                                        "avoidance"}
    assert data["total_differences"] >= len(data["differences"])
    assert p["decisions"] == unchanged[0].planner.decisions


def test_a_replay_without_collision_avoidance_shows_where_the_live_planner_used_it(live_run):
    """The live run planned with planner.avoid_collisions (the default): its decisions hold
    each plan's clearance slack; replayed without it, those calls differ as avoidance."""
    run = load_run(live_run.run_dir)
    slack = run.channels["decisions"]["slack"]
    assert np.isfinite(slack).any()  # the 3-ball run had balls in the way of its throws
    proc = juggle("replay", str(live_run.run_dir), "--json", "--max-diffs", "50",
                  "--set", "planner.avoid_collisions=false")
    assert proc.returncode == 0, proc.stderr
    data = json.loads(proc.stdout)
    assert data["planner"]["by_kind"].get("avoidance", 0) > 0


def test_replay_config_takes_overrides_on_the_runs_own(live_run):
    run = load_run(live_run.run_dir)
    cfg = replay_config(run, ["planner.jerk_weight=0.02"])
    assert cfg.planner.jerk_weight == 0.02
    assert cfg.tracking == replay_config(run).tracking
    assert replay_config(run).planner.jerk_weight == run.config["planner"]["jerk_weight"]


def test_log_cut_by_a_crash_still_replays(cut_log, unchanged):
    d, keep = cut_log
    result = replay(load_run(d))
    assert "frames" in result.truncated
    assert any("cut by a crash" in n for n in result.notes)
    t, p = result.tracker, result.planner
    assert t.frames == keep < unchanged[0].tracker.frames
    assert t.compared == keep and t.differing == 0, result.differences
    assert 0 < p.replayed < p.decisions and p.unmatched == p.decisions - p.replayed
    assert p.differing == 0, result.differences
    assert any("not replayed" in n for n in result.notes)
    assert result.identical
    assert result.replayed_metrics["throws_to_robot"] <= \
        result.recorded_metrics["throws_to_robot"]


def test_cli_json_of_a_cut_log_exits_0(cut_log):
    d, keep = cut_log
    proc = juggle("replay", str(d), "--json", "--strict")
    assert proc.returncode == 0, proc.stderr
    data = json.loads(proc.stdout)
    assert data["tracker"]["frames"] == keep and data["identical"] is True
    assert set(data["planner"]["recorded"]) <= set(DECISIONS)


def test_log_without_frames_or_decisions_gives_a_clear_report(live_run, tmp_path):
    for name in ("channels.json", "config.yaml"):
        shutil.copy(live_run.run_dir / name, tmp_path / name)
    result = replay(load_run(tmp_path))
    assert result.tracker.frames == 0 and result.planner.decisions == 0
    assert any("no mocap frames" in n for n in result.notes)
    assert any("no planner decisions" in n for n in result.notes)
    assert result.identical and result.robot is None


def test_not_a_run_log(tmp_path):
    with pytest.raises(LogError, match="not a run log"):
        replay(load_run(tmp_path))
    proc = juggle("replay", str(tmp_path))
    assert proc.returncode == 2
    assert "not a run log" in proc.stderr and "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1
