"""Sweep points as Ray tasks: the same tables as the process pool for the same seeds, a failed
point reported while the others are kept, and the errors of a missing Ray or head."""

import sys
from dataclasses import replace

import pytest

from juggle.cli.main import main
from juggle.config import load_config
from juggle.sim.sweep import PointsFailedError, SweepPoint, run_sweep, save_point, write_csv
from juggle.sim.sweep_grid import grid_points, parse_grid
from juggle.sim.sweep_ray import INSTALL, RayUnavailableError, import_ray, run_sweep_ray

CFG = load_config()


def _points():
    """Two 2-throw points on one partner script, and one whose session raises (a negative
    seed) after the others' configurations were checked and their library loaded."""
    good = grid_points(CFG, parse_grid(["frequency=0.82", "collisions=true,false"], CFG))
    good = [replace(p, throws=2) for p in good]
    bad = SweepPoint(0.82, True, 3, 2, -1, True, (("frequency", 0.82), ("collisions", True)), 2)
    return good, bad


def test_the_pool_and_a_local_ray_write_the_same_tables(tmp_path):
    pytest.importorskip("ray", reason="the cluster extra: pip install -e '.[cluster]'")
    good, bad = _points()
    runs = {"pool": lambda d, f: run_sweep(CFG, [*good, bad], 2, d, f),
            "ray": lambda d, f: run_sweep_ray(CFG, [*good, bad], None, 2, d, f)}
    for name, run in runs.items():
        finished, failed = [], []

        def done(r, name=name, finished=finished):
            finished.append(r.point)
            save_point(r, tmp_path / name / "points")  # as the command does, as they finish

        with pytest.raises(PointsFailedError) as exc:
            run(done, failed.append)
        assert sorted(p.index for p in finished) == [0, 1], name  # once per point
        assert [f.point for f in failed] == [bad]
        assert "ValueError" in failed[0].error
        assert "1 of 3 sweep points failed: frequency=0.82, collisions=true" in str(exc.value)
        assert [r.point for r in exc.value.results] == good  # kept, in the points' order
        assert len(list((tmp_path / name / "points").glob("*.json"))) == 2
        write_csv(exc.value.results, tmp_path / name)
    for table in ("sweep.csv", "throws.csv"):
        pool, ray = ((tmp_path / n / table).read_bytes() for n in runs)
        assert pool == ray, table
    assert b"0.82,False,True,3,2," in (tmp_path / "ray" / "sweep.csv").read_bytes()


def test_without_ray_the_error_says_how_to_install_it(monkeypatch, tmp_path, capsys):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray raises ImportError
    with pytest.raises(RayUnavailableError, match=INSTALL.replace("[", r"\[").replace(".", r"\.")):
        import_ray()
    assert main(["sweep", "--ray", "--quick", "--out", str(tmp_path / "s")]) == 2
    assert INSTALL in capsys.readouterr().err


@pytest.mark.parametrize(("ray", "says"), [
    ("127.0.0.1:1", "--ray 127.0.0.1:1: no Ray head answers there"),
    ("config/sim.yaml", "give CONFIG before --ray"),
])
def test_a_wrong_address_is_a_one_line_error(ray, says, tmp_path, capsys):
    pytest.importorskip("ray", reason="the cluster extra: pip install -e '.[cluster]'")
    assert main(["sweep", "--quick", "--out", str(tmp_path / "s"), "--ray", ray]) == 2
    assert says in capsys.readouterr().err


def test_the_command_on_a_local_ray(tmp_path, capsys):
    pytest.importorskip("ray", reason="the cluster extra: pip install -e '.[cluster]'")
    out = tmp_path / "sweep"
    assert main(["sweep", "--grid", "frequency=0.82", "--grid", "collisions=true,false",
                 "--throws", "2", "--workers", "2", "--ray", "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert "2 points on a local Ray of 2 CPUs" in err
    assert "frequency=0.82, collisions=true: " in err  # a line as the point finished
    assert "frequency=0.82, collisions=false: " in err
    assert len(list((out / "points").glob("*.json"))) == 2
    good, _ = _points()
    results = run_sweep(CFG, good, 1)  # the same points in this process
    write_csv(results, tmp_path / "here")
    for table in ("sweep.csv", "throws.csv"):
        assert (out / table).read_bytes() == (tmp_path / "here" / table).read_bytes()
