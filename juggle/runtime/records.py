"""The channels of a live run and their record layouts (fixed numpy dtypes).

Every record starts with ``seq`` and ``t`` (see :func:`juggle.ipc.record_dtype`); ``t`` is the
writer's run clock at publication [s] (:class:`~juggle.runtime.clock.RunClock`). Array fields
have fixed maximum sizes and a count (``n``); unused entries are NaN or -1.

| channel | kind | writer | readers |
|---|---|---|---|
| ``truth`` | slot | sim | mocap (the simulated cameras) |
| ``joints`` | slot | sim | control (the robot backend) |
| ``command`` | slot | control | sim |
| ``robot`` | slot | control | tracking, planning, dashboard |
| ``frames`` | ring | mocap | tracking, logger |
| ``balls`` | slot | tracking | planning, dashboard |
| ``tracks`` | ring | tracking | logger (the same records as ``balls``) |
| ``events`` | ring | tracking | logger |
| ``plan`` | slot | planning | control |
| ``plans`` | ring | planning | logger (every plan sent) |
| ``decisions`` | ring | planning | logger (every planner call) |
| ``control`` | ring | control | logger (every tick) |
| ``throws`` | ring | sim | logger (ground truth of decided throws) |
| ``supervisor`` | slot | supervisor | all (run / stop the arm / shut down) |
| ``notes`` | ring | supervisor | logger (faults, stops) |
| ``status.<proc>`` | slot | each process | supervisor (heartbeat and statistics) |

The ``foxglove`` process (``juggle run --foxglove``) reads what the logger reads.
"""

from __future__ import annotations

import numpy as np

from juggle.config.schema import Config
from juggle.ipc import record_dtype
from juggle.ipc.channels import ChannelSpec

MAX_MARKERS = 32  # markers per mocap frame
MAX_TRACKS = 8  # confirmed tracks per tracker output
MAX_VISIBLE = 16  # simulated balls in view
TEXT = "S160"  # fixed-size text fields (UTF-8, truncated)

PROCESSES = ("sim", "mocap", "tracking", "planning", "control", "logger", "foxglove")

# supervisor commands
WAIT, RUN, STOP_ARM, SHUTDOWN, FLUSH = 0, 1, 2, 3, 4  # FLUSH: the logger's last order
COMMAND_NAMES = ("wait", "run", "stop_arm", "shutdown", "flush")
# process states in status.<proc>
STARTING, READY, RUNNING, STOPPED, FAULT = 0, 1, 2, 3, 4
STATE_NAMES = ("starting", "ready", "running", "stopped", "fault")
# controller modes (juggle.control.Mode order)
MODES = ("track", "hold", "damp", "idle")
# planner decisions
DECISIONS = ("none", "planned", "failed", "skipped", "late")  # late: solved, withdrawn

# named statistics each process publishes in status.<proc> (float64 each)
STATS: dict[str, tuple[str, ...]] = {
    "sim": ("sim_time", "lag_ms", "steps", "throws", "decided", "successes", "idle_watchdog",
            "ball_speed", "attempt", "protocol_done"),
    "mocap": ("frames", "delivered", "truth_stale", "bad_packets", "truncated", "malformed",
              "foreign", "oversized", "out_of_order", "unsolicited", "no_version", "internal",
              "missed", "resets", "implausible_outside", "implausible_jump"),
    "tracking": ("frames", "rejected", "nonfinite", "invalid_run", "dropped", "latency_us_p50",
                 "latency_us_p99", "tracks", "attempts_ended"),
    "planning": ("calls", "cold", "warm", "failed", "skipped", "solve_ms_p50", "solve_ms_p99",
                 "replan_hz", "mocap_to_plan_ms_p50"),
    "control": ("ticks", "overruns", "period_err_us_p99", "period_err_us_max", "mode", "stage",
                "rejected", "clipped", "safe_stops", "plan_latency_us_p50",
                "plan_latency_us_p99", "planner_silent", "can_errors",
                "can_missed_before_run", "motor_clipped", "can_unsolicited", "can_malformed"),
    "logger": ("records", "dropped", "bytes", "files"),
    "foxglove": ("port", "messages", "thinned", "dropped", "slow_viewers"),
}
N_STATS = max(len(v) for v in STATS.values())

