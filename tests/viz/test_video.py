"""Offscreen session videos: frame clock, formats read back with imageio, crash safety."""

import contextlib
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import imageio.v3 as iio
import mujoco
import numpy as np
import pytest

from juggle.model.robot import load_mujoco
from juggle.viz.gl import RenderError
from juggle.viz.video import VideoError, VideoRecorder, check_video_path

FPS = 30.0
SIZE = (330, 250)  # even (H.264) but not a multiple of 16: no macro-block rescaling


@pytest.fixture(scope="module")
def model():
    """The packaged arm at 1 kHz, as the session steps it."""
    m = load_mujoco()
    m.opt.timestep = 0.001
    return m


def simulate(model, video, seconds, rng):
    """Step the arm under seeded sinusoidal torques [N m], capturing after every step.

    Returns the simulated time [s] between the first and the last capture.
    """
    data = mujoco.MjData(model)
    amp = rng.uniform(0.3, 0.6, 4) * model.actuator_ctrlrange[:, 1]
    phase, omega = rng.uniform(0, 2 * np.pi, 4), rng.uniform(4.0, 8.0, 4)  # [rad], [rad/s]
    t_first = None
    while data.time < seconds - 1e-9:
        data.ctrl[:] = amp * np.sin(omega * data.time + phase)
        mujoco.mj_step(model, data)
        t_first = data.time if t_first is None else t_first
        video.capture(data, data.time)
    return data.time - t_first


def read_frames(path):
    """All frames of a video file, shape (n, height, width, 3) uint8, via imageio."""
    return np.stack([f[..., :3] for f in iio.imiter(path)])


@pytest.mark.parametrize("suffix", [".gif", ".mp4"])
def test_frames_follow_simulated_time_at_the_requested_size(model, tmp_path, rng, suffix):
    path = tmp_path / "logs" / f"session{suffix}"  # the folder is created
    with VideoRecorder(model, path, fps=FPS, size=SIZE, timestamp=False) as video:
        duration = simulate(model, video, 0.6, rng)
    frames = read_frames(path)
    assert abs(len(frames) - duration * FPS) <= 1
    assert len(frames) == video.frames == video.renders
    assert frames.shape[1:] == (SIZE[1], SIZE[0], 3)
    moved = np.abs(np.diff(frames.astype(int), axis=0)).max(axis=3) > 40  # per pixel
    assert moved.any(axis=(1, 2)).all()  # every frame differs from the one before
    assert (np.abs(frames[-1].astype(int) - frames[0]).max(axis=2) > 40).mean() > 0.002


def test_gif_delays_add_up_to_the_simulated_duration(model, tmp_path):
    """GIF delays are in 1/100 s: 30 fps mixes 30 and 40 ms so that the clip keeps time."""
    data = mujoco.MjData(model)
    path = tmp_path / "clock.gif"
    with VideoRecorder(model, path, fps=FPS, size=(64, 48)) as video:
        for k in range(31):
            video.capture(data, k / FPS)  # 0 .. 1 s
    delays = [iio.immeta(path, index=k)["duration"] for k in range(video.frames)]  # [ms]
    assert len(delays) == 31
    assert abs(sum(delays[:30]) - 1000.0) <= 10.0


def test_sparse_captures_repeat_frames_to_keep_the_duration(model, tmp_path):
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    path = tmp_path / "sparse.gif"
    with VideoRecorder(model, path, fps=20.0, size=(64, 48)) as video:
        rendered = [video.capture(data, t) for t in (0.0, 0.01, 0.2, 0.21, 0.5)]
    assert rendered == [True, False, True, False, True]
    assert video.renders == 3
    assert video.frames == 11  # frame times 0, 0.05, ..., 0.5
    assert len(read_frames(path)) == 11


def test_timestamp_marks_only_the_top_left_corner(model, tmp_path):
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)  # the arm stands still: only the time changes
    path = tmp_path / "still.mp4"
    with VideoRecorder(model, path, fps=10.0, size=(320, 240)) as video:
        for k in range(11):
            video.capture(data, 12.0 + 0.1 * k)
    first, last = read_frames(path)[[0, -1]].astype(int)
    changed = np.abs(last - first).max(axis=2) > 40
    assert changed[:30, :110].sum() >= 10  # "t = 12.000 s" against "t = 13.000 s"
    assert not changed[30:].any()


@pytest.mark.parametrize("suffix", [".gif", ".mp4"])
def test_exception_in_the_session_still_finishes_the_file(model, tmp_path, rng, suffix):
    path = tmp_path / f"crash{suffix}"
    with (
        pytest.raises(RuntimeError, match="controller blew up"),
        VideoRecorder(model, path, fps=FPS, size=SIZE) as video,
    ):
        simulate(model, video, 0.4, rng)
        raise RuntimeError("controller blew up")
    assert video.frames > 10
    assert len(read_frames(path)) == video.frames


