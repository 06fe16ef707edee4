"""Collision-aware throwing: the other balls' paths, the throws to choose from, the choice."""

import math

import numpy as np
import pytest

from juggle.config.fields import build
from juggle.config.loader import apply_overrides
from juggle.config.schema import Config
from juggle.planning.avoidance import (
    FLIGHT_COST,
    TIMING_SHIFTS,
    AvoidSettings,
    TrafficModel,
    choose,
    descend_time,
    thrown_path,
    traffic,
    variants,
)
from juggle.planning.clearance import BallPath, closest_approach, closest_approaches
from juggle.tracking.ballistics import GRAVITY
from juggle.tracking.phases import Phase
from juggle.tracking.rhythm import PartnerRhythm

CFG = Config()
S = AvoidSettings.from_config(CFG)
TARGET = np.array(CFG.throw.target)
T = CFG.throw.flight_time
RELEASE = np.array([0.5, 0.0, 1.3])


def test_the_settings_come_from_the_config():
    assert S.radius == CFG.balls.radius and S.carry_window == (0.3, 0.5)
    # two radii, 2 sigma of the own path's 1 cm, the margin
    assert S.required(np.array([0.0]))[0] == pytest.approx(0.068 + 0.02 + 0.01)


def test_all_pairs_at_once_agree_with_one_pair_at_a_time():
    rng = np.random.default_rng(3)

    def path():
        t0 = rng.uniform(0, 1)
        return BallPath(t0, rng.normal(size=3), rng.normal(size=3) * 3, t0 + rng.uniform(0, 1))

    a, b = [path() for _ in range(7)], [path() for _ in range(5)]
    d = closest_approaches(a, b)
    for i, pa in enumerate(a):
        for j, pb in enumerate(b):
            assert d[i, j] == pytest.approx(closest_approach(pa, pb)[0], rel=1e-12)
    assert closest_approaches(a, []).shape == (7, 0)


def test_a_thrown_ball_lands_on_its_target_after_the_flight_time():
    path = thrown_path(RELEASE, 2.0, TARGET, T)
    np.testing.assert_allclose(path.position(2.0 + T), TARGET, atol=1e-12)
    np.testing.assert_allclose(path.position(2.0), RELEASE)
    assert path.t_end == pytest.approx(2.0 + T)


def test_descend_time_is_the_later_root():
    # up at 4.9 m/s from z = 1: back through z = 1 after 2 v / g
    assert descend_time(1.0, 4.9, 1.0) == pytest.approx(2 * 4.9 / 9.81, rel=1e-3)
    assert descend_time(0.5, 0.0, 1.0) == 0.0  # never reaches it


def test_the_variants_start_with_the_nominal_throw_and_stay_in_the_window():
    vs = variants(0.4, TARGET, T, S)
    assert vs[0].carry == 0.4 and np.array_equal(vs[0].target, TARGET) and vs[0].cost == 0
    assert vs[0].flight_time == T
    assert {round(v.carry, 3) for v in vs} == {0.3, 0.35, 0.4, 0.45, 0.5}
    offsets = {round(float(np.linalg.norm(v.target - TARGET)), 6) for v in vs}
    assert offsets == {0.0, S.target_tolerance}
    assert {round(v.flight_time, 6) for v in vs} == {
        round(T + d, 6) for d in (-0.1, -0.05, 0, 0.05, 0.1)}
    assert len(vs) == 5 * 5 * 9
    # the same carry and target at another flight time: FLIGHT_COST + the change / 0.1 s more
    base = {(round(v.carry, 6), tuple(np.round(v.target, 6))): v.cost
            for v in vs if v.flight_time == T}
    for v in vs:
        extra = 0.0 if v.flight_time == T else FLIGHT_COST + abs(v.flight_time - T) / 0.1
        assert v.cost == pytest.approx(base[(round(v.carry, 6),
                                             tuple(np.round(v.target, 6)))] + extra)
    # another flight time only where nothing of the nominal one clears
    assert min(v.cost for v in vs if v.flight_time != T) > max(
        v.cost for v in vs if v.flight_time == T)
    # a nominal carry at the window's edge: nothing outside the window
    assert min(v.carry for v in variants(0.3, TARGET, T, S)) == pytest.approx(0.3)


