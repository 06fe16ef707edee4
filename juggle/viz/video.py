"""Offscreen video of a simulated session: MuJoCo frames streamed to ffmpeg (``.mp4``, ``.gif``).

:class:`VideoRecorder` renders a frame with ``mujoco.Renderer`` whenever the video clock needs
one and writes it at once to an ffmpeg process (the binary that the ``imageio-ffmpeg`` wheel
ships), so memory stays at one frame however long the session runs. The simulation calls
:meth:`VideoRecorder.capture` after every physics step; at 1 kHz physics and 30 fps only one
call in 33 renders.

The file stays readable after a crash. ffmpeg runs in its own session (Ctrl-C does not reach it)
and finishes the file when its input ends: on :meth:`VideoRecorder.close`, on leaving the
``with`` block through an exception, and also when this process dies outright, because the
pipe then closes. MP4 files are fragmented (a fragment per second of video) and GIF frames are
flushed one by one, so even a killed ffmpeg leaves a file that plays up to its last second or
two (the encoder's look-ahead).
"""

from __future__ import annotations

import contextlib
import math
import subprocess
import tempfile
from fractions import Fraction
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING, Any

import numpy as np

from juggle.errors import JuggleError
from juggle.viz.gl import open_renderer, setting_camera

if TYPE_CHECKING:
    import mujoco

VIDEO_SUFFIXES = (".mp4", ".gif")
CLOSE_TIMEOUT = 60.0  # [s] that close() waits for ffmpeg to finish the file
_EPS_FRAMES = 1e-6  # slack in frames: t = k / fps summed from 1 ms steps still counts as frame k


class VideoError(JuggleError):
    """The video cannot be written: unknown format, bad size or frame rate, or ffmpeg failed."""


def check_video_path(path: str | Path) -> str:
    """The format of a video file by its suffix: ``"mp4"`` or ``"gif"`` (case-insensitive).

    Raises :class:`VideoError` naming the allowed suffixes for any other; touches no file, so
    call it before any simulation work starts.
    """
    suffix = Path(path).suffix.lower()
    if suffix not in VIDEO_SUFFIXES:
        raise VideoError(
            f"{path}: unknown video format {suffix or '(no suffix)'!r}; "
            f"use one of {', '.join(VIDEO_SUFFIXES)}"
        )
    return suffix[1:]



