"""The ablation sweep: its points, its files and figures, and a tiny end-to-end run."""

import csv
import json

import pytest

from juggle.cli.main import main
from juggle.config import load_config
from juggle.sim.sweep import (
    CONDITIONS,
    PointResult,
    SweepPoint,
    balls_for,
    load_points,
    save_point,
    sweep_points,
    write_csv,
    write_timing,
)
from juggle.viz.sweep_plot import plot_success_maps, plot_success_over_frequency

CFG = load_config()


def test_balls_follow_the_pattern_of_the_frequency():
    cycle = CFG.partner.cycle_time
    assert [balls_for(n / cycle, cycle) for n in (1, 2, 3, 4, 5)] == [1, 2, 3, 4, 5]
    assert balls_for(0.01, cycle) == 1 and balls_for(5.0, cycle) == 5
    assert max(CFG.sweep.frequencies) == pytest.approx(5 / cycle, abs=1e-3)  # the 5-ball rate


def test_every_frequency_has_the_three_conditions_on_one_seed():
    points = sweep_points(CFG)
    assert len(points) == 3 * len(CFG.sweep.frequencies)
    assert set(CONDITIONS) == {(False, True), (True, False), (True, True)}
    assert {(p.frequency, p.collisions, p.avoid) for p in points} == {
        (f, on, avoid) for f in CFG.sweep.frequencies for on, avoid in CONDITIONS}
    for f in CFG.sweep.frequencies:
        assert len({p.seed for p in points if p.frequency == f}) == 1
    assert all(p.throws == CFG.sweep.throws for p in points)
    quick = sweep_points(CFG, quick=True)
    assert {p.frequency for p in quick} == set(CFG.sweep.quick_frequencies)


def _fake(frequency, collisions, outcomes, avoid=True):
    throws = [{"index": i, "t": float(i), "target": [0.3 + 0.05 * i, 0.1 * (i % 3), 1.0],
               "outcome": o} for i, o in enumerate(outcomes)]
    done = [o for o in outcomes if o is not None]
    ok = sum(o == "success" for o in done)
    summary = {"throws_to_robot": len(done), "robot_catches": ok,
               "robot_success_rate": ok / len(done), "expected_streak": 2.0, "max_streak": 2,
               "speed_factor": 3.0, "wall_time": 10.0,
               "failures": {"missed_catch": len(done) - ok}}
    return PointResult(SweepPoint(frequency, collisions, 1, len(outcomes), 0, avoid), summary,
                       throws)


def test_csv_points_and_figures(tmp_path):
    results = [_fake(0.27, True, ["success", "success", "missed_catch", None]),
               _fake(0.27, True, ["success", "ball_collision", "ball_collision"], False),
               _fake(0.27, False, ["success", "success", "success"])]
    points_csv, throws_csv = write_csv(results, tmp_path)
    rows = list(csv.DictReader(points_csv.open()))
    assert [r["robot_success_rate"] for r in rows] == [str(2 / 3), str(1 / 3), "1.0"]
    assert [r["avoid"] for r in rows] == ["True", "False", "True"]
    assert rows[0]["failed_missed_catch"] == "1"
    assert "speed_factor" not in rows[0] and "wall_time" not in rows[0]  # not run to run
    assert list(rows[0])[:4] == ["frequency", "collisions", "avoid", "balls"]
    timing = list(csv.DictReader(write_timing(results, tmp_path).open()))
    assert [(r["speed_factor"], r["wall_time"]) for r in timing] == [("3.0", "10.0")] * 3
    throws = list(csv.DictReader(throws_csv.open()))
    assert len(throws) == 9  # the undecided throw is left out
    assert list(throws[0])[:4] == ["frequency", "collisions", "avoid", "index"]
    saved = json.loads(save_point(results[0], tmp_path / "points").read_text())
    assert saved["point"]["frequency"] == 0.27 and len(saved["throws"]) == 4
    assert saved["point"]["avoid"] is True
    for plot, name in ((plot_success_over_frequency, "fig5.png"),
                       (plot_success_maps, "fig6.png")):
        out = plot(results, CFG, tmp_path / name)
        assert out.stat().st_size > 10_000  # a real picture, not an empty canvas


@pytest.mark.parametrize("args", [["--throws", "0"], ["--workers", "-1"]])
def test_bad_arguments(args, capsys):
    assert main(["sweep", *args]) == 2
    assert args[0] in capsys.readouterr().err


def test_a_tiny_sweep_end_to_end(tmp_path, capsys):
    out = tmp_path / "sweep"
    assert main(["sweep", "--quick", "--throws", "1", "--workers", "1", "--out", str(out),
                 "--set", "sweep.quick_frequencies=[0.27]"]) == 0
    for name in ("sweep.csv", "throws.csv", "timing.csv", "results.json",
                 "success_over_frequency.png", "success_maps.png"):
        assert (out / name).is_file(), name
    assert sorted(p.name for p in (out / "points").glob("*.json")) == [
        "0.270Hz-collisions-off-avoid-on.json", "0.270Hz-collisions-on-avoid-off.json",
        "0.270Hz-collisions-on-avoid-on.json"]  # the names of before grids
    rows = list(csv.DictReader((out / "sweep.csv").open()))
    assert {(r["collisions"], r["avoid"]) for r in rows} == {
        ("False", "True"), ("True", "False"), ("True", "True")}
    again = tmp_path / "again"
    assert main(["sweep", "--replot", str(out), "--out", str(again)]) == 0
    assert list(csv.DictReader((again / "sweep.csv").open())) == rows
    assert (again / "success_maps.png").is_file()


def test_replot_of_a_broken_points_dir_is_one_line_error(tmp_path, capsys):
    (tmp_path / "points").mkdir()
    assert main(["sweep", "--replot", str(tmp_path)]) == 2
    assert "no sweep points" in capsys.readouterr().err
    (tmp_path / "points" / "x.json").write_text('{"point": {"frequency": ')
    assert main(["sweep", "--replot", str(tmp_path)]) == 2
    assert "x.json: not a sweep point" in capsys.readouterr().err


def test_points_of_a_sweep_from_before_avoidance_load_as_without_it(tmp_path):
    """A point file of a sweep of before issue 17 has no ``avoid``: it ran without."""
    points = tmp_path / "points"
    points.mkdir()
    old = {"point": {"frequency": 0.5, "collisions": True, "balls": 2, "throws": 3, "seed": 2},
           "summary": _fake(0.5, True, ["success"]).summary, "throws": []}
    (points / "0.500Hz-collisions-on.json").write_text(json.dumps(old))
    (result,) = load_points(points)
    assert result.point.avoid is False and result.point.condition == (True, False)
