"""How far the tracker's view of a trial agrees with a simulation's ground truth.

A lab has only the tracker; in simulation both exist, so the tracker's trial metrics can be
checked throw by throw. Each ground-truth throw (its takeoff time) is matched with the
tracker's cycle that started nearest to it within :data:`MATCH_WINDOW`; a matched pair agrees
on the outcome when both say success, or both say failure for a compatible cause
(:data:`COMPATIBLE`: the tracker cannot see a ball-ball collision or a plan that was never
found, only where the ball fell).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from juggle.tracking.metrics import Cycle

MATCH_WINDOW = 0.15  # [s] between a throw's takeoff and the tracker's cycle start
_ROBOT_SIDE = frozenset({"missed_catch", "outside_workspace", "bounced_out", "lost",
                         "returned_uncaught"})
# ground-truth cause -> the tracker causes that describe the same fall
COMPATIBLE: dict[str, frozenset[str]] = {
    "missed_catch": _ROBOT_SIDE,
    "no_feasible_plan": _ROBOT_SIDE,
    "ball_collision": _ROBOT_SIDE | {"partner_missed"},
    "outside_workspace": frozenset({"outside_workspace", "missed_catch", "lost"}),
    "bounced_out": frozenset({"bounced_out", "partner_missed", "missed_catch", "lost"}),
    "throw_missed": frozenset({"partner_missed", "bounced_out", "lost"}),
    "dropped_by_partner": frozenset({"dropped_by_partner", "lost"}),
    "stuck": _ROBOT_SIDE,
}


@dataclass(frozen=True)
class Agreement:
    """Counts and rates of the comparison (rates in [0, 1]; success rates per throw)."""

    truth_throws: int
    tracked_throws: int
    matched: int
    truth_success_rate: float
    tracked_success_rate: float
    outcome_agreement: float  # of the matched throws
    disagreements: tuple[tuple[float, str, str], ...]  # (t, truth outcome, tracker outcome)

    @property
    def count_error(self) -> float:
        """|tracked - truth| / truth throws."""
        return abs(self.tracked_throws - self.truth_throws) / max(self.truth_throws, 1)

    def as_dict(self) -> dict[str, object]:
        return {"truth_throws": self.truth_throws, "tracked_throws": self.tracked_throws,
                "matched": self.matched, "count_error": round(self.count_error, 4),
                "truth_success_rate": round(self.truth_success_rate, 4),
                "tracked_success_rate": round(self.tracked_success_rate, 4),
                "outcome_agreement": round(self.outcome_agreement, 4),
                "disagreements": [list(d) for d in self.disagreements[:20]]}


def agreement(truth: Iterable[dict], cycles: Sequence[Cycle]) -> Agreement:
    """Compare ground-truth throw records (``t``, ``outcome``; decided ones) with the
    tracker's cycles."""
    gt = sorted((r for r in truth if r.get("outcome") is not None), key=lambda r: r["t"])
    free = sorted(cycles, key=lambda c: c.t_start)
    used = [False] * len(free)
    pairs = []
    for r in gt:
        best, gap = None, MATCH_WINDOW
        for i, c in enumerate(free):
            d = abs(c.t_start - float(r["t"]))
            if not used[i] and d <= gap:
                best, gap = i, d
        if best is not None:
            used[best] = True
            pairs.append((r, free[best]))
    agree, bad = 0, []
    for r, c in pairs:
        truth_ok = r["outcome"] == "success"
        if truth_ok:
            same = c.success
        else:
            same = not c.success and (c.cause or "") in COMPATIBLE.get(r["outcome"], frozenset())
        if same:
            agree += 1
        else:
            bad.append((round(float(r["t"]), 3), str(r["outcome"]),
                        "success" if c.success else str(c.cause)))
    n_gt = len(gt)
    return Agreement(
        n_gt, len(free), len(pairs),
        sum(r["outcome"] == "success" for r in gt) / n_gt if n_gt else float("nan"),
        sum(c.success for c in free) / len(free) if free else float("nan"),
        agree / len(pairs) if pairs else float("nan"), tuple(bad))
