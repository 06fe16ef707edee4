"""Library values to channel records and back: frames, tracker outputs, events, plans, throws.

Round trips use real library values (a tracker on a synthetic cascade, a trajectory on the
planner's own grid) and go through the bytes a ring or a log file would hold.
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from juggle.config import load_config
from juggle.planning.grid import GridShape, make_grid
from juggle.planning.trajectory import NS, JointTrajectory, transition
from juggle.runtime import codec
from juggle.runtime.records import (
    BALLS,
    EVENT,
    FRAME,
    MAX_MARKERS,
    MAX_TRACKS,
    THROW,
    max_knots,
    plan_dtype,
    untext,
)
from juggle.sim.truth import SUCCESS, ThrowRecord
from juggle.tracking import Phase, Tracker
from juggle.tracking.ballistics import Touchdown
from juggle.tracking.events import CAUSES, BallState, FlightSummary, PhaseEvent, TrackerOutput
from juggle.tracking.synthetic import cascade, frames

CFG = load_config()


def staging(dtype):
    """A writer's staging record (shape (1,), as in juggle.ipc)."""
    return np.zeros(1, dtype=dtype)


def wire(rec):
    """The record a reader gets back: through raw bytes, one np.void."""
    return np.frombuffer(rec.tobytes(), dtype=rec.dtype).copy()[0]


# -- phases ----------------------------------------------------------------------------------


def test_phase_codes_round_trip():
    for p in (*Phase, None):
        assert codec.phase_of(codec.phase_code(p)) is p
    assert codec.phase_code(None) == -1
    assert sorted(codec.phase_code(p) for p in Phase) == list(range(len(Phase)))


# -- frames ----------------------------------------------------------------------------------


def test_frame_round_trip(rng):
    markers = rng.normal(size=(5, 3))
    markers[2] = np.nan  # a NaN row travels as it is (the tracker rejects it)
    rec = staging(FRAME)
    codec.encode_frame(rec, 1.25, markers)
    back = wire(rec)
    assert back["t_frame"] == 1.25 and back["n"] == 5
    np.testing.assert_array_equal(codec.frame_markers(back), markers)
    assert np.isnan(back["markers"][5:]).all()


def test_frame_beyond_max_markers_keeps_the_first(rng):
    markers = rng.normal(size=(MAX_MARKERS + 7, 3))
    rec = staging(FRAME)
    codec.encode_frame(rec, 0.0, markers)
    assert rec["n"][0] == MAX_MARKERS
    np.testing.assert_array_equal(codec.frame_markers(rec[0]), markers[:MAX_MARKERS])


def test_frame_reuse_clears_the_previous_markers(rng):
    rec = staging(FRAME)
    codec.encode_frame(rec, 0.0, rng.normal(size=(10, 3)))
    codec.encode_frame(rec, 0.01, np.zeros((0, 3)))
    assert rec["n"][0] == 0 and np.isnan(rec["markers"]).all()
    assert codec.frame_markers(rec[0]).shape == (0, 3)
    codec.encode_frame(rec, 0.02, [1.0, 2.0, 3.0])  # one marker, flat
    np.testing.assert_array_equal(codec.frame_markers(rec[0]), [[1.0, 2.0, 3.0]])


def test_frame_markers_clips_a_bad_count():
    rec = staging(FRAME)
    codec.encode_frame(rec, 0.0, np.ones((4, 3)))
    rec["n"] = 10_000
    assert codec.frame_markers(rec[0]).shape == (MAX_MARKERS, 3)
    rec["n"] = -3
    assert codec.frame_markers(rec[0]).shape == (0, 3)


# -- tracker outputs -------------------------------------------------------------------------


@pytest.fixture(scope="module")
def tracked():
    """Frames and tracker outputs of a 2-ball cascade (one cycle, noisy, with ghosts)."""
    rng = np.random.default_rng(7)
    scene = cascade(CFG, rng, 2, cycles=1, rate_hz=100.0)
    fr = frames(scene, rng, CFG.mocap.noise_std, ghosts=0.05, nan_rows=0.02)
    tracker = Tracker.from_config(CFG)
    outs = [tracker.step(t, z, scene.funnel[i]) for i, (t, z) in enumerate(fr)]
    return scene, fr, outs


