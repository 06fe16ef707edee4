"""Takes: a Motive CSV export written here round-trips through `juggle track`; bad files fail
with the line named; the project's .npz takes."""

import csv
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from juggle.config import load_config
from juggle.config.loader import REPO_ROOT
from juggle.io.takes import TakeError, read_take, world_transform, write_take_npz
from juggle.tracking.offline import track_take
from juggle.tracking.synthetic import integrate_flight

CFG = load_config()
RATE = 120.0


def _scene(rng):
    """Ball 0 thrown from the partner's hand into the workspace and on to the floor; ball 1
    held still in the hand. World frame, z up."""
    t = np.arange(0.0, 1.6, 1.0 / RATE)
    start, target = np.array([1.3, 0.7, 1.0]), np.array([0.45, 0.05, 1.0])
    tf = 0.9
    v0 = (target - start - 0.5 * np.array([0, 0, -9.81]) * tf**2) / tf
    throw = 0.3
    a = np.tile(start, (t.size, 1))
    fly = t >= throw
    a[fly], _ = integrate_flight(start, v0, 0.0, t[fly] - throw)
    a[a[:, 2] < 0.03, 2] = 0.03  # on the floor
    b = np.tile(start + np.array([0.0, 0.12, 0.0]), (t.size, 1))
    noisy = [p + rng.normal(size=p.shape) * CFG.mocap.noise_std for p in (a, b)]
    return t, noisy, target, throw + tf


def write_motive_csv(path: Path, t, balls, units="Meters"):
    """A Motive 1.23 CSV export, Y up, with one rigid body column group (to be ignored)."""
    scale = {"Meters": 1.0, "Millimeters": 1000.0}[units]
    to_yup = np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]])  # inverse of Y-up -> Z-up
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["Format Version", "1.23", "Take Name", "test", "Capture Frame Rate",
                    f"{RATE:.6f}", "Export Frame Rate", f"{RATE:.6f}", "Length Units", units,
                    "Coordinate Space", "Global"])
        w.writerow([])
        names = ["Unlabeled 1000", "Unlabeled 1001"]
        w.writerow(["", "Type", "Rigid Body", "Rigid Body", "Rigid Body", "Rigid Body"]
                   + ["Marker"] * 3 * len(names))
        w.writerow(["", "Name", "hand", "hand", "hand", "hand"]
                   + [n for n in names for _ in range(3)])
        w.writerow(["", "ID", "1", "1", "1", "1"] + [f"1:{1000 + i}" for i in range(2)
                                                     for _ in range(3)])
        w.writerow(["", "", "Rotation", "Rotation", "Rotation", "Rotation"]
                   + ["Position"] * 3 * len(names))
        w.writerow(["Frame", "Time (Seconds)", "X", "Y", "Z", "W"] + ["X", "Y", "Z"] * len(names))
        for i, ti in enumerate(t):
            row = [str(i), f"{ti:.6f}", "0", "0", "0", "1"]
            for k, ball in enumerate(balls):
                if k == 1 and 40 <= i < 44:  # ball 1 hidden for a few frames
                    row += ["", "", ""]
                else:
                    row += [f"{v * scale:.6f}" for v in to_yup @ ball[i]]
            w.writerow(row)


def juggle(*args):
    env = dict(os.environ, MUJOCO_GL="egl")
    return subprocess.run([sys.executable, "-m", "juggle.cli.main", *args], capture_output=True,
                          text=True, env=env, cwd=REPO_ROOT, timeout=300)


def test_motive_csv_round_trips_through_juggle_track(tmp_path, rng):
    t, balls, target, t_td = _scene(rng)
    take = tmp_path / "take.csv"
    write_motive_csv(take, t, balls)
    out = tmp_path / "tracks.csv"
    proc = juggle("track", str(take), "--out", str(out), "--catch-height", "1.0")
    assert proc.returncode == 0, proc.stderr
    assert "throws toward the robot" in proc.stdout and "missed_catch 1" in proc.stdout
    with out.open() as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0]) == ["t", "track_id", "phase", "x", "y", "z", "vx", "vy", "vz", "td_t",
                             "td_x", "td_y"]
    ids = {r["track_id"] for r in rows}
    assert len(ids) == 2  # the hidden ball kept its identity
    phases = {r["phase"] for r in rows}
    assert {"held_by_human", "flight_to_robot", "fell_to_ground"} <= phases
    near = [r for r in rows if r["td_t"] and abs(float(r["t"]) - (t_td - 0.2)) < 0.5 / RATE]
    assert near, "a touchdown prediction 0.2 s before touchdown"
    err = np.hypot(float(near[0]["td_x"]) - target[0], float(near[0]["td_y"]) - target[1])
    assert err < 0.005
    assert abs(float(near[0]["td_t"]) - t_td) < 0.005
    for r in rows:  # predictions only while in flight and ahead of time
        if r["td_t"]:
            assert r["phase"] in ("flight_to_robot", "flight_to_human")
            assert float(r["td_t"]) >= float(r["t"])