STATUS = record_dtype([("beat", np.uint64), ("state", np.int8), ("pid", np.int64),
                       ("message", TEXT), ("stats", np.float64, (N_STATS,))])
SUPERVISOR = record_dtype([("command", np.int8), ("t0", np.float64), ("reason", TEXT)])
NOTE = record_dtype([("kind", "S16"), ("process", "S16"), ("message", TEXT)])

TRUTH = record_dtype([("t_sim", np.float64), ("n", np.int32),
                      ("pos", np.float64, (MAX_VISIBLE, 3))])
JOINTS = record_dtype([("t_state", np.float64), ("q", np.float64, (4,)),
                       ("qd", np.float64, (4,)),
                       ("tau", np.float64, (4,))])  # applied [N m]: the simulated motors'
# torques after their limits (MuJoCo's actuator forces); the WAM over CAN measures none
COMMAND = record_dtype([("t_tick", np.float64), ("tau", np.float64, (4,)), ("mode", np.int8)])
ROBOT = record_dtype([("t_state", np.float64), ("q", np.float64, (4,)),
                      ("qd", np.float64, (4,)), ("funnel", np.float64, (3,)),
                      ("axis", np.float64, (3,)), ("mode", np.int8)])
FRAME = record_dtype([("t_frame", np.float64), ("n", np.int32),
                      ("markers", np.float64, (MAX_MARKERS, 3))])
BALLS = record_dtype([
    ("t_frame", np.float64), ("frame_seq", np.uint64), ("accepted", np.bool_),
    ("funnel", np.float64, (3,)), ("n", np.int32), ("id", np.int32, (MAX_TRACKS,)),
    ("phase", np.int8, (MAX_TRACKS,)), ("pos", np.float64, (MAX_TRACKS, 3)),
    ("vel", np.float64, (MAX_TRACKS, 3)), ("since", np.float64, (MAX_TRACKS,)),
    ("pos_std", np.float64, (MAX_TRACKS,)), ("selected", np.int32), ("has_td", np.bool_),
    ("td_t", np.float64), ("td_pos", np.float64, (3,)), ("td_vel", np.float64, (3,)),
    ("td_std_xy", np.float64, (2,)), ("td_std_t", np.float64),
])
EVENT = record_dtype([
    ("t_event", np.float64), ("track", np.int32), ("old", np.int8), ("new", np.int8),
    ("cause", "S24"), ("has_flight", np.bool_), ("f_t_start", np.float64),
    ("f_t_end", np.float64), ("f_origin", np.float64, (3,)), ("f_velocity", np.float64, (3,)),
    ("f_apex_z", np.float64), ("f_samples", np.int32), ("f_has_td", np.bool_),
    ("f_td", np.float64, (9,)),  # t, position (3), velocity (3), std_xy (2)
    ("f_td_std_t", np.float64),
])
DECISION = record_dtype([  # t_call: the `now` of the planner call; latency: its start offset
    ("balls_seq", np.uint64), ("t_frame", np.float64), ("t_call", np.float64),
    ("latency", np.float64), ("ball", np.int32),
    ("pred_t", np.float64), ("pred_point", np.float64, (3,)), ("decision", np.int8),
    ("phase", "S12"), ("solve_s", np.float64), ("iterations", np.int32),
    ("plan_seq", np.uint64), ("reason", "S80"),
    ("slack", np.float64),  # collision avoidance: the plan's clearance slack [m]; NaN: none
    ("moved", np.bool_),  # ... its throw moved off the nominal one to keep clear
    ("funnel_slack", np.float64),  # ... the funnel's clearance slack from the other balls [m]
])
CONTROL = record_dtype([
    ("t_tick", np.float64), ("period_err", np.float64), ("t_state", np.float64),
    ("q", np.float64, (4,)), ("qd", np.float64, (4,)), ("tau", np.float64, (4,)),
    ("mode", np.int8), ("stage", "S8"), ("plan_seq", np.uint64),
])
THROW = record_dtype([
    ("index", np.int32), ("t_throw", np.float64), ("ball", np.int32),
    ("target", np.float64, (3,)), ("t_target", np.float64), ("caught", np.bool_),
    ("collided", np.bool_), ("t_caught", np.float64), ("outcome", "S24"), ("t_end", np.float64),
    ("attempt", np.int32),  # of the trial protocol (0: none)
])


