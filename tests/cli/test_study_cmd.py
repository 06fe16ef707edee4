"""`juggle study` and `juggle report` end to end on a tiny study (two short conditions)."""

import csv
import json

from juggle.cli.main import main


def test_a_tiny_study_and_its_report(tmp_path, capsys):
    out = tmp_path / "study"
    code = main(["study", "--participants", "2", "--conditions", "1", "2", "--workers", "1",
                 "--set", "study.attempts=[3,2,3]", "--set", "study.discard=1",
                 "--set", "study.pause=0.3", "--out", str(out)])
    assert code == 0
    text = capsys.readouterr().out
    assert "Table I" in text and "Table II" in text and "paper" in text
    assert (out / "catch_map.png").stat().st_size > 10_000
    rows = list(csv.DictReader((out / "table.csv").open()))
    assert {(r["participant"], r["condition"], r["view"]) for r in rows} == {
        (p, c, v) for p in "12" for c in "12" for v in ("tracked", "truth")}
    report = json.loads((out / "report.json").read_text())
    t1 = report["table1"]
    assert t1["truth"]["1"]["attempts"] == 2 * (3 - 1)  # two participants, one discarded each
    assert t1["truth"]["1"]["throws"] == 4  # one ball: one throw per attempt
    # the tracker's view agrees with the ground truth on this clean simulated data
    assert t1["tracked"]["1"]["throws"] == t1["truth"]["1"]["throws"]
    assert t1["tracked"]["2"]["attempts"] == t1["truth"]["2"]["attempts"] == 2

    # the report again from the logs alone, as JSON
    code = main(["report", str(out / "sessions"), "--out", str(tmp_path / "again"), "--json"])
    assert code == 0
    again = json.loads(capsys.readouterr().out)
    assert again["table1"] == report["table1"]


def test_report_of_a_directory_without_logs_is_one_line_error(tmp_path, capsys):
    assert main(["report", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no session logs" in err[0]