def test_the_tracker_run_has_what_the_codec_needs(tracked):
    _, _, outs = tracked
    assert max(len(o.balls) for o in outs) == 2
    assert any(o.selected_touchdown is not None for o in outs)
    events = [e for o in outs for e in o.events]
    assert any(e.flight is not None and e.flight.touchdown is not None for e in events)
    assert any(e.old is None for e in events)


def check_balls(back, out, frame_seq, funnel):
    assert back["t_frame"] == out.t and back["frame_seq"] == frame_seq
    assert bool(back["accepted"]) == out.accepted
    if funnel is None:
        assert np.isnan(back["funnel"]).all()
    else:
        np.testing.assert_array_equal(back["funnel"], funnel)
    n = len(out.balls)
    assert back["n"] == n
    for i, b in enumerate(out.balls):
        assert back["id"][i] == b.id
        assert codec.phase_of(int(back["phase"][i])) is b.phase
        np.testing.assert_array_equal(back["pos"][i], b.position)
        np.testing.assert_array_equal(back["vel"][i], b.velocity)
    assert (back["id"][n:] == -1).all() and (back["phase"][n:] == -1).all()
    assert np.isnan(back["pos"][n:]).all() and np.isnan(back["vel"][n:]).all()
    assert back["selected"] == (-1 if out.selected is None else out.selected)
    td = out.selected_touchdown
    assert bool(back["has_td"]) == (td is not None)
    if td is None:
        assert np.isnan(back["td_t"]) and np.isnan(back["td_pos"]).all()
    else:
        assert back["td_t"] == td.t and back["td_std_t"] == td.std_t
        np.testing.assert_array_equal(back["td_pos"], td.position)
        np.testing.assert_array_equal(back["td_vel"], td.velocity)
        np.testing.assert_array_equal(back["td_std_xy"], td.std_xy)


def test_tracker_outputs_round_trip_through_one_reused_record(tracked):
    scene, _, outs = tracked
    rec = staging(BALLS)  # reused for every output, as the tracking process does
    for i, out in enumerate(outs):
        funnel = None if i % 7 == 0 else scene.funnel[i]
        codec.encode_balls(rec, out, i + 1, funnel)
        back = wire(rec)
        check_balls(back, out, i + 1, funnel)
        pred = codec.prediction_of(back)
        if out.selected is None or out.selected_touchdown is None:
            assert pred is None
        else:
            td = out.selected_touchdown
            assert pred is not None and pred.ball == out.selected and pred.t == td.t
            np.testing.assert_array_equal(pred.point, td.position)
            assert pred.velocity is not None
            np.testing.assert_array_equal(pred.velocity, td.velocity)


def _ball(i):
    return BallState(i, Phase.FLIGHT_TO_ROBOT, 0.0, True, np.full(3, float(i)), np.ones(3),
                     np.full(3, 0.001), 0.0, None)


def test_beyond_max_tracks_the_first_balls_are_kept():
    balls = tuple(_ball(i) for i in range(MAX_TRACKS + 3))
    out = TrackerOutput(2.0, True, balls, (), 3, None)
    rec = staging(BALLS)
    codec.encode_balls(rec, out, 9, None)
    assert rec["n"][0] == MAX_TRACKS
    assert rec["id"][0].tolist() == list(range(MAX_TRACKS))
    assert codec.prediction_of(rec[0]) is None  # selected, but no touchdown


def test_a_rejected_frame_is_marked():
    out = TrackerOutput(2.0, False, (), (), None, None)
    rec = staging(BALLS)
    codec.encode_balls(rec, out, 1, np.zeros(3))
    assert not rec["accepted"][0] and rec["n"][0] == 0 and rec["selected"][0] == -1


