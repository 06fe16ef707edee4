"""The tracker end to end on synthetic takes: identities, phases, selection and bad input."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.optimize import linear_sum_assignment

from juggle.config import load_config
from juggle.tracking import Phase, Tracker
from juggle.tracking.synthetic import cascade, frames, integrate_flight

CFG = load_config()


def run(scene, frame_list):
    """Feed frames; return the outputs and every (frame, track id -> true ball) identity."""
    tracker = Tracker.from_config(CFG)
    outputs, owners, swaps = [], {}, []
    for i, (t, z) in enumerate(frame_list):
        out = tracker.step(t, z, None if scene.funnel is None else scene.funnel[i])
        outputs.append(out)
        if out.balls:
            est = np.array([b.position for b in out.balls])
            truth = scene.balls[:, i]
            d = np.linalg.norm(est[:, None] - truth[None], axis=2)
            d = np.where(np.isfinite(d), d, 1e6)
            rows, cols = linear_sum_assignment(d)
            for r, c in zip(rows, cols, strict=True):
                if d[r, c] > 0.15:
                    continue
                tid = out.balls[r].id
                if owners.setdefault(tid, c) != c:
                    swaps.append((t, tid, owners[tid], c))
                    owners[tid] = c
    return tracker, outputs, owners, swaps


def transitions(outputs):
    """Per track: the list of (time, new phase) of its phase changes."""
    seq = {}
    for out in outputs:
        for e in out.events:
            if e.old is not None and e.new is not None:
                seq.setdefault(e.track, []).append((e.t, e.new))
    return seq


@pytest.mark.parametrize("balls", [1, 2, 3])
@pytest.mark.parametrize("rate", [100.0, 125.0])
def test_cascade_phases_and_identities(balls, rate):
    rng = np.random.default_rng(100 + balls)
    scene = cascade(CFG, rng, balls, cycles=3, rate_hz=rate, k=CFG.balls.drag_k)
    fr = frames(scene, rng, CFG.mocap.noise_std, dropout=0.02, ghosts=0.05, nan_rows=0.02)
    tracker, outputs, owners, swaps = run(scene, fr)
    assert swaps == []
    assert tracker.stats.tracks_confirmed == balls  # no ghost, no lost and reborn ball
    assert sorted(owners.values()) == list(range(balls))
    seq = transitions(outputs)
    for tid, ball in owners.items():
        truth = [(t, p) for t, p in scene.phases[ball][1:] if t < scene.times[-1] - 0.05]
        got = seq[tid]
        assert [p for _, p in got] == [p for _, p in truth]
        for (tg, pg), (tt, _) in zip(got, truth, strict=True):
            # flights start at the release within a few frames; holds begin when the ball comes
            # within the funnel's radius or enters the partner box, a little before the contact
            # (a robot's release is smooth: its flight may reach back a few carry frames)
            lo, hi = (-0.045, 0.09) if pg.in_flight else (-0.25, 0.02)
            assert lo <= tg - tt <= hi, (pg, tg, tt)


def test_cascade_events_carry_flight_summaries():
    rng = np.random.default_rng(5)
    scene = cascade(CFG, rng, 1, cycles=2, rate_hz=100.0)
    _, outputs, _, _ = run(scene, frames(scene, rng, CFG.mocap.noise_std))
    catches = [e for o in outputs for e in o.events
               if e.old is Phase.FLIGHT_TO_ROBOT and e.new is Phase.HELD_BY_ROBOT]
    assert len(catches) == 2
    for e, (_, flight) in zip(catches, scene.flights, strict=True):
        s = e.flight
        assert s is not None and s.samples > 50
        np.testing.assert_allclose(s.origin, flight.origin, atol=0.01)
        assert np.hypot(*(s.touchdown.position[:2] - flight.touchdown[:2])) < 0.01
        assert 1.8 < s.apex_z < 2.4


def _crossing_scene(rate=100.0, gap=0.03, sideways=False):
    """Two balls flying through nearly the same point at the same moment, opposite ways
    (``sideways``: along y in front of the robot, never reaching the partner's region)."""
    t = np.arange(0.0, 0.8, 1.0 / rate)
    meet = np.array([0.6, 0.0, 1.9]) if sideways else np.array([0.9, 0.35, 1.9])
    h = np.array([0.0, 1.2, 0.0]) if sideways else np.array([1.2, 1.0, 0.0])
    tm = 0.4
    paths = []
    for v, off in ((h + np.array([0, 0, 0.5]), np.array([0.0, 0.0, gap / 2])),
                   (-h + [0, 0, 0.5], np.array([0.0, 0.0, -gap / 2]))):
        p0 = meet + off - v * tm - 0.5 * np.array([0, 0, -9.81]) * tm**2
        x, _ = integrate_flight(p0, v, 0.0, t)
        paths.append(x)

    class Scene:
        times, balls, funnel = t, np.stack(paths), None

    return Scene


def test_crossing_flights_keep_their_identities(rng):
    scene = _crossing_scene()
    fr = frames(scene, rng, CFG.mocap.noise_std)
    tracker, _, owners, swaps = run(scene, fr)
    assert swaps == [] and tracker.stats.tracks_confirmed == 2 and len(owners) == 2


def test_ghost_markers_never_become_balls(rng):
    scene = _crossing_scene()
    fr = frames(scene, rng, CFG.mocap.noise_std, ghosts=0.5)
    tracker, _, _, swaps = run(scene, fr)
    assert swaps == [] and tracker.stats.tracks_confirmed == 2
    assert tracker.stats.ghosts > 0.3 * len(fr)


def test_gaps_coast_through_and_long_gaps_end_the_track(rng):
    scene = _crossing_scene(gap=0.5, sideways=True)
    fr = frames(scene, rng, CFG.mocap.noise_std)
    short = [(t, z[:1] if 0.3 < t < 0.38 else z) for t, z in fr]  # ~8 frames without ball 2
    tracker, _, _owners, swaps = run(scene, short)
    assert swaps == [] and tracker.stats.tracks_confirmed == 2
    late = [(t, z[:0] if t > 0.45 else z) for t, z in fr]  # everything vanishes
    tracker, outputs, _, _ = run(scene, late)
    ended = [e for o in outputs for e in o.events if e.new is None]
    fell = [e for o in outputs for e in o.events if e.new is Phase.FELL_TO_GROUND]
    assert len(ended) == 2 and all(e.cause == "lost" for e in fell) and len(fell) == 2
    assert all(0.45 + CFG.tracking.coast_time - 0.02 <= e.t <= 0.45 + CFG.tracking.coast_time
               + 0.02 for e in ended)


def _two_incoming(rng):
    """Two partner throws in flight toward the robot at once, one aimed outside the workspace."""
    from juggle.tracking.synthetic import aim

    t = np.arange(0.0, 0.9, 0.01)
    start = np.array([1.3, 0.7, 1.0])
    inside = aim(start, np.array([0.45, 0.0, 1.0]), 0.9)
    outside = aim(start + np.array([0, 0.1, 0]), np.array([0.45, -1.2, 1.0]), 0.9)
    first, _ = integrate_flight(start, inside, 0.0, t)
    second, _ = integrate_flight(start + np.array([0, 0.1, 0]), outside, 0.0,
                                 np.maximum(t - 0.2, 0))
    second[t < 0.2] = start + np.array([0, 0.1, 0])

    class Scene:
        times, balls, funnel = t, np.stack([first, second]), None

    return Scene


def test_selection_picks_the_longest_incoming_ball_inside_the_workspace(rng):
    scene = _two_incoming(rng)
    _, outputs, owners, _ = run(scene, frames(scene, rng, CFG.mocap.noise_std))
    first = next(tid for tid, ball in owners.items() if ball == 0)
    picked = {o.selected for o in outputs if 0.25 < o.t < 0.8}
    assert picked == {first}
    # the second ball alone would never be selected: its touchdown is outside the workspace
    alone = [(t, z[np.linalg.norm(z - scene.balls[0, i], axis=1) > 0.05])
             for i, (t, z) in enumerate(frames(scene, rng, CFG.mocap.noise_std))]
    _, outputs, _, _ = run(scene, alone)
    assert all(o.selected is None for o in outputs)


def test_bad_frames_are_rejected_and_counted():
    tr = Tracker.from_config(CFG)
    ball = np.array([[1.3, 0.7, 1.0]])
    assert tr.step(1.0, ball).accepted
    assert not tr.step(1.0, ball).accepted  # repeated time
    assert not tr.step(0.5, ball).accepted  # out of order
    assert not tr.step(float("nan"), ball).accepted
    assert not tr.step(1.01, np.zeros((2, 2))).accepted  # wrong shape
    assert not tr.step(1.02, "garbage").accepted
    assert not tr.step(1.03, [[1, 2, "x"]]).accepted
    out = tr.step(1.04, np.array([[np.nan, 0, 0], [np.inf, 1, 1], [40.0, 0, 1], [1.3, 0.7, 1.0]]))
    assert out.accepted
    assert tr.stats.frames_rejected == 6
    assert tr.stats.markers_nonfinite == 2 and tr.stats.markers_outside == 1
    assert tr.step(1.05, np.zeros((0, 3))).accepted  # an empty frame is fine
    assert tr.step(1.06, []).accepted
    assert tr.stats.frames == 10


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(
    st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.none(), st.text(max_size=3)),
    st.one_of(
        st.lists(st.lists(st.floats(allow_nan=True, allow_infinity=True, width=32),
                          min_size=0, max_size=4), max_size=6),
        st.none(), st.text(max_size=5), st.integers(),
    ),
    st.one_of(st.none(), st.lists(st.floats(allow_nan=True), max_size=4), st.text(max_size=2)),
), max_size=40))
def test_no_input_makes_the_tracker_raise(frames_in):
    tr = Tracker.from_config(CFG)
    for t, markers, funnel in frames_in:
        out = tr.step(t, markers, funnel)
        assert isinstance(out.accepted, bool)
        for b in out.balls:
            assert np.all(np.isfinite(b.position))
    assert tr.stats.frames == len(frames_in)