def test_with_nothing_in_the_way_the_nominal_throw_is_kept():
    c = choose(1.0, RELEASE, variants(0.4, TARGET, T, S), [], S)
    assert c.variant.cost == 0 and not c.moved and c.slack == math.inf and c.clear


def _blocker(t_release, at):
    """A ball sitting (momentarily) on the nominal throw's path ``at`` s after its release."""
    p = thrown_path(RELEASE, t_release, TARGET, T).position(t_release + at)
    return BallPath(t_release + at - 0.05, p, np.zeros(3), t_release + at + 0.05)


def test_a_ball_on_the_nominal_path_moves_the_throw_by_the_least_change():
    t_catch = 1.0
    blocker = _blocker(t_catch + 0.4, 0.7)  # near the partner's end of the nominal flight
    c = choose(t_catch, RELEASE, variants(0.4, TARGET, T, S), [blocker], S)
    assert c.nominal_slack < 0 <= c.slack
    assert c.moved
    # nothing cheaper is clear
    costs = [v.cost for v in variants(0.4, TARGET, T, S) if v.cost < c.variant.cost]
    for v in variants(0.4, TARGET, T, S):
        if v.cost < c.variant.cost:
            alone = choose(t_catch, RELEASE, [v], [blocker], S)
            assert not alone.clear
    assert costs  # the nominal one at least


def test_with_no_clear_throw_the_one_with_the_most_room_is_made():
    vs = variants(0.4, TARGET, T, S)
    wall = []  # a ball on every throw's path, half a second after its release
    for v in vs:
        path = thrown_path(RELEASE, 1.0 + v.carry, v.target, v.flight_time)
        t = 1.0 + v.carry + 0.5
        wall.append(BallPath(t - 0.05, path.position(t), np.zeros(3), t + 0.05))
    c = choose(1.0, RELEASE, vs, wall, S)
    assert not c.clear
    each = [choose(1.0, RELEASE, [v], wall, S).slack for v in vs]
    assert c.slack == pytest.approx(max(each))


def _ball(ident, phase, p, v, std=0.0, since=0.0):
    return (ident, phase, since, np.asarray(p, float), np.asarray(v, float), std)


def test_traffic_is_every_other_ball_in_flight_until_it_comes_down():
    balls = [
        _ball(1, Phase.FLIGHT_TO_ROBOT, [0.5, 0.0, 1.5], [0, 0, 0], 0.004),  # the one caught
        _ball(2, Phase.FLIGHT_TO_ROBOT, [0.6, 0.1, 1.5], [0, 0, 1.0], 0.003),
        _ball(3, Phase.FLIGHT_TO_HUMAN, [1.0, 0.5, 1.2], [1, 0, 2.0]),
        _ball(4, Phase.HELD_BY_HUMAN, [1.3, 0.7, 1.0], [0, 0, 0]),
        _ball(5, Phase.FLIGHT_TO_ROBOT, [np.nan, 0, 1], [0, 0, 0]),
    ]
    paths = traffic(10.0, balls, 1, None, 1.0, 2.0)
    assert [p.p0[0] for p in paths] == [0.6, 1.0]
    assert paths[0].std == 0.003
    assert paths[0].t_end == pytest.approx(10.0 + descend_time(1.5, 1.0, 1.0))
    assert all(p.t0 == 10.0 for p in paths) and not any(p.predicted for p in paths)
    assert traffic(10.0, balls, 1, None, 1.0, 0.1)[0].t_end == pytest.approx(10.1)