class VideoRecorder:
    """Record a MuJoCo session offscreen to an ``.mp4`` (H.264) or ``.gif`` file.

    Use as a context manager::

        with VideoRecorder(model, Path("logs/session.mp4")) as video:
            while running:
                mujoco.mj_step(model, data)
                video.capture(data, data.time)

    Args:
        model: the model to render; its offscreen buffer (``vis.global_.offwidth/offheight``)
            is enlarged to ``size`` when smaller.
        path: the video file; the suffix chooses the format (see :func:`check_video_path`).
            Parent folders are created; an existing file is overwritten. GIF (a palette per
            frame) is for short clips: about 1.7 MB per second of the setting at 640x480 and
            30 fps, against some 25 kB for MP4.
        fps: frames per simulated second [1/s]. GIF stores delays in 1/100 s; ffmpeg mixes
            them (30 fps: 30, 40, 30 ms, ...) so that the clip keeps time on average.
        size: (width, height) [px]; even numbers for MP4 (H.264 with 4:2:0 chroma).
        camera: a ``mujoco.MjvCamera``, or a model camera's name or id (-1: MuJoCo's default
            free camera); None: the setting camera (:func:`setting_camera`).
        timestamp: draw the simulated time in the top-left corner.
        shadows: render shadows. With software OpenGL (Mesa's llvmpipe behind EGL) they are
            most of the cost of a frame of the lit setting scene: switch them off for long runs.

    Attributes:
        frames: frames written so far; ``renders``: frames rendered (fewer when ``capture``
            calls came more than a frame period apart).

    Raises:
        VideoError: bad suffix, size, fps or camera, or no ffmpeg binary.
        RenderError: no OpenGL backend for offscreen rendering.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        path: str | Path,
        fps: float = 30.0,
        size: tuple[int, int] = (640, 480),
        camera: mujoco.MjvCamera | int | str | None = None,
        timestamp: bool = True,
        shadows: bool = True,
    ) -> None:
        self.path = Path(path)
        self.format = check_video_path(self.path)
        width, height = _check_size(size, self.format)
        if not (math.isfinite(fps) and fps > 0):
            raise VideoError(f"video frame rate must be positive and finite, got {fps} fps")
        self.fps = float(fps)
        self.size = (width, height)
        _check_camera(model, camera)
        self._ffmpeg = _ffmpeg_exe()
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._renderer = _open_renderer(model, width, height, shadows)
        self._camera = setting_camera() if camera is None else camera
        self._frame = np.empty((height, width, 3), dtype=np.uint8)
        self._stamp = _Timestamp(height) if timestamp else None
        self._encoder: _Encoder | None = None  # started with the first frame
        self._t0: float | None = None
        self._t_last = -math.inf
        self.frames = 0
        self.renders = 0

    def capture(self, data: mujoco.MjData, t: float) -> bool:
        """Render and write a frame if simulated time ``t`` [s] has reached the next frame time.

        Frame k belongs to ``t0 + k / fps``, where ``t0`` is the ``t`` of the first call. When
        calls come more than one frame period apart, the frame is written once per frame time
        passed, so that the video's duration stays the simulated duration. Returns whether a
        frame was rendered. ``t`` going backwards raises :class:`VideoError`.
        """
        if self._renderer is None:
            raise VideoError(f"{self.path}: capture() after close()")
        if t < self._t_last:
            raise VideoError(
                f"{self.path}: simulated time went backwards from {self._t_last} s to {t} s"
            )
        self._t_last = t
        if self._t0 is None:
            self._t0 = t
        due = math.floor((t - self._t0) * self.fps + _EPS_FRAMES) + 1  # frames up to t
        if due <= self.frames:
            return False
        self._renderer.update_scene(data, self._camera)
        self._renderer.render(out=self._frame)
        if self._stamp is not None:
            self._stamp.draw(self._frame, t)
        if self._encoder is None:
            self._encoder = _Encoder(self._ffmpeg, self.path, self.format, self.size, self.fps)
        for _ in range(due - self.frames):
            self._encoder.write(self._frame)
        self.renders += 1
        self.frames = due
        return True

    def close(self) -> None:
        """Finish the file (waits for ffmpeg, at most ``CLOSE_TIMEOUT``) and free the renderer.

        Safe to call twice. Without any frame captured no file is written.
        """
        renderer, self._renderer = self._renderer, None
        encoder, self._encoder = self._encoder, None
        try:
            if encoder is not None:
                encoder.close()
        finally:
            if renderer is not None:
                renderer.close()

    def __enter__(self) -> VideoRecorder:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if exc is None:
            self.close()
            return
        try:
            self.close()  # the session failed: still finish the file, keep the session's error
        except Exception as close_exc:
            exc.add_note(f"closing the video {self.path} failed too: {close_exc}")


def _check_size(size: tuple[int, int], fmt: str) -> tuple[int, int]:
    """(width, height) [px] as ints, or :class:`VideoError`."""
    ok = len(size) == 2 and all(isinstance(v, (int, np.integer)) and v >= 16 for v in size)
    if not ok:
        raise VideoError(f"video size must be (width, height), integers >= 16 [px], got {size}")
    width, height = int(size[0]), int(size[1])
    if fmt == "mp4" and (width % 2 or height % 2):
        raise VideoError(f"MP4 (H.264, 4:2:0) needs an even width and height [px], got {size}")
    return width, height


def _check_camera(model: mujoco.MjModel, camera: object) -> None:
    """A camera name or id must be the model's (``mujoco.Renderer`` would fail at frame one)."""
    import mujoco

    if camera is None or isinstance(camera, mujoco.MjvCamera):
        return
    names = [model.camera(i).name for i in range(model.ncam)]
    if isinstance(camera, str) and camera in names:
        return
    if isinstance(camera, (int, np.integer)) and -1 <= camera < model.ncam:
        return
    raise VideoError(
        f"no camera {camera!r} in the model; its cameras: {names or 'none'} "
        f"(or an id in -1..{model.ncam - 1}, or a mujoco.MjvCamera)"
    )


def _ffmpeg_exe() -> str:
    try:
        import imageio_ffmpeg

        return str(imageio_ffmpeg.get_ffmpeg_exe())
    except (ImportError, RuntimeError) as exc:
        raise VideoError(
            f"no ffmpeg for video recording ({exc}); pip install imageio-ffmpeg"
        ) from None


def _open_renderer(model: mujoco.MjModel, width: int, height: int, shadows: bool) -> Any:
    """:func:`juggle.viz.gl.open_renderer` with shadows on or off (kept across frames)."""
    import mujoco

    renderer = open_renderer(model, width, height)
    renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = shadows
    return renderer