# -- events ----------------------------------------------------------------------------------


def assert_same_event(a: PhaseEvent, b: PhaseEvent):
    assert (a.t, a.track, a.old, a.new, a.cause) == (b.t, b.track, b.old, b.new, b.cause)
    assert (a.flight is None) == (b.flight is None)
    if a.flight is None or b.flight is None:
        return
    fa, fb = a.flight, b.flight
    assert (fa.t_start, fa.t_end, fa.apex_z, fa.samples) == (fb.t_start, fb.t_end, fb.apex_z,
                                                             fb.samples)
    np.testing.assert_array_equal(fa.origin, fb.origin)
    np.testing.assert_array_equal(fa.velocity, fb.velocity)
    assert (fa.touchdown is None) == (fb.touchdown is None)
    if fa.touchdown is not None and fb.touchdown is not None:
        ta, tb = fa.touchdown, fb.touchdown
        assert (ta.t, ta.std_t) == (tb.t, tb.std_t)
        for x, y in ((ta.position, tb.position), (ta.velocity, tb.velocity),
                     (ta.std_xy, tb.std_xy)):
            np.testing.assert_array_equal(x, y)


def test_tracker_events_round_trip(tracked):
    _, _, outs = tracked
    events = [e for o in outs for e in o.events]
    assert len(events) >= 6
    rec = staging(EVENT)
    for e in events:
        codec.encode_event(rec, e)
        back = codec.decode_event(wire(rec))
        assert_same_event(back, e)
        assert isinstance(back.t, float) and isinstance(back.track, int)
        if back.flight is not None:
            assert back.flight.origin.shape == (3,)
            if back.flight.touchdown is not None:
                td = back.flight.touchdown
                assert td.position.shape == td.velocity.shape == (3,)
                assert td.std_xy.shape == (2,)


def test_an_event_without_flight_after_one_with_flight():
    td = Touchdown(1.5, np.array([0.4, 0.1, 0.9]), np.array([0.1, 0.2, -4.0]),
                   np.array([0.01, 0.02]), 0.003)
    flight = FlightSummary(0.6, 1.5, np.array([1.0, 0.0, 1.0]), np.array([-1.0, 0.0, 5.0]),
                           2.2, td, 80)
    rec = staging(EVENT)
    codec.encode_event(rec, PhaseEvent(1.5, 3, Phase.FLIGHT_TO_ROBOT, Phase.HELD_BY_ROBOT,
                                       None, flight))
    plain = PhaseEvent(2.0, 3, Phase.HELD_BY_ROBOT, None, "lost")
    codec.encode_event(rec, plain)
    back = wire(rec)
    assert_same_event(codec.decode_event(back), plain)
    # the unused flight fields do not keep the previous event's values (the log shows them)
    for name in ("f_t_start", "f_t_end", "f_origin", "f_velocity", "f_apex_z", "f_td",
                 "f_td_std_t"):
        assert np.isnan(back[name]).all(), name
    assert back["f_samples"] == -1 and not back["f_has_td"]
    codec.encode_event(rec, PhaseEvent(1.5, 3, Phase.FLIGHT_TO_ROBOT, Phase.HELD_BY_ROBOT,
                                       None, flight))
    no_td = PhaseEvent(2.5, 4, Phase.FLIGHT_TO_HUMAN, Phase.FELL_TO_GROUND, CAUSES[0],
                       FlightSummary(2.0, 2.5, np.zeros(3), np.ones(3), 1.9, None, 12))
    codec.encode_event(rec, no_td)
    back = wire(rec)
    assert_same_event(codec.decode_event(back), no_td)
    assert np.isnan(back["f_td"]).all() and np.isnan(back["f_td_std_t"])


def test_a_long_cause_is_cut_to_the_field():
    cause = "x" * 40
    rec = staging(EVENT)
    codec.encode_event(rec, PhaseEvent(0.0, 1, None, Phase.HELD_BY_HUMAN, cause))
    assert codec.decode_event(wire(rec)).cause == cause[:24]


