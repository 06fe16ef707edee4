"""`juggle report`: Tables I and II, the catch map and a per-participant CSV from study logs,
from the tracker's view and, where a simulated world ran, from its ground truth beside it; the
paper's own figures alongside."""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from juggle.study.sessions import StudyLog
from juggle.study.tables import participant_figures, table1, table2

# The paper's Table I (success %, min-max; max streak, min-max; attempts; throws) and Table II
# (period mean, std; TD variability; height mean, std), averaged and pooled rows, per condition
# (Catch, Throw, Repeat, section IV-A).
PAPER_TABLE1 = {1: (87.2, 72.5, 100.0, 40, 6, 40, 320, 320),
                2: (84.3, 75.0, 92.0, 35, 8, 35, 80, 430),
                3: (75.1, 63.3, 80.3, 20, 5, 20, 320, 966)}
PAPER_TABLE2 = {
    "averaged": {1: (math.nan, math.nan, 0.184, 1.96, 0.15),
                 2: (1.95, 0.2, 0.199, 2.02, 0.19), 3: (1.22, 0.10, 0.240, 2.13, 0.18)},
    "pooled": {1: (math.nan, math.nan, 0.197, 1.98, 0.29),
               2: (1.95, 0.39, 0.211, 2.04, 0.31), 3: (1.19, 0.35, 0.246, 2.16, 0.30)},
}
CSV_FIELDS = ("participant", "condition", "view", "attempts", "throws", "successes",
              "success_rate", "max_streak", "period_mean", "period_std", "td_variability",
              "apex_mean", "apex_std", "log")


@dataclass(frozen=True)
class Report:
    """What `juggle report` computed: Tables I and II per view ("tracked", "truth")."""

    table1: dict[str, dict[int, dict[str, float]]]
    table2: dict[str, dict[int, dict[str, dict[str, float]]]]
    participants: int

    def as_dict(self) -> dict[str, Any]:
        def clean(x: Any) -> Any:
            if isinstance(x, dict):
                return {str(k): clean(v) for k, v in x.items()}
            if isinstance(x, float):
                return None if not math.isfinite(x) else round(x, 4)
            return x

        return clean({"table1": self.table1, "table2": self.table2,
                      "participants": self.participants,
                      "paper": {"table1": PAPER_TABLE1, "table2": PAPER_TABLE2}})


def build_report(logs: Sequence[StudyLog]) -> Report:
    """Tables I and II from the tracker's view and, where every log has one, the truth."""
    ws = workspace_of(logs) if logs else None
    t1 = {"tracked": table1([g.tracked for g in logs], ws)}
    t2 = {"tracked": table2([g.tracked for g in logs])}
    truths = [g.truth for g in logs if g.truth is not None]
    if truths and len(truths) == len(logs):
        t1["truth"] = table1(truths, ws)
        t2["truth"] = table2(truths)
    return Report(t1, t2, len({g.participant for g in logs}))


def write_csv(logs: Sequence[StudyLog], out: Path) -> Path:
    """One row per participant, condition and view."""
    out.parent.mkdir(parents=True, exist_ok=True)
    with out.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=CSV_FIELDS)
        w.writeheader()
        for g in sorted(logs, key=lambda g: (g.participant, g.condition)):
            for view, s in (("tracked", g.tracked), ("truth", g.truth)):
                if s is None:
                    continue
                f = participant_figures(s)
                w.writerow({"participant": g.participant, "condition": g.condition,
                            "view": view, "log": str(g.path),
                            **{k: _csv(f[k]) for k in CSV_FIELDS if k in f}})
    return out


def _csv(x: float) -> str:
    if isinstance(x, float):
        return "" if not math.isfinite(x) else f"{x:.4f}"
    return str(x)


def _f(x: float, fmt: str = ".1f") -> str:
    return "-" if x is None or not math.isfinite(x) else format(x, fmt)