# Output options per format. GIF: a palette per frame (palettegen/paletteuse in single-frame
# mode stream; a global palette would need every frame first). MP4: a keyframe and a fragment
# per second of video ({gop}), so a cut-off file keeps all but its last second.
_FORMAT_ARGS = {
    "gif": ["-vf", "split[a][b];[a]palettegen=stats_mode=single[p];[b][p]paletteuse=new=1",
            "-c:v", "gif", "-flush_packets", "1", "-f", "gif"],
    "mp4": ["-c:v", "libx264", "-pix_fmt", "yuv420p", "-crf", "23", "-g", "{gop}",
            "-movflags", "frag_keyframe+empty_moov+default_base_moof", "-flush_packets", "1",
            "-f", "mp4"],
}


class _Encoder:
    """An ffmpeg process reading raw RGB frames, shape (height, width, 3) uint8, on stdin."""

    def __init__(self, exe: str, path: Path, fmt: str, size: tuple[int, int], fps: float) -> None:
        self.path = path
        rate = Fraction(fps).limit_denominator(1001)
        gop = str(max(1, round(fps)))
        out = [a.replace("{gop}", gop) for a in _FORMAT_ARGS[fmt]]
        cmd = [exe, "-hide_banner", "-nostdin", "-loglevel", "error", "-y",
               "-f", "rawvideo", "-pix_fmt", "rgb24", "-s", f"{size[0]}x{size[1]}",
               "-r", str(rate), "-i", "pipe:0", "-an", *out, str(path)]
        # ffmpeg's messages, for the error text; lives as long as the process (closed in close())
        self._log = tempfile.TemporaryFile()  # noqa: SIM115
        self._proc = subprocess.Popen(
            cmd, stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=self._log,
            start_new_session=True,  # Ctrl-C in the terminal must not cut ffmpeg off
        )
        self._done = False

    def write(self, frame: np.ndarray) -> None:
        """Send one frame, shape (height, width, 3) uint8, C-contiguous; blocks while ffmpeg
        is behind (so frames never pile up in memory)."""
        stdin = self._proc.stdin
        assert stdin is not None
        try:
            stdin.write(frame.data)  # the buffer itself, no copy
            stdin.flush()  # whole frames in the pipe: a process that dies now loses none
        except OSError:  # BrokenPipeError: ffmpeg has exited
            self.close()  # raises VideoError with ffmpeg's message

    def close(self) -> None:
        """End the input and wait for ffmpeg to write the rest and the trailer."""
        if self._done:
            return
        self._done = True
        with contextlib.suppress(OSError):  # ffmpeg already gone: its exit status tells
            assert self._proc.stdin is not None
            self._proc.stdin.close()
        try:
            status = self._proc.wait(timeout=CLOSE_TIMEOUT)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            self._proc.wait()
            status = None
        self._log.seek(0)
        lines = self._log.read().decode(errors="replace").strip().splitlines()
        self._log.close()
        if status is None:
            raise VideoError(
                f"{self.path}: ffmpeg did not finish the file within {CLOSE_TIMEOUT:.0f} s"
            )
        if status != 0:
            detail = "; ".join(lines[-3:]) or "no message"
            raise VideoError(f"{self.path}: ffmpeg failed (exit status {status}): {detail}")


class _Timestamp:
    """Simulated time drawn into the top-left corner of a frame (Pillow, on a small crop)."""

    def __init__(self, height: int) -> None:
        from PIL import ImageFont

        self._font = ImageFont.load_default(size=max(10, height // 30))
        _, _, right, bottom = self._font.getbbox("t = 0000.000 s")
        self._pad = 4
        self._box = (int(bottom) + 2 * self._pad, int(right) + 2 * self._pad)  # rows, columns

    def draw(self, frame: np.ndarray, t: float) -> None:
        """Write ``t`` [s] into ``frame``, shape (height, width, 3) uint8, in place."""
        from PIL import Image, ImageDraw

        rows, cols = min(self._box[0], frame.shape[0]), min(self._box[1], frame.shape[1])
        patch = Image.new("RGB", (cols, rows), (0, 0, 0))
        ImageDraw.Draw(patch).text(
            (self._pad, self._pad), f"t = {t:.3f} s", font=self._font, fill=(255, 255, 255)
        )
        frame[:rows, :cols] = np.asarray(patch)
