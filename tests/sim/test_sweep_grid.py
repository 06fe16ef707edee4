"""A sweep grid over any settings: parsing and validation of ``--grid``, the points (product,
seeds, what an axis does not set), their files and tables, and a tiny grid end to end."""

import csv
import json

import pytest

from juggle.cli.main import main
from juggle.config import load_config
from juggle.sim.partner import default_frequency
from juggle.sim.sweep import (
    PointResult,
    balls_for,
    load_points,
    point_config,
    save_point,
    write_csv,
    write_timing,
)
from juggle.sim.sweep_grid import GridError, grid_points, parse_grid, split_values
from juggle.viz.sweep_plot import plot_success_over_frequency, plot_success_per_point

CFG = load_config()


def test_values_split_at_commas_outside_brackets_and_quotes():
    assert split_values("1, [2,3],'a,b', {x: 1, y: 2}") == ["1", "[2,3]", "'a,b'",
                                                            "{x: 1, y: 2}"]


def test_values_are_parsed_as_for_set_and_converted_by_the_setting():
    jerk, kp, coll, model = parse_grid(
        ["planner.jerk_weight=0.01,1", "control.kp=[100,100,50,50],[200,200,100,100]",
         "collisions=true,false", "partner.model=scripted,human"], CFG)
    assert jerk.values == (0.01, 1.0) and isinstance(jerk.values[1], float)
    assert kp.values == ((100.0, 100.0, 50.0, 50.0), (200.0, 200.0, 100.0, 100.0))
    assert coll.values == (True, False) and not coll.is_setting
    assert model.values == ("scripted", "human") and model.is_setting


@pytest.mark.parametrize(("grid", "says"), [
    (["contrl.kp=1"], ["--grid contrl.kp=1", "unknown key 'contrl'", "valid keys"]),
    (["control.kpp=1"], ["unknown key 'control.kpp'", "valid keys at control are"]),
    (["planner.jerk_weight=0.01,abc"], ["planner.jerk_weight = 'abc'", "expected a number"]),
    (["control.kp=1"], ["control.kp = 1", "expected a list of numbers"]),
    (["partner.model=robot"], ["partner.model = 'robot'", "one of scripted, human"]),
    (["frequency=0.5,0"], ["frequency = 0.0", "must be > 0"]),
    (["balls=2,9"], ["balls = 9", "must be <= 8"]),
    (["collisions=maybe"], ["collisions = 'maybe'", "expected a true/false"]),
    (["kp=1,2"], ["'kp' is neither a session key (frequency, collisions, balls)"]),
    (["control.kp="], ["expected KEY=V1,V2,..."]),
    (["planner.jerk_weight=0.1,,0.2"], ["an empty value"]),
    (["frequency=0.5,0.5"], ["0.5 is given twice"]),
    (["frequency=0.5", "frequency=0.8"], ["'frequency' has an axis already"]),
])
def test_a_bad_axis_names_the_key_the_value_and_what_is_allowed(grid, says):
    with pytest.raises(GridError) as exc:
        parse_grid(grid, CFG)
    for words in says:
        assert words in str(exc.value)


def test_a_combination_the_configuration_does_not_allow_is_named():
    axes = parse_grid(["partner.region_min=[1.3,0.45,0.6]",  # each allowed with the defaults
                       "partner.region_max=[1.2,1.0,1.5]"], CFG)
    with pytest.raises(GridError, match=r"--grid point partner.region_min=\[1.3,0.45,0.6\], "
                       r"partner.region_max=\[1.2,1.0,1.5\]: partner.region_min\[0\] = 1.3 "
                       r"must be below partner.region_max\[0\] = 1.2"):
        grid_points(CFG, axes)


def test_the_command_validates_the_grid_before_running_anything(tmp_path, capsys):
    out = tmp_path / "sweep"
    assert main(["sweep", "--grid", "frequency=0.5", "--grid", "planner.jerk_weight=-1",
                 "--out", str(out)]) == 2
    assert "--grid planner.jerk_weight=-1: planner.jerk_weight = -1" in capsys.readouterr().err
    assert not out.exists()


def test_points_are_the_product_in_order_with_a_seed_per_frequency():
    axes = parse_grid(["planner.jerk_weight=0.01,0.02", "frequency=0.27,0.82",
                       "collisions=true,false"], CFG)
    points = grid_points(CFG, axes)
    assert len(set(points)) == 8 and [p.index for p in points] == list(range(8))
    assert [p.overrides for p in points[:3]] == [
        (("planner.jerk_weight", 0.01), ("frequency", 0.27), ("collisions", True)),
        (("planner.jerk_weight", 0.01), ("frequency", 0.27), ("collisions", False)),
        (("planner.jerk_weight", 0.01), ("frequency", 0.82), ("collisions", True))]
    for p in points:
        assert p.seed == CFG.sim.seed + (0.27, 0.82).index(p.frequency)
        assert p.balls == balls_for(p.frequency, CFG.partner.cycle_time)
        assert p.collisions == dict(p.overrides)["collisions"]
        assert p.throws == CFG.sweep.throws and p.avoid == CFG.planner.avoid_collisions
        assert point_config(CFG, p).planner.jerk_weight == dict(p.overrides)[
            "planner.jerk_weight"]
    assert {p.throws for p in grid_points(CFG, axes, quick=True)} == {CFG.sweep.quick_throws}