def plan_dtype(knots: int) -> np.dtype:
    """A trajectory record with ``knots`` knot times (``knots - 1`` intervals)."""
    return record_dtype([
        ("plan_id", np.uint64), ("ball", np.int32), ("balls_seq", np.uint64),
        ("t_frame", np.float64), ("t_catch", np.float64), ("t_release", np.float64),
        ("n", np.int32), ("knots", np.float64, (knots,)), ("states", np.float64, (knots, 12)),
        ("jerks", np.float64, (knots - 1, 4)), ("solve_s", np.float64),
    ])


def max_knots(cfg: Config) -> int:
    """Knots of the planner's grid (approach + carry + recovery intervals, plus one)."""
    p = cfg.planner
    return p.n_approach + p.n_carry + p.n_recovery + 1


def channel_specs(cfg: Config, ring_seconds: float = 8.0) -> tuple[ChannelSpec, ...]:
    """Every channel of a run. Rings hold ``ring_seconds`` of their stream (at least 64
    records), so a logger that pauses for that long loses nothing."""
    def cap(rate: float) -> int:
        return max(64, int(rate * ring_seconds))
    plan = plan_dtype(max_knots(cfg))
    frames = cap(cfg.mocap.rate_hz)
    specs = [
        ChannelSpec("truth", TRUTH), ChannelSpec("joints", JOINTS),
        ChannelSpec("command", COMMAND), ChannelSpec("robot", ROBOT),
        ChannelSpec("frames", FRAME, frames), ChannelSpec("balls", BALLS),
        ChannelSpec("tracks", BALLS, frames), ChannelSpec("events", EVENT, 256),
        ChannelSpec("plan", plan), ChannelSpec("plans", plan, cap(cfg.planner.rate_hz)),
        ChannelSpec("decisions", DECISION, frames), ChannelSpec("control", CONTROL,
                                                                 cap(cfg.control.rate_hz)),
        ChannelSpec("throws", THROW, 256), ChannelSpec("supervisor", SUPERVISOR),
        ChannelSpec("notes", NOTE, 256),
    ]
    specs += [ChannelSpec(f"status.{p}", STATUS) for p in PROCESSES]
    return tuple(specs)


LOGGED = ("frames", "tracks", "events", "plans", "decisions", "control", "throws", "notes")
# Slots are logged by sampling (their newest record, when it changed, every logger cycle);
# ``balls`` and ``plan`` are not: their every record is in ``tracks`` and ``plans``.
SAMPLED = ("truth", "joints", "command", "robot", "supervisor",
           *(f"status.{p}" for p in PROCESSES))


def text(value: str, size: int = 160) -> bytes:
    """``value`` as UTF-8 bytes cut to ``size`` (a fixed-size text field), at a character
    boundary (a cut character would read back as U+FFFD)."""
    data = value.encode("utf-8", "replace")
    if len(data) <= size:
        return data
    cut = size
    while cut > 0 and data[cut] & 0xC0 == 0x80:  # data[cut] continues a character: drop it
        cut -= 1
    return data[:cut]


def untext(value: bytes) -> str:
    return bytes(value).decode("utf-8", "replace")