finite = st.floats(-1e3, 1e3, allow_nan=False)
vec = st.lists(finite, min_size=3, max_size=3).map(np.array)
touchdowns = st.builds(Touchdown, finite, vec, vec,
                       st.lists(finite, min_size=2, max_size=2).map(np.array), finite)
flights = st.builds(FlightSummary, finite, finite, vec, vec, finite,
                    st.none() | touchdowns, st.integers(0, 10_000))
phases = st.none() | st.sampled_from(list(Phase))
events = st.builds(PhaseEvent, finite, st.integers(-1, 2**31 - 1), phases, phases,
                   st.none() | st.sampled_from(CAUSES), st.none() | flights)


@settings(max_examples=60, deadline=None)
@given(st.lists(events, min_size=1, max_size=4))
def test_any_event_sequence_round_trips_through_one_record(evs):
    rec = staging(EVENT)
    for e in evs:
        codec.encode_event(rec, e)
        assert_same_event(codec.decode_event(wire(rec)), e)


# -- plans -----------------------------------------------------------------------------------


def config_trajectory(rng, t0=3.0, shape=None):
    """A consistent trajectory on the planner's grid: integrated from random jerks."""
    p = CFG.planner
    shape = shape or GridShape(p.n_approach, p.n_carry, p.n_recovery, p.n_cone)
    grid = make_grid(shape, t0, t0 + 0.5, carry=0.3, recovery=0.6, cone_time=0.05)
    jerks = rng.normal(scale=50.0, size=(len(grid.h), 4))
    states = np.empty((len(grid.knots), NS))
    states[0] = np.concatenate([rng.uniform(-1, 1, 4), np.zeros(8)])
    for k, h in enumerate(grid.h):
        a, b = transition(float(h))
        states[k + 1] = a @ states[k] + b @ jerks[k]
    return JointTrajectory(grid.knots, states, jerks, grid.t_catch, grid.t_release)


def test_plan_record_fits_the_planner_grid(rng):
    traj = config_trajectory(rng)
    assert len(traj.knots) == max_knots(CFG)


def test_plan_round_trip(rng):
    traj = config_trajectory(rng)
    rec = staging(plan_dtype(max_knots(CFG)))
    codec.encode_plan(rec, traj)
    back = codec.decode_plan(wire(rec))
    np.testing.assert_array_equal(back.knots, traj.knots)
    np.testing.assert_array_equal(back.states, traj.states)
    np.testing.assert_array_equal(back.jerks, traj.jerks)
    assert (back.t_catch, back.t_release) == (traj.t_catch, traj.t_release)
    for t in np.linspace(traj.t_start - 0.1, traj.t_end + 0.1, 37):
        for x, y in zip(back.sample(float(t)), traj.sample(float(t)), strict=True):
            np.testing.assert_array_equal(x, y)


def test_a_shorter_plan_in_a_larger_record_and_reuse(rng):
    rec = staging(plan_dtype(max_knots(CFG)))
    codec.encode_plan(rec, config_trajectory(rng))
    short = config_trajectory(rng, shape=GridShape(3, 2, 3, 1))
    codec.encode_plan(rec, short)
    k = len(short.knots)
    assert rec["n"][0] == k
    assert np.isnan(rec["knots"][0][k:]).all() and np.isnan(rec["states"][0][k:]).all()
    assert np.isnan(rec["jerks"][0][k - 1:]).all()
    back = codec.decode_plan(wire(rec))
    np.testing.assert_array_equal(back.states, short.states)


def test_a_plan_too_long_for_the_record_is_refused(rng):
    traj = config_trajectory(rng)
    rec = staging(plan_dtype(len(traj.knots) - 1))
    with pytest.raises(ValueError, match="does not fit"):
        codec.encode_plan(rec, traj)


