"""The tracking process: every mocap frame through the tracker, ball states out.

Per frame: :meth:`juggle.tracking.tracker.Tracker.step` with the funnel position of the newest
robot state; the output goes to the ``balls`` slot (the planner's input) and the ``tracks``
ring (the log), its phase events to ``events``. Frames with non-finite markers are rejected
and counted by the tracker; ``runtime.invalid_frames`` of them in a row are a fault of the
mocap stream (the supervisor stops the run safely). With a trial protocol (``study.condition``)
it counts the attempts its events have ended (:func:`juggle.tracking.attempts.split_attempts`):
in the lab, where there is no ground truth, the supervisor stops the run on that count.
"""

from __future__ import annotations

import time

from juggle.runtime.codec import encode_balls, encode_event, frame_markers
from juggle.runtime.node import Node
from juggle.runtime.policies import InvalidRun, Window
from juggle.tracking.attempts import split_attempts
from juggle.tracking.metrics import CycleBuilder
from juggle.tracking.tracker import Tracker

IDLE_SLEEP = 0.0005  # [s] between polls of the frames ring when it is empty


def run(node: Node) -> None:
    cfg, rt = node.cfg, node.cfg.runtime
    tracker = Tracker.from_config(cfg)
    frames = node.reader("frames")
    robot = node.reader("robot")
    balls, tracks, events = node.writer("balls"), node.writer("tracks"), node.writer("events")
    invalid = InvalidRun(rt.invalid_frames)
    latency = Window(1000)
    condition = cfg.study.condition
    builder, cycles = CycleBuilder(), []  # with a protocol: the completed cycles
    ended = 0
    if not node.ready(rt.start_timeout):
        return
    while node.running:
        recs = frames.read()
        if len(recs) == 0:
            node.beat()
            time.sleep(IDLE_SLEEP)
            continue
        for rec in recs:
            markers = frame_markers(rec)
            if invalid.update(markers):
                node.fault(f"mocap stream invalid: {invalid.run} frames in a row with "
                           "non-finite markers")
            state = robot.read()
            funnel = None if state is None else state["funnel"]
            out = tracker.step(float(rec["t_frame"]), markers, funnel)
            now = node.clock.now()
            encode_balls(balls.staging, out, int(rec["seq"]), funnel)
            balls.publish(now)
            tracks.publish(now, balls.staging)
            for e in out.events:
                encode_event(events.staging, e)
                events.publish(now)
            if condition is not None:
                done = [c for e in out.events if (c := builder.add(e)) is not None]
                if done:  # recount only when a cycle completed
                    cycles += done
                    ended = sum(a.dropped or condition == 1
                                for a in split_attempts(cycles, condition))
            latency.add((now - float(rec["t"])) * 1e6)
        st = tracker.stats
        node.set(frames=st.frames, rejected=st.frames_rejected, nonfinite=invalid.total,
                 invalid_run=invalid.run, dropped=frames.dropped,
                 latency_us_p50=latency.percentile(50), latency_us_p99=latency.percentile(99),
                 tracks=int(balls.staging["n"][0]), attempts_ended=ended)
        node.beat()