def test_traffic_adds_the_partners_next_throws():
    rhythm = PartnerRhythm()
    v0 = np.array([-1.0, -0.5, 4.4])
    for t0 in (1.0, 2.0, 3.0):  # observed 0.1 s after each launch
        dt = 0.1
        rhythm.observe(t0 + dt, [(Phase.FLIGHT_TO_ROBOT, t0, TARGET + v0 * dt
                                  + 0.5 * GRAVITY * dt * dt, v0 + GRAVITY * dt)])
    paths = traffic(3.5, [], None, rhythm, 1.0, 1.0, 0.02)  # the next launch at 4.0
    assert len(paths) == len(TIMING_SHIFTS) * len(rhythm.launches)
    assert all(p.std == 0.02 for p in paths)
    sigma = rhythm.beat()[1]
    assert sorted({round(p.t0, 6) for p in paths}) == pytest.approx(
        [4.0 + k * sigma for k in TIMING_SHIFTS])
    np.testing.assert_allclose(paths[0].p0, TARGET, atol=1e-9)
    assert all(p.predicted for p in paths)  # throws not made yet


def test_the_partners_next_throw_follows_every_throw_the_rhythm_keeps():
    """Each predicted launch takes the paths of all the throws in the rhythm's window (not
    just the last few), each with planner.avoid_partner_std."""
    rhythm = PartnerRhythm(window=4)
    for k, t0 in enumerate((1.0, 2.0, 3.0, 4.0, 5.0, 6.0)):
        v0 = np.array([-1.0, -0.5 + 0.2 * k, 4.4])
        dt = 0.1
        rhythm.observe(t0 + dt, [(Phase.FLIGHT_TO_ROBOT, t0, TARGET + v0 * dt
                                  + 0.5 * GRAVITY * dt * dt, v0 + GRAVITY * dt)])
    paths = traffic(6.5, [], None, rhythm, 1.0, 1.0, 0.03)  # the next launch at 7.0
    assert len(rhythm.launches) == 4
    directions = sorted({round(float(p.v0[1]), 6) for p in paths})
    assert directions == pytest.approx([-0.5 + 0.2 * k for k in (2, 3, 4, 5)], abs=1e-6)
    assert {p.std for p in paths} == {0.03}
    m = TrafficModel(build(Config, apply_overrides({}, ["planner.avoid_partner_std=0.05"])))
    assert m.partner_std == 0.05



def test_the_traffic_model_reaches_past_the_landing_of_the_throw():
    m = TrafficModel(CFG)
    assert m.after == pytest.approx(0.5 + T)
    ball = [_ball(2, Phase.FLIGHT_TO_ROBOT, [0.6, 0.1, 3.5], [0, 0, 8.0])]
    (p,) = m.others(1.0, ball, None, 1.4)
    assert p.t_end == pytest.approx(1.0 + 0.4 + m.after)  # cut at the horizon
    assert m.rhythm is not None
    off = TrafficModel(build(Config, apply_overrides({}, ["planner.avoid_partner=false"])))
    assert not off.phantoms and off.rhythm is not None  # the beat cycle still reads it
    neither = TrafficModel(build(Config, apply_overrides(
        {}, ["planner.avoid_partner=false", "planner.beat_cycle=false"])))
    assert neither.rhythm is None


def test_the_choice_scores_each_throw_as_its_own_path_would():
    """choose() builds the variants' paths all at once; each one's slack is that of
    thrown_path's path through slacks()."""
    from juggle.planning.avoidance import slacks

    vs = variants(0.4, TARGET, T, S)
    others = [_blocker(1.4, 0.7), _blocker(1.35, 0.2)]
    each = slacks([thrown_path(RELEASE, 1.0 + v.carry, v.target, v.flight_time) for v in vs],
                  others, S)
    c = choose(1.0, RELEASE, vs, others, S)
    assert c.nominal_slack == pytest.approx(each[0])
    assert c.slack == pytest.approx(each[vs.index(c.variant)])