@pytest.mark.parametrize("suffix", [".gif", ".mp4"])
def test_process_dying_outright_leaves_a_readable_file(tmp_path, suffix):
    """No close() at all: os._exit() right after the frames. ffmpeg sees the pipe close."""
    path = tmp_path / f"died{suffix}"
    script = textwrap.dedent(f"""
        import os
        os.environ.setdefault("MUJOCO_GL", "egl")
        import mujoco
        from juggle.model.robot import load_mujoco
        from juggle.viz.video import VideoRecorder
        model = load_mujoco()
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
        video = VideoRecorder(model, {str(path)!r}, fps=10.0, size=(64, 48))
        for k in range(25):
            video.capture(data, 0.1 * k)
        os._exit(3)
    """)
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, timeout=120,
                          cwd=Path(__file__).resolve().parents[2])
    assert proc.returncode == 3, proc.stderr.decode()
    assert wait_for_frames(path, 25) == 25


def wait_for_frames(path, n, patience=60.0):
    """The frame count of a file that an orphaned ffmpeg may still be finishing: read until it
    has ``n`` frames or ``patience`` [s] has passed (a wait, not a timing check)."""
    deadline, count = time.monotonic() + patience, -1
    while count != n and time.monotonic() < deadline:
        time.sleep(0.05)
        with contextlib.suppress(Exception):  # not written yet, or cut mid-frame
            count = len(read_frames(path))
    return count


@pytest.mark.parametrize("name", ["session.avi", "session", "session.mp4.txt", "a.webm"])
def test_unknown_suffix_raises_before_anything_is_written(model, tmp_path, name):
    path = tmp_path / "out" / name
    with pytest.raises(VideoError, match=r"\.mp4, \.gif"):
        check_video_path(path)
    with pytest.raises(VideoError, match=r"\.mp4, \.gif"):
        VideoRecorder(model, path)
    assert not (tmp_path / "out").exists()


def test_suffix_is_case_insensitive():
    assert check_video_path("RUN.MP4") == "mp4"
    assert check_video_path(Path("logs/run.gif")) == "gif"


@pytest.mark.parametrize(("name", "kwargs"), [
    ("odd.mp4", {"size": (641, 480)}),
    ("small.gif", {"size": (8, 8)}),
    ("float.gif", {"size": (64.5, 48)}),
    ("rate.gif", {"fps": 0.0}),
    ("rate.mp4", {"fps": float("nan")}),
])
def test_bad_size_or_rate_raises(model, tmp_path, name, kwargs):
    with pytest.raises(VideoError):
        VideoRecorder(model, tmp_path / name, **kwargs)
    assert not (tmp_path / name).exists()


@pytest.mark.parametrize("camera", ["no_such_camera", 7, -2])
def test_unknown_camera_raises(model, tmp_path, camera):
    with pytest.raises(VideoError, match="no camera"):
        VideoRecorder(model, tmp_path / "cam.mp4", camera=camera)


def test_time_going_backwards_raises(model, tmp_path):
    data = mujoco.MjData(model)
    with VideoRecorder(model, tmp_path / "back.gif", size=(64, 48)) as video:
        video.capture(data, 1.0)
        with pytest.raises(VideoError, match="backwards"):
            video.capture(data, 0.5)


def test_no_capture_writes_no_file_and_close_is_idempotent(model, tmp_path):
    path = tmp_path / "empty.mp4"
    video = VideoRecorder(model, path)
    video.close()
    video.close()
    assert not path.exists()
    with pytest.raises(VideoError, match="after close"):
        video.capture(mujoco.MjData(model), 0.0)


def test_ffmpeg_failure_is_a_video_error(model, tmp_path):
    path = tmp_path / "taken.mp4"
    path.mkdir()  # a folder where the file should go: ffmpeg cannot open its output
    data = mujoco.MjData(model)
    with (
        pytest.raises(VideoError, match="ffmpeg failed") as err,
        VideoRecorder(model, path, fps=10.0, size=(64, 48)) as video,
    ):
        for k in range(30):
            video.capture(data, 0.1 * k)
    assert str(path) in str(err.value)


def test_missing_gl_backend_is_a_render_error(model, tmp_path, monkeypatch):
    def no_gl(*args, **kwargs):
        raise mujoco.FatalError("gladLoadGL error")

    monkeypatch.setattr(mujoco, "Renderer", no_gl)
    with pytest.raises(RenderError, match="MUJOCO_GL"):
        VideoRecorder(model, tmp_path / "x.mp4")