@pytest.mark.parametrize("damage", ["n_small", "n_large", "nan_knot", "not_increasing"])
def test_malformed_plan_records_are_refused(rng, damage):
    rec = staging(plan_dtype(max_knots(CFG)))
    codec.encode_plan(rec, config_trajectory(rng))
    if damage == "n_small":
        rec["n"] = 1
    elif damage == "n_large":
        rec["n"] = max_knots(CFG) + 1
    elif damage == "nan_knot":
        rec["knots"][0][4] = np.nan
    else:
        rec["knots"][0][5] = rec["knots"][0][4]
    with pytest.raises(ValueError, match="plan record"):
        codec.decode_plan(wire(rec))


# -- throws ----------------------------------------------------------------------------------


def test_a_decided_throw():
    r = ThrowRecord(4, 10.5, 2, np.array([0.5, 0.1, 0.95]), 11.4, t_caught=11.41,
                    outcome=SUCCESS, t_end=12.9)
    rec = staging(THROW)
    codec.encode_throw(rec, r)
    back = wire(rec)
    assert (back["index"], back["t_throw"], back["ball"]) == (4, 10.5, 2)
    np.testing.assert_array_equal(back["target"], r.target)
    assert back["t_target"] == 11.4 and bool(back["caught"]) and not bool(back["collided"])
    assert back["t_caught"] == 11.41 and back["t_end"] == 12.9
    assert untext(back["outcome"]) == SUCCESS


def test_an_open_throw_has_nan_times_and_no_outcome():
    r = ThrowRecord(0, 1.0, 0, np.zeros(3), 2.0, collided=True)
    rec = staging(THROW)
    codec.encode_throw(rec, r)
    back = wire(rec)
    assert not bool(back["caught"]) and bool(back["collided"])
    assert math.isnan(back["t_caught"]) and math.isnan(back["t_end"])
    assert untext(back["outcome"]) == ""


def test_a_long_outcome_is_cut():
    r = ThrowRecord(0, 1.0, 0, np.zeros(3), 2.0, outcome="o" * 50, t_end=3.0)
    rec = staging(THROW)
    codec.encode_throw(rec, r)
    assert untext(wire(rec)["outcome"]) == "o" * 24


def test_the_next_balls_touchdown_from_a_record_is_the_sessions():
    """The planning process (and the replay) read the next ball's touchdown time from the
    ``balls`` record exactly as the lockstep session computes it from the tracker's states."""
    from juggle.planning.carry import next_touchdown
    from juggle.tracking.ballistics import Touchdown
    from juggle.tracking.selection import Workspace

    ws = Workspace(np.array([[0.0, -1.0], [1.0, -1.0], [1.0, 1.0], [0.0, 1.0]]))

    def flying(i, z, vx):
        return BallState(i, Phase.FLIGHT_TO_ROBOT, 0.0, True, np.array([0.5, 0.0, z]),
                         np.array([vx, 0.0, 0.0]), np.full(3, 0.001), 0.0, None)

    held = BallState(9, Phase.HELD_BY_HUMAN, 0.0, True, np.array([0.5, 0.0, 3.0]), np.zeros(3),
                     np.full(3, 0.001), 0.0, None)
    balls = (flying(1, 1.3, 0.0), flying(2, 1.6, 0.0), flying(3, 1.2, 9.0), held)
    td = Touchdown(2.5, np.array([0.5, 0.0, 1.0]), np.zeros(3), np.zeros(2), 0.01)
    out = TrackerOutput(2.0, True, balls, (), 1, td)
    rec = staging(BALLS)
    codec.encode_balls(rec, out, 4, None)
    pred = codec.prediction_of(rec, 1.0, ws)
    expect = next_touchdown([(b.id, b.position, b.velocity) for b in balls[:3]], 1, 2.0, 1.0,
                            ws)
    assert pred is not None and pred.next_t == expect
    assert expect == pytest.approx(2.0 + np.sqrt(2 * 0.6 / 9.81))  # ball 2 (3 lands outside)
    assert codec.prediction_of(rec[0]).next_t is None  # without the plane and the workspace
