"""Which plan is in effect when (the rule the planner and the controller share)."""

from __future__ import annotations

from juggle.planning.schedule import PlanSchedule


class _Plan:
    def __init__(self, name: str, t_start: float) -> None:
        self.name, self.t_start = name, t_start

    def __repr__(self) -> str:
        return self.name


def test_a_plan_takes_over_at_its_start_time_not_before():
    s: PlanSchedule[_Plan] = PlanSchedule()
    assert s.at(0.0) is None  # nothing yet: hold
    a = _Plan("a", 0.1)
    s.add(a)
    assert s.at(0.05) is None and s.at(0.1) is a and s.at(9.0) is a


def test_replans_faster_than_the_latency_queue_up_instead_of_replacing():
    """Replans every 50 ms that start 110 ms after their call: each arrives before the one
    it continues has started. Each takes over at its own start, so the arm moves along the
    chain it was planned on (replacing the waiting one kept the arm at rest)."""
    s: PlanSchedule[_Plan] = PlanSchedule()
    plans = [_Plan(f"p{k}", 0.11 + 0.05 * k) for k in range(4)]
    for p in plans:
        s.add(p)
    assert len(s) == 4
    assert [s.at(0.11 + 0.05 * k + 0.001) for k in range(4)] == plans


def test_a_plan_supersedes_the_waiting_ones_that_start_at_or_after_it():
    s: PlanSchedule[_Plan] = PlanSchedule()
    cold, warm = _Plan("cold", 0.5), _Plan("warm", 0.3)  # a warm replan starts sooner
    s.add(cold)
    s.add(warm)
    assert s.at(0.6) is warm and len(s) == 1


def test_drop_newest_lets_the_superseded_plans_wait_again():
    s: PlanSchedule[_Plan] = PlanSchedule()
    a, b, c = _Plan("a", 0.1), _Plan("b", 0.5), _Plan("c", 0.4)
    s.add(a)
    s.add(b)
    s.add(c)  # supersedes b
    assert s.before_newest_at(0.6) is b and s.at(0.6) is c
    assert s.drop_newest() and s.at(0.6) is b and s.at(0.45) is a
    assert not s.drop_newest()  # once per addition


def test_prune_keeps_the_plan_in_effect_and_what_waits():
    s: PlanSchedule[_Plan] = PlanSchedule(keep=0)
    plans = [_Plan(f"p{k}", float(k)) for k in range(5)]
    for p in plans:
        s.add(p)
    s.prune(2.5)
    assert s.at(2.5) is plans[2] and s.at(4.0) is plans[4] and len(s) == 3