def test_units_and_axes(tmp_path, rng):
    t, balls, _, _ = _scene(rng)
    a, b = tmp_path / "m.csv", tmp_path / "mm.csv"
    write_motive_csv(a, t, balls)
    write_motive_csv(b, t, balls, units="Millimeters")
    ta, tb = read_take(a), read_take(b)
    np.testing.assert_allclose(ta.markers[10], tb.markers[10], atol=1e-6)
    np.testing.assert_allclose(np.sort(ta.markers[0][:, 2]), [1.0, 1.0], atol=0.02)  # z up
    moved = read_take(a, yaw_deg=90.0, offset=(0.0, 0.0, 0.5))
    np.testing.assert_allclose(moved.markers[0][:, 2], ta.markers[0][:, 2] + 0.5)
    np.testing.assert_allclose(moved.markers[0][:, 0], -ta.markers[0][:, 1], atol=1e-12)
    with pytest.raises(TakeError, match="up axis"):
        world_transform("x")


def _set_cell(line: str, index: int, value: str) -> str:
    cells = line.split(",")
    cells[index] = value
    return ",".join(cells)


@pytest.mark.parametrize(
    ("mangle", "message"),
    [
        (lambda lines: [*lines[:-1], lines[-1][:len(lines[-1]) // 2]], r"take.csv:\d+: truncated"),
        (lambda lines: [*lines[:20], _set_cell(lines[20], 7, "abc"), *lines[21:]],
         r"take.csv:21: column 8: 'abc' is not a number"),
        (lambda lines: ["garbage", *lines[1:]], r"take.csv:1: not a Motive CSV export"),
        (lambda lines: lines[:2], "no header"),
    ],
)
def test_malformed_csv_names_the_line(tmp_path, rng, mangle, message):
    t, balls, _, _ = _scene(rng)
    take = tmp_path / "take.csv"
    write_motive_csv(take, t[:30], [b[:30] for b in balls])
    lines = take.read_text().splitlines()
    take.write_text("\n".join(mangle(lines)) + "\n")
    with pytest.raises(TakeError, match=message):
        read_take(take)
    proc = juggle("track", str(take))
    assert proc.returncode == 2 and "Traceback" not in proc.stderr


def test_empty_take_gives_an_empty_result(tmp_path, rng):
    t, balls, _, _ = _scene(rng)
    take = tmp_path / "take.csv"
    write_motive_csv(take, t[:0], [b[:0] for b in balls])
    result = track_take(read_take(take), CFG)
    assert result.outputs == () and result.track_ids == () and result.metrics.cycles == ()
    out = tmp_path / "tracks.csv"
    proc = juggle("track", str(take), "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    assert out.read_text().strip().splitlines() == [
        "t,track_id,phase,x,y,z,vx,vy,vz,td_t,td_x,td_y"]


def test_npz_take_round_trip_and_errors(tmp_path, rng):
    t, balls, _, _ = _scene(rng)
    markers = [np.array([b[i] for b in balls]) for i in range(t.size)]
    markers[5] = markers[5][:1]
    funnel = np.tile([0.45, 0.0, 1.0], (t.size, 1))
    path = write_take_npz(tmp_path / "take.npz", t, markers, funnel)
    take = read_take(path)
    assert len(take) == t.size and take.markers[5].shape == (1, 3)
    np.testing.assert_allclose(take.markers[7], markers[7])
    np.testing.assert_allclose(take.funnel, funnel)
    np.savez(tmp_path / "other.npz", x=np.zeros(3))
    with pytest.raises(TakeError, match="not a juggle take"):
        read_take(tmp_path / "other.npz")
    (tmp_path / "bad.npz").write_bytes(b"not a zip")
    with pytest.raises(TakeError, match="cannot read"):
        read_take(tmp_path / "bad.npz")
    with pytest.raises(TakeError, match="no such take file"):
        read_take(tmp_path / "missing.csv")
    (tmp_path / "x.txt").write_text("")
    with pytest.raises(TakeError, match="unknown take format"):
        read_take(tmp_path / "x.txt")