def test_scoring_the_other_flight_times_only_when_needed_changes_no_choice():
    """choose() scores the variants of another flight time only when none of the nominal
    one's clears; the choice is the one scoring all of them would make."""
    from juggle.planning.avoidance import slacks

    rng = np.random.default_rng(11)
    vs = variants(0.4, TARGET, T, S)
    paths = [thrown_path(RELEASE, 1.0 + v.carry, v.target, v.flight_time) for v in vs]
    kinds = set()
    for _ in range(40):
        others = [_blocker(1.0 + rng.uniform(0.3, 0.5), rng.uniform(0.1, 0.8))
                  for _ in range(rng.integers(1, 12))]
        each = slacks(paths, others, S)
        clear = [i for i in range(len(vs)) if each[i] >= 0]
        want = (min(clear, key=lambda i: (vs[i].cost, -each[i])) if clear
                else int(np.argmax(each)))
        c = choose(1.0, RELEASE, vs, others, S)
        assert c.variant is vs[want] and c.slack == pytest.approx(each[want])
        kinds.add("none" if not clear else "band" if vs[want].flight_time != T else "nominal")
    assert kinds == {"none", "band", "nominal"}  # every branch taken


def test_the_traffic_model_gives_the_beat_without_avoidance_and_nothing_else():
    """planner.beat_cycle with avoidance off: the prediction gains the partner's period and
    no other balls (the plans are the paper's but for the cycle's timing)."""
    from juggle.planning.online import Prediction

    cfg = build(Config, apply_overrides({}, ["planner.avoid_collisions=false"]))
    assert TrafficModel.wanted(cfg)
    m = TrafficModel(cfg)
    v0 = np.array([-1.0, -0.5, 4.4])
    flying = [_ball(9, Phase.FLIGHT_TO_ROBOT, [0.6, 0.1, 1.5], [0, 0, 1.0])]
    p = None
    for t0 in (1.0, 1.8, 2.6):  # every 0.8 s, each seen 0.1 s after its launch
        dt = 0.1
        ball = _ball(5, Phase.FLIGHT_TO_ROBOT, TARGET + v0 * dt + 0.5 * GRAVITY * dt * dt,
                     v0 + GRAVITY * dt, since=t0)
        p = m.update(t0 + dt, [ball, *flying], Prediction(1, t0 + 1.0, RELEASE))
    assert p.beat == pytest.approx(0.8) and p.others == ()
    neither = build(Config, apply_overrides({}, ["planner.avoid_collisions=false",
                                                 "planner.beat_cycle=false"]))
    assert not TrafficModel.wanted(neither)
    on = TrafficModel(build(Config, apply_overrides({}, ["planner.beat_cycle=false"])))
    q = on.update(1.1, flying, Prediction(1, 2.0, RELEASE))
    assert q.beat is None and len(q.others) == 1


def test_the_prediction_carries_its_own_balls_path_apart_from_the_others():
    """The selected ball is not among the others (it is the one the plan catches) but comes
    as ``own`` (a throw replanned in the carry must keep clear of it); none without
    avoidance or when it is not in flight."""
    from juggle.planning.online import Prediction

    m = TrafficModel(CFG)
    mine = _ball(3, Phase.FLIGHT_TO_ROBOT, [0.9, 0.3, 1.8], [-1.0, -0.5, 0.5])
    other = _ball(9, Phase.FLIGHT_TO_HUMAN, [0.6, 0.1, 1.5], [0.5, 0.3, 3.0])
    p = m.update(1.0, [mine, other], Prediction(3, 1.6, RELEASE))
    assert len([o for o in p.others if not o.predicted]) == 1
    assert p.own is not None and not p.own.predicted
    np.testing.assert_allclose(p.own.p0, [0.9, 0.3, 1.8])
    np.testing.assert_allclose(p.own.v0, [-1.0, -0.5, 0.5])
    assert p.own.t0 == 1.0 and p.own.t_end > 1.0
    held = _ball(3, Phase.HELD_BY_HUMAN, [1.3, 0.7, 1.0], [0.0, 0.0, 0.0])
    assert m.update(1.1, [held, other], Prediction(3, 1.6, RELEASE)).own is None
    off = TrafficModel(build(Config, apply_overrides({}, ["planner.avoid_collisions=false"])))
    assert off.update(1.0, [mine, other], Prediction(3, 1.6, RELEASE)).own is None