def print_report(report: Report, console: Any) -> None:
    """Tables I and II (rich tables), each view beside the paper's figures."""
    from rich.table import Table
    from rich.text import Text

    t = Table(title=f"Table I: success and min-max across {report.participants} participants",
              show_lines=False)
    for col in ("balls", "view", "success [%]", "max streak", "attempts", "throws",
                "in workspace [%]"):
        t.add_column(Text(col))
    for cond in sorted(report.table1["tracked"]):
        for view, rows in report.table1.items():
            r = rows.get(cond)
            if r is None:
                continue
            t.add_row(str(cond), view,
                      f"{_f(r['success'])} ({_f(r['success_min'])}-{_f(r['success_max'])})",
                      f"{r['max_streak']} ({r['max_streak_min']}-{r['max_streak_max']})",
                      str(r["attempts"]), str(r["throws"]), _f(r.get("in_workspace", math.nan)))
        p = PAPER_TABLE1.get(cond)
        if p is not None:
            t.add_row(str(cond), "paper", f"{p[0]} ({p[1]}-{p[2]})", f"{p[3]} ({p[4]}-{p[5]})",
                      str(p[6]), str(p[7]), "-")
    console.print(t)
    console.print("in workspace: the partners' throws that came down in catch.workspace (the "
                  "truth: their targets; tracked: the flight fits); the rest are drops whatever "
                  "the robot does, so it bounds the success.")
    t2 = Table(title=f"Table II: the partners' throws (± std across {report.participants} "
               "participants, or of all throws pooled)")
    for col in ("setting", "view", "period [s]", "TD variability [m]", "height [m]"):
        t2.add_column(Text(col))
    for row in ("averaged", "pooled"):
        for cond in sorted(report.table2["tracked"]):
            for view, rows2 in report.table2.items():
                r2 = rows2.get(cond, {}).get(row)
                if r2 is None:
                    continue
                t2.add_row(f"{cond} ball ({row})", view,
                           f"{_f(r2['period_mean'], '.2f')} ± {_f(r2['period_std'], '.2f')}",
                           _f(r2["td_variability"], ".3f"),
                           f"{_f(r2['apex_mean'], '.2f')} ± {_f(r2['apex_std'], '.2f')}")
            p2 = PAPER_TABLE2[row].get(cond)
            if p2 is not None:
                t2.add_row(f"{cond} ball ({row})", "paper",
                           f"{_f(p2[0], '.2f')} ± {_f(p2[1], '.2f')}", _f(p2[2], ".3f"),
                           f"{_f(p2[3], '.2f')} ± {_f(p2[4], '.2f')}")
    console.print(t2)


def workspace_of(logs: Sequence[StudyLog]) -> np.ndarray:
    """The catch workspace polygon (V, 2) of the first log's configuration."""
    import yaml

    for g in logs:
        cfg = yaml.safe_load((g.path / "config.yaml").read_text()) or {}
        ws = (cfg.get("catch") or {}).get("workspace")
        if ws:
            return np.array(ws, dtype=float)
    from juggle.config import load_config

    return np.array(load_config().catch.workspace, dtype=float)


def write_report(paths: Sequence[Path], out_dir: Path) -> tuple[Report, dict[str, Any],
                                                                tuple[Path, ...]]:
    """Read the logs at ``paths`` and write ``table.csv``, ``catch_map.png`` (the tracker's
    view) and ``report.json`` to ``out_dir``; returns the report, its JSON data, the files."""
    import json

    from juggle.study.catchmap import plot_catch_map
    from juggle.study.sessions import load_study_log

    logs = [load_study_log(p) for p in paths]
    report = build_report(logs)
    out_dir.mkdir(parents=True, exist_ok=True)
    csv_path = write_csv(logs, out_dir / "table.csv")
    png = plot_catch_map([g.tracked for g in logs], workspace_of(logs),
                         out_dir / "catch_map.png",
                         title=f"catch locations, {report.participants} participants "
                         "(tracker's view)")
    data = report.as_dict() | {"logs": [str(p) for p in paths]}
    js = out_dir / "report.json"
    js.write_text(json.dumps(data, indent=2) + "\n")
    return report, data, (csv_path, png, js)
