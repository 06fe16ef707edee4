"""``juggle plan`` as a user runs it."""

import json

from tests.cli.test_main import juggle


def test_plan_json_reports_a_converged_checked_plan(tmp_path):
    png = tmp_path / "plan.png"
    proc = juggle("plan", "--json", "--png", str(png))
    assert proc.returncode == 0, proc.stderr
    info = json.loads(proc.stdout)
    assert info["status"] == "converged" and info["ok"]
    assert info["violation"] <= 1e-6 and info["iterations"] >= 1
    assert info["t_catch"] < info["t_release"] < info["t_end"]
    assert max(info["dense_check"][k] for k in ("position", "speed", "torque")) <= 1e-3
    assert png.stat().st_size > 10_000


def test_plan_out_of_reach_exits_1_with_the_reason():
    proc = juggle("plan", "--set", "plan.catch=[2.5,0.0]")
    assert proc.returncode == 1
    assert "out of reach" in proc.stdout
