"""The lockstep session end to end: a single-ball catch-and-return, determinism, the CLI, logs."""

import json

import numpy as np
import pytest

from juggle.cli.main import main
from juggle.config import load_config
from juggle.sim.log import SessionLog, load_session_log
from juggle.sim.session import Session, SessionSettings
from juggle.sim.truth import SUCCESS
from juggle.tracking.phases import Phase

CFG = load_config()


@pytest.fixture(scope="module")
def one_ball(robot):
    settings = SessionSettings.from_config(CFG, balls=1, throws=1, seed=3)
    return Session(CFG, robot, settings).run()


def test_a_single_ball_is_caught_and_thrown_back(one_ball):
    (rec,) = one_ball.records
    # the plausibility gate let every simulated marker through (at most a ball back from a
    # dropout held one frame)
    t = one_ball.tracker
    assert t["gate_outside"] == 0 and t["gate_nonfinite"] == 0
    assert t["gate_jump"] <= 0.01 * t["markers"]
    assert rec.outcome == SUCCESS and rec.caught and rec.planned and not rec.collided
    # the catch happens where and when the partner aimed (the ball settles within 30 ms)
    assert rec.t_caught == pytest.approx(rec.t_target, abs=0.04)
    # the tracker saw the whole cycle: partner -> robot -> partner
    path = [(e.old, e.new) for e in one_ball.events if e.old is not None]
    for step in ((Phase.HELD_BY_HUMAN, Phase.FLIGHT_TO_ROBOT),
                 (Phase.FLIGHT_TO_ROBOT, Phase.HELD_BY_ROBOT),
                 (Phase.HELD_BY_ROBOT, Phase.FLIGHT_TO_HUMAN),
                 (Phase.FLIGHT_TO_HUMAN, Phase.HELD_BY_HUMAN)):
        assert step in path
    s = one_ball.summary()
    assert s["throws_to_robot"] == 1 and s["robot_catches"] == 1
    assert s["robot_success_rate"] == 1.0 and s["tracked"]["cycle_success_rate"] == 1.0
    assert sum(s["failures"].values()) == 0
    assert s["planner"]["cold"] >= 1 and s["planner"]["failed"] == 0
    assert s["controller"]["safe_stops"] == 0


def _stable(summary):
    drop = {"wall_time", "speed_factor", "planner"}
    out = {k: v for k, v in summary.items() if k not in drop}
    out["plans"] = {k: v for k, v in summary["planner"].items() if not k.startswith("solve_ms")}
    return out


def test_the_same_seed_gives_the_same_session(robot, one_ball):
    settings = SessionSettings.from_config(CFG, balls=1, throws=1, seed=3)
    again = Session(CFG, robot, settings).run()
    assert _stable(again.summary()) == _stable(one_ball.summary())
    assert [e.t for e in again.events] == [e.t for e in one_ball.events]


def test_json_output_is_one_object(capsys, tmp_path):
    code = main(["sim", "--balls", "1", "--throws", "1", "--seed", "3", "--json",
                 "--set", f"logging.dir={tmp_path}"])
    assert code == 0
    out = capsys.readouterr().out
    data = json.loads(out)  # stdout holds the JSON object and nothing else
    for key in ("throws_to_robot", "robot_catches", "robot_success_rate", "cycle_success_rate",
                "max_streak", "expected_streak", "failures", "speed_factor"):
        assert key in data
    assert data["robot_success_rate"] == 1.0
    log = load_session_log(data["log"])
    assert log["summary"]["throws_to_robot"] == 1
    session = log["session"]
    assert (session["balls"], session["throws"], session["seed"]) == (1, 1, 3)
    assert session["collisions"] is True
    assert session["frequency"] == pytest.approx(data["frequency"], abs=1e-4)
    assert [t["outcome"] for t in log["throws"]] == [SUCCESS]
    assert any(e["new"] == "held_by_robot" for e in log["events"])


def test_bad_arguments_are_one_line_errors(capsys):
    assert main(["sim", "--balls", "0"]) == 2
    assert "--balls 0" in capsys.readouterr().err
    assert main(["sim", "--record", "x.avi"]) == 2
    assert "x.avi" in capsys.readouterr().err


def test_a_log_cut_mid_line_stays_readable(tmp_path):
    with SessionLog(tmp_path, CFG, seed=1) as log:
        path = log.path
    with (path / "events.jsonl").open("a") as f:
        f.write('{"t": 1.0, "track": 1, "old": null, "new": "held_by_human", "cause": null}\n')
        f.write('{"t": 1.01, "track": 2, "ol')  # killed while writing
    data = load_session_log(path)
    assert len(data["events"]) == 1 and data["summary"] is None
    assert data["config"]["balls"]["count"] == CFG.balls.count


def test_partner_schedule_holds_with_the_robot_failing(robot):
    """Open loop: with the planner failing every plan, the partner throws on schedule, fresh
    balls fill its hand and every throw gets a cause."""
    cfg = load_config(None, ["planner.min_lead=1.1"])  # flights last 0.9 s: never planned
    settings = SessionSettings.from_config(cfg, balls=1, throws=3, seed=2, frequency=1.0)
    res = Session(cfg, robot, settings).run()
    times = np.array([r.t for r in res.records])
    assert len(res.records) == 3 and np.all(np.diff(times) > 0.8)
    assert len({r.ball for r in res.records}) >= 2  # the dropped ball was replaced
    assert all(r.outcome is not None and r.outcome != SUCCESS for r in res.records)


def test_the_printed_summary_counts_the_throws_replanned_in_the_carry(one_ball):
    import io

    from rich.console import Console

    from juggle.cli.sim_cmd import print_summary

    s = one_ball.summary()
    s["planner"] = dict(s["planner"], rethrown=7, rethrow_failed=2)
    buf = io.StringIO()
    print_summary(Console(file=buf, width=120), s)
    line = next(x for x in buf.getvalue().splitlines() if "re-thrown in the carry" in x)
    assert "7 / 2" in line
