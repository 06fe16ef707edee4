"""The tracker's view of a human-like Motive take: a partner's windup and give, hands hiding
the balls, Motive re-labelling every marker that comes back. Every throw is counted exactly
once (on 1259b9c the same take counted 67 throws toward the robot for 60, six of them a
release seen in the windup that flipped back to Held by Human, and one a ball that the
flight model carried out of the hand that hid it)."""

import numpy as np
import pytest

from juggle.config import load_config
from juggle.io.takes import read_take, write_motive_csv
from juggle.tracking.human_take import humanlike, marker_columns, visibility
from juggle.tracking.offline import track_take
from juggle.tracking.phases import Phase
from juggle.tracking.synthetic import cascade

CFG = load_config()


@pytest.fixture(scope="module")
def scene():
    rng = np.random.default_rng(0)
    return humanlike(cascade(CFG, rng, 3, cycles=20, rate_hz=120.0, k=CFG.balls.drag_k))


def test_the_windup_ends_in_the_launch_and_the_give_starts_from_the_arrival(scene):
    dt = scene.times[1] - scene.times[0]
    for b, f in scene.flights[:6]:
        i = int(np.searchsorted(scene.times, f.t0))  # the first frame of the flight
        # the hand's path joins the flight without a jump: the step into the flight is as long
        # as the flight's first step (and the hand was already fast)
        into = np.linalg.norm(scene.balls[b, i] - scene.balls[b, i - 1])
        first = np.linalg.norm(scene.balls[b, i + 1] - scene.balls[b, i])
        assert 0.8 < into / first < 1.1
        assert np.linalg.norm(scene.balls[b, i - 1] - scene.balls[b, i - 2]) > 0.6 * first
        j = i - int(0.125 / dt)  # the scoop: below and behind the launch point
        assert scene.balls[b, j, 2] < f.origin[2] - 0.05
    # a ball caught by the partner moves on with the hand: no stop dead
    b, t_back = next((b, t) for b, ph in enumerate(scene.phases) for t, p in ph[1:]
                     if p is Phase.HELD_BY_HUMAN)
    k = int(np.searchsorted(scene.times, t_back))
    assert np.linalg.norm(scene.balls[b, k + 1] - scene.balls[b, k]) > 0.01


def test_hands_hide_held_balls_in_bursts(scene):
    seen = visibility(scene, np.random.default_rng(1), occlusion=0.05, dropout=0.0)
    assert 0.6 < seen.mean() < 0.98
    runs = []  # lengths of the hidden stretches
    for row in seen:
        edges = np.flatnonzero(np.diff(np.concatenate([[1], row.astype(int), [1]])))
        runs += list(edges[1::2] - edges[::2])
    assert max(runs) >= 5  # bursts, not single frames


def test_every_visible_run_is_a_new_marker(scene):
    rng = np.random.default_rng(2)
    seen = visibility(scene, rng)
    cols = marker_columns(scene, seen, rng, (0.001, 0.001, 0.001))
    starts = sum(int(np.sum(np.diff(np.concatenate([[0], s.astype(int)])) == 1)) for s in seen)
    assert len(cols) == starts and next(iter(cols)) == "Unlabeled 1001"
    visible = np.stack([np.isfinite(c).all(axis=1) for c in cols.values()])
    assert (visible.sum(axis=0) == seen.sum(axis=0)).all()  # one column per ball at a time


@pytest.mark.parametrize("seed, occlusion", [(0, 0.04), (1, 0.08), (3, 0.0)])
def test_a_human_like_motive_take_counts_every_throw_once(tmp_path, seed, occlusion):
    rng = np.random.default_rng(seed)
    sc = humanlike(cascade(CFG, rng, 3, cycles=20, rate_hz=120.0, k=CFG.balls.drag_k),
                   windup=0.25 if seed == 0 else 0.3)
    seen = visibility(sc, rng, occlusion=occlusion)
    cols = marker_columns(sc, seen, rng, CFG.mocap.noise_std)
    path = write_motive_csv(tmp_path / "take.csv", sc.times, cols, sc.funnel)
    take = read_take(path)
    assert take.funnel is not None and len(take) == sc.times.size
    m = track_take(take, CFG).metrics
    assert m.throws_to_robot == len(sc.flights) == 60
    assert m.robot_catches == 60 and len(m.cycles) == 60
    assert m.cycle_success_rate == 1.0 and m.failures == {}
    # the tracker's Table II figures against the scene's own throws
    truth_apex = [f.origin[2] + f.velocity[2] ** 2 / (2 * 9.81) for _, f in sc.flights]
    assert m.throw.apex_mean == pytest.approx(np.mean(truth_apex), abs=0.03)
    td = np.array([f.touchdown[:2] for _, f in sc.flights])
    tdv = float(np.sqrt(((td - td.mean(axis=0)) ** 2).sum(axis=1).mean()))
    assert m.throw.td_variability == pytest.approx(tdv, abs=0.02)


def test_the_funnel_rigid_body_round_trips(tmp_path, scene):
    cols = {"Unlabeled 1001": scene.balls[0]}
    fun = scene.funnel.copy()
    fun[10:12] = np.nan  # not tracked in two frames
    take = read_take(write_motive_csv(tmp_path / "t.csv", scene.times, cols, fun))
    np.testing.assert_allclose(take.funnel[:10], scene.funnel[:10], atol=1e-6)
    assert np.isnan(take.funnel[10:12]).all()
    np.testing.assert_allclose(take.markers[0], scene.balls[0, :1], atol=1e-6)