def test_what_an_axis_does_not_set_comes_from_the_point_settings():
    balls = grid_points(CFG, parse_grid(["balls=1,2"], CFG))
    assert [(p.balls, p.frequency, p.seed) for p in balls] == [
        (b, default_frequency(CFG, b), CFG.sim.seed) for b in (1, 2)]  # as juggle sim runs it
    assert all(p.collisions == CFG.sim.collisions for p in balls)
    both = grid_points(CFG, parse_grid(["frequency=0.82", "balls=2"], CFG))
    assert (both[0].frequency, both[0].balls) == (0.82, 2)
    own = grid_points(CFG, parse_grid(["sim.seed=3,7", "sim.collisions=false",
                                       "planner.avoid_collisions=false", "balls.count=2"], CFG))
    assert [(p.seed, p.collisions, p.avoid, p.balls) for p in own] == [
        (3, False, False, 2), (7, False, False, 2)]


def _fake(point, outcomes):
    throws = [{"index": i, "t": float(i), "target": [0.4, 0.1 * i, 1.0], "outcome": o}
              for i, o in enumerate(outcomes)]
    ok = sum(o == "success" for o in outcomes)
    summary = {"throws_to_robot": len(outcomes), "robot_catches": ok,
               "robot_success_rate": ok / len(outcomes), "expected_streak": 2.0,
               "max_streak": ok, "sim_time": 9.0, "speed_factor": 4.5, "wall_time": 2.0,
               "failures": {"missed_catch": len(outcomes) - ok}}
    return PointResult(point, summary, throws)


def test_grid_tables_files_and_figures(tmp_path):
    axes = parse_grid(["control.kp=[100,100,50,50],[200,200,100,100]",
                       "frequency=0.27,0.82"], CFG)
    results = [_fake(p, ["success", "missed_catch"][: 1 + p.index % 2])
               for p in grid_points(CFG, axes)]
    points_csv, throws_csv = write_csv(results, tmp_path)
    rows = list(csv.DictReader(points_csv.open()))
    assert list(rows[0])[:6] == ["control.kp", "frequency", "collisions", "avoid", "balls",
                                 "throws_to_robot"]
    assert [(r["control.kp"], r["frequency"], r["balls"]) for r in rows] == [
        ("[100.0, 100.0, 50.0, 50.0]", "0.27", "1"), ("[100.0, 100.0, 50.0, 50.0]", "0.82", "3"),
        ("[200.0, 200.0, 100.0, 100.0]", "0.27", "1"),
        ("[200.0, 200.0, 100.0, 100.0]", "0.82", "3")]
    assert "speed_factor" not in rows[0]
    throws = list(csv.DictReader(throws_csv.open()))
    assert list(throws[0])[:5] == ["control.kp", "frequency", "collisions", "avoid", "index"]
    assert len(throws) == 6
    timing = list(csv.DictReader(write_timing(results, tmp_path).open()))
    assert list(timing[0]) == ["control.kp", "frequency", "collisions", "avoid", "balls",
                               "sim_time", "wall_time", "speed_factor"]
    points = tmp_path / "points"
    names = [save_point(r, points).name for r in reversed(results)]
    assert names[-1] == "0000-control.kp=~100.0,100.0,50.0,50.0~,frequency=0.27.json"
    assert len(set(names)) == 4
    assert json.loads((points / names[0]).read_text())["point"]["index"] == 3
    again = load_points(points)
    assert [r.point for r in again] == [r.point for r in results]  # in grid order, as run
    write_csv(again, tmp_path / "again")
    for name in ("sweep.csv", "throws.csv"):
        assert (tmp_path / "again" / name).read_bytes() == (tmp_path / name).read_bytes()
    for draw in (lambda: plot_success_per_point(results, tmp_path / "bars.png"),
                 lambda: plot_success_over_frequency(results, CFG, tmp_path / "fig5.png")):
        assert draw().stat().st_size > 10_000


def test_a_tiny_grid_end_to_end(tmp_path, capsys):
    out = tmp_path / "grid"
    assert main(["sweep", "--grid", "frequency=0.82", "--grid", "collisions=true,false",
                 "--throws", "2", "--workers", "1", "--out", str(out)]) == 0
    for name in ("sweep.csv", "throws.csv", "timing.csv", "results.json",
                 "success_over_frequency.png", "success_per_point.png"):
        assert (out / name).is_file(), name
    assert not (out / "success_maps.png").exists()
    assert sorted(p.name for p in (out / "points").glob("*.json")) == [
        "0000-frequency=0.82,collisions=true.json", "0001-frequency=0.82,collisions=false.json"]
    rows = list(csv.DictReader((out / "sweep.csv").open()))
    assert [(r["frequency"], r["collisions"], r["balls"]) for r in rows] == [
        ("0.82", "True", "3"), ("0.82", "False", "3")]
    err = capsys.readouterr().err
    assert "frequency=0.82, collisions=true: " in err  # a progress line as it finished
    again = tmp_path / "again"
    assert main(["sweep", "--replot", str(out), "--out", str(again)]) == 0
    for name in ("sweep.csv", "throws.csv"):
        assert (again / name).read_bytes() == (out / name).read_bytes()
    saved = json.loads((out / "results.json").read_text())["points"]
    assert saved[1]["overrides"] == {"frequency": 0.82, "collisions": False}


def test_a_failed_point_is_named_and_the_others_are_kept(tmp_path, capsys):
    out = tmp_path / "grid"
    assert main(["sweep", "--grid", 'robot.model="",/nonexistent/arm.xml', "--grid",
                 "frequency=0.82", "--throws", "1", "--workers", "1", "--set",
                 "planner.library=false", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "failed robot.model=/nonexistent/arm.xml, frequency=0.82: ModelError" in err
    assert "1 of 2 sweep points failed" in err and "1 finished" in err
    assert [p.name for p in (out / "points").glob("*.json")] == [
        "0000-robot.model=,frequency=0.82.json"]
    assert len(list(csv.DictReader((out / "sweep.csv").open()))) == 1