def test_rejected_frame_keeps_the_last_balls():
    tr = Tracker.from_config(CFG)
    for i in range(5):
        tr.step(0.01 * i, np.array([[1.3, 0.7, 1.0]]))
    last = tr.step(0.04, np.array([[0.0, 0.0, 0.0]]))
    assert not last.accepted and len(last.balls) == 1 and math.isclose(last.t, 0.04)


def test_a_ball_landing_in_a_hand_that_holds_another_keeps_both_identities(rng):
    """Ball 1 rests in the partner's hand; ball 2 falls into the same hand 7 cm beside it."""
    t = np.arange(0.0, 1.2, 0.01)
    held = np.tile([1.3, 0.7, 1.0], (t.size, 1))
    spot = np.array([1.3, 0.77, 1.0])
    start = np.array([0.55, 0.1, 1.1])
    v0 = (spot - start - 0.5 * np.array([0.0, 0.0, -9.81]) * 0.8**2) / 0.8
    landing, _ = integrate_flight(start, v0, 0.0, np.minimum(t, 0.8))
    landing[t >= 0.8] = spot  # caught: it stops dead beside the other ball

    class Scene:
        times, balls, funnel = t, np.stack([held, landing]), None

    for seed in range(5):
        r = np.random.default_rng(seed)
        tracker, outputs, _owners, swaps = run(Scene, frames(Scene, r, CFG.mocap.noise_std,
                                                             dropout=0.05))
        assert swaps == [] and tracker.stats.tracks_confirmed == 2
        final = {b.id: b.phase for b in outputs[-1].balls}
        assert set(final.values()) == {Phase.HELD_BY_HUMAN}


def test_reused_input_buffers_give_the_same_result():
    """The live process hands in views of shared memory that the next frame overwrites: the
    tracker must not keep references to its inputs."""
    rng = np.random.default_rng(21)
    scene = cascade(CFG, rng, 2, cycles=2, rate_hz=100.0, k=CFG.balls.drag_k)
    fr = frames(scene, rng, CFG.mocap.noise_std, dropout=0.02, ghosts=0.05)
    fresh, reused = Tracker.from_config(CFG), Tracker.from_config(CFG)
    markers = np.empty((8, 3))
    funnel = np.empty(3)
    for i, (t, z) in enumerate(fr):
        a = fresh.step(t, z.copy(), scene.funnel[i].copy())
        markers[:len(z)] = z
        funnel[:] = scene.funnel[i]
        b = reused.step(t, markers[:len(z)], funnel)
        markers[:] = np.nan  # the buffer changes before the tracker is called again
        funnel[:] = np.nan
        assert [s.id for s in a.balls] == [s.id for s in b.balls]
        for sa, sb in zip(a.balls, b.balls, strict=True):
            assert sa.phase is sb.phase
            np.testing.assert_array_equal(sa.position, sb.position)
