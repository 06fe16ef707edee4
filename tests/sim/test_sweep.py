"""The ablation sweep: its points, its files and figures, and a tiny end-to-end run."""

import csv
import json

import pytest

from juggle.cli.main import main
from juggle.config import load_config
from juggle.sim.sweep import PointResult, SweepPoint, balls_for, save_point, sweep_points, write_csv
from juggle.viz.sweep_plot import plot_success_maps, plot_success_over_frequency

CFG = load_config()


def test_balls_follow_the_pattern_of_the_frequency():
    cycle = CFG.partner.cycle_time
    assert [balls_for(n / cycle, cycle) for n in (1, 2, 3, 4)] == [1, 2, 3, 4]
    assert balls_for(0.01, cycle) == 1 and balls_for(5.0, cycle) == 4


def test_points_pair_every_frequency_with_collisions_on_and_off():
    points = sweep_points(CFG)
    assert len(points) == 2 * len(CFG.sweep.frequencies)
    assert {(p.frequency, p.collisions) for p in points} == {
        (f, on) for f in CFG.sweep.frequencies for on in (True, False)}
    assert all(p.throws == CFG.sweep.throws for p in points)
    quick = sweep_points(CFG, quick=True)
    assert {p.frequency for p in quick} == set(CFG.sweep.quick_frequencies)


def _fake(frequency, collisions, outcomes):
    throws = [{"index": i, "t": float(i), "target": [0.3 + 0.05 * i, 0.1 * (i % 3), 1.0],
               "outcome": o} for i, o in enumerate(outcomes)]
    done = [o for o in outcomes if o is not None]
    ok = sum(o == "success" for o in done)
    summary = {"throws_to_robot": len(done), "robot_catches": ok,
               "robot_success_rate": ok / len(done), "expected_streak": 2.0, "max_streak": 2,
               "speed_factor": 3.0, "wall_time": 10.0,
               "failures": {"missed_catch": len(done) - ok}}
    return PointResult(SweepPoint(frequency, collisions, 1, len(outcomes), 0), summary, throws)


def test_csv_points_and_figures(tmp_path):
    results = [_fake(0.27, True, ["success", "success", "missed_catch", None]),
               _fake(0.27, False, ["success", "success", "success"])]
    points_csv, throws_csv = write_csv(results, tmp_path)
    rows = list(csv.DictReader(points_csv.open()))
    assert [r["robot_success_rate"] for r in rows] == [str(2 / 3), "1.0"]
    assert rows[0]["failed_missed_catch"] == "1"
    throws = list(csv.DictReader(throws_csv.open()))
    assert len(throws) == 6  # the undecided throw is left out
    saved = json.loads(save_point(results[0], tmp_path / "points").read_text())
    assert saved["point"]["frequency"] == 0.27 and len(saved["throws"]) == 4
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
    for name in ("sweep.csv", "throws.csv", "results.json", "success_over_frequency.png",
                 "success_maps.png"):
        assert (out / name).is_file(), name
    assert len(list((out / "points").glob("*.json"))) == 2
    rows = list(csv.DictReader((out / "sweep.csv").open()))
    assert {r["collisions"] for r in rows} == {"True", "False"}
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
