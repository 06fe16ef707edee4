"""Simulated motion capture: noise, dropouts, latency and unlabeled order as configured."""

import numpy as np
import pytest

from juggle.config import load_config
from juggle.sim.mocap import SimMocap


def test_noise_rate_and_order(rng):
    cfg = load_config()
    cam = SimMocap(cfg, rng)
    truth = np.array([[0.5, 0.0, 1.0], [1.3, 0.7, 1.0], [0.4, -0.3, 2.0]])
    errors, first = [], []
    t = 0.0
    while t < 30.0:
        if cam.due(t):
            cam.expose(t, truth)
        for f in cam.delivered(t):
            assert f.markers.shape == (3, 3)
            # unlabeled: match each marker to the nearest true ball
            idx = np.argmin(np.linalg.norm(f.markers[:, None] - truth[None], axis=2), axis=1)
            assert sorted(idx) == [0, 1, 2]
            errors.append(f.markers - truth[idx])
            first.append(idx[0])
        t += 0.001
    assert cam.frames == pytest.approx(30.0 * cfg.mocap.rate_hz, abs=1)
    std = np.concatenate(errors).std(axis=0)
    np.testing.assert_allclose(std, cfg.mocap.noise_std, rtol=0.05)
    assert len(set(first)) == 3  # the order changes from frame to frame


def test_dropout_and_latency(rng):
    cfg = load_config(None, ["mocap.dropout=0.2", "mocap.latency=0.02"])
    cam = SimMocap(cfg, rng)
    truth = np.zeros((5, 3))
    counts, lags = [], []
    t = 0.0
    while t < 20.0:
        if cam.due(t):
            cam.expose(t, truth)
        for f in cam.delivered(t):
            counts.append(f.markers.shape[0])
            lags.append(t - f.t)
        t += 0.001
    assert np.mean(counts) / 5 == pytest.approx(0.8, abs=0.02)
    assert min(lags) == pytest.approx(0.02, abs=1.1e-3) and max(lags) < 0.022
