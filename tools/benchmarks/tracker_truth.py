"""The tracker's view of a trial against the simulation's ground truth (issue 16).

Two lockstep sessions of ``JUGGLE_BENCH_TT_THROWS`` (default 300) partner throws, 3 balls,
default configuration: the scripted partner (``scripted_``) and the human-like one
(``human_``, participant 1, ``partner.model: human`` without the trial protocol), each through
``juggle sim --json``. From each summary's ``tracker_agreement``
(:func:`juggle.study.agreement.agreement`): how many throws the tracker counted against the
truth, its success rate against the truth's, and the share of throws whose outcome (success,
or a compatible failure cause) it got right.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

THROWS = int(os.environ.get("JUGGLE_BENCH_TT_THROWS", "300"))
REPO = Path(__file__).resolve().parents[2]
PARTNERS = {"scripted": [], "human": ["--set", "partner.model=human",
                                      "--set", "partner.participant=1"]}

_PER = {
    "count_error": "|tracked - truth| throws / truth throws (target <= 0.01)",
    "success_gap_points": "|tracked - truth| success rate per throw [points] (target <= 1)",
    "outcome_agreement": "matched throws whose outcome the tracker got right (target >= 0.95)",
    "truth_throws": "decided throws (ground truth)",
    "truth_success_rate": "the truth's success rate per throw",
}
DESCRIPTION = {f"{p}_{k}": v for p in PARTNERS for k, v in _PER.items()}


def run() -> dict[str, float]:
    out: dict[str, float] = {}
    for name, extra in PARTNERS.items():
        with tempfile.TemporaryDirectory() as tmp:
            proc = subprocess.run(
                [sys.executable, "-m", "juggle.cli.main", "sim", "--throws", str(THROWS),
                 "--json", "--set", f"logging.dir={tmp}", *extra],
                capture_output=True, text=True, cwd=REPO, timeout=3600)
        if proc.returncode != 0:
            raise RuntimeError(f"juggle sim ({name}) failed: {proc.stderr[-500:]}")
        a = json.loads(proc.stdout)["tracker_agreement"]
        out[f"{name}_count_error"] = float(a["count_error"])
        out[f"{name}_success_gap_points"] = 100.0 * abs(a["tracked_success_rate"]
                                                        - a["truth_success_rate"])
        out[f"{name}_outcome_agreement"] = float(a["outcome_agreement"])
        out[f"{name}_truth_throws"] = float(a["truth_throws"])
        out[f"{name}_truth_success_rate"] = float(a["truth_success_rate"])
        for d in a["disagreements"][:10]:
            print(f"tracker_truth {name}: t={d[0]} truth {d[1]} tracker {d[2]}",
                  file=sys.stderr)
    return out
