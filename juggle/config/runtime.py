"""The live system's settings (``runtime``): processes, CPUs, watchdogs, safe stop, plans.

Part of the schema (:mod:`juggle.config.schema`, which assembles every section).
"""

from __future__ import annotations

from dataclasses import dataclass

from juggle.config.fields import ConfigError, join_key, setting


@dataclass(frozen=True)
class RuntimeConfig:
    """The live system of `juggle run`: processes, watchdogs and safe stop."""

    world: str = setting(
        "sim", "What the robot and the cameras are: sim (the sim process runs the MuJoCo "
        "world: the balls, the scripted partner and the simulated WAM or, with robot can, its "
        "WAM emulator on the juggle_shm bus; with mocap_source natnet its simulated cameras "
        "serve NatNet on 127.0.0.1) or lab (no sim process: the real WAM on the CAN adapter "
        "of the can section and Motive's NatNet stream of the natnet section; needs robot can "
        "and mocap_source natnet; there is no ground truth).",
        choices=("sim", "lab"),
    )
    mocap_source: str = setting(
        "sim", "Where the mocap process gets frames: sim (the simulated cameras of the sim "
        "process, through a slot), natnet (a NatNet stream: Motive in the lab; in simulation "
        "the sim process serves the simulated cameras as NatNet on 127.0.0.1).",
        choices=("sim", "natnet"),
    )
    robot: str = setting(
        "sim", "The robot backend of the control process: sim (the simulated WAM of the sim "
        "process, over shared-memory slots) or can (the WAM over CAN, see the can section: "
        "software in the loop with the sim process's WAM emulator, or the lab's WAM with "
        "world lab).",
        choices=("sim", "can"),
    )
    sim_cpu: int = setting(0, "CPU of the sim process (-1: any; world lab has none).",
                           ge=-1)
    mocap_cpu: int = setting(0, "CPU of the mocap process (-1: any).", ge=-1)
    tracking_cpu: int = setting(0, "CPU of the tracking process (-1: any).", ge=-1)
    planning_cpu: int = setting(1, "CPU of the planning process (-1: any).", ge=-1)
    control_cpu: int = setting(1, "CPU of the control process (-1: any).", ge=-1)
    logger_cpu: int = setting(0, "CPU of the logger process (-1: any).", ge=-1)
    control_priority: int = setting(
        80, "SCHED_FIFO priority of the control process, the arm's 500 Hz loop (0: the normal "
        "scheduler). The pipeline's tiers, highest first: control, sim, mocap, tracking, "
        "supervisor, planning, logger (README, The live system: who gets the CPU). Without "
        "the privilege every process runs under the normal scheduler at its "
        "runtime.<process>_nice, and `juggle run` says what that cannot guarantee; where "
        "RLIMIT_RTPRIO allows less, the tiers are squeezed below it in the same order.",
        ge=0, le=99,
    )
    sim_priority: int = setting(
        70, "SCHED_FIFO priority of the sim process: the simulated WAM and world and the SIL "
        "emulators (0: normal).", ge=0, le=99,
    )
    mocap_priority: int = setting(
        60, "SCHED_FIFO priority of the mocap process (0: normal).", ge=0, le=99)
    tracking_priority: int = setting(
        55, "SCHED_FIFO priority of the tracking process (0: normal).", ge=0, le=99)
    supervisor_priority: int = setting(
        50, "SCHED_FIFO priority of `juggle run` itself: the watchdogs and the dashboard "
        "(0: normal).", ge=0, le=99)
    planning_priority: int = setting(
        40, "SCHED_FIFO priority of the planning process (0: normal): below the short loops, "
        "its solves are CPU-bound for tens of ms.", ge=0, le=99)
    logger_priority: int = setting(
        20, "SCHED_FIFO priority of the logger process (0: normal; its rings hold "
        "runtime.ring_seconds behind it).", ge=0, le=99)
    foxglove_priority: int = setting(
        0, "SCHED_FIFO priority of the foxglove viewer (0: normal: it is off the control "
        "path).", ge=0, le=99)
    control_nice: int = setting(
        0, "Niceness of the control process under the normal scheduler (its priority 0, or "
        "SCHED_FIFO refused). Below 0 needs the privilege or RLIMIT_NICE: where refused, "
        "every process's niceness is shifted up by the same amount.", ge=-20, le=19)
    sim_nice: int = setting(0, "Niceness of the sim process under the normal scheduler.",
                            ge=-20, le=19)
    mocap_nice: int = setting(5, "Niceness of the mocap process under the normal scheduler "
                              "(light per frame: it needs its share beside a busy process).",
                              ge=-20, le=19)
    tracking_nice: int = setting(
        5, "Niceness of the tracking process under the normal scheduler (as mocap).",
        ge=-20, le=19)
    supervisor_nice: int = setting(
        0, "Niceness of `juggle run` itself under the normal scheduler.", ge=-20, le=19)
    planning_nice: int = setting(
        19, "Niceness of the planning process under the normal scheduler (its solves would "
        "hold the arm's loops off their CPUs: SIL runs without SCHED_FIFO ran clean 0 of 8 "
        "times with everything at 0, BENCHMARKS.md, live).", ge=-20, le=19)
    logger_nice: int = setting(
        19, "Niceness of the logger process under the normal scheduler.", ge=-20, le=19)
    foxglove_nice: int = setting(
        10, "Niceness of the foxglove viewer under the normal scheduler.", ge=-20, le=19)
    pinned_without_fifo: tuple[str, ...] = setting(
        ("control", "sim"), "The processes that keep their runtime.<name>_cpu under the normal "
        "scheduler (SCHED_FIFO refused, or their priority 0); the others run on any CPU the "
        "kernel picks. Pinned beside a busy process, a niced one gets about 1.5 % of its CPU "
        "and its watchdog stops the arm; unpinned, the kernel moves it to a CPU with time to "
        "spare (BENCHMARKS.md, live_load). With SCHED_FIFO every process keeps its CPU.",
        choices=("control", "sim", "mocap", "tracking", "planning", "logger", "foxglove",
                 "supervisor"),
    )
    lock_memory: bool = setting(
        True, "Lock the memory of the control and sim processes (mlockall) where permitted."
    )
    watchdog_periods: int = setting(
        50, "A process that has not beaten for this many of its periods is stalled: the run "
        "stops safely (periods: sim 1 ms, control 1/control.rate_hz, mocap 1/mocap.rate_hz, "
        "tracking 1/mocap.rate_hz, planning 50 ms (it beats per poll and per SQP iteration; "
        "one iteration has taken over 1 s here), "
        "logger 20 ms) ...", ge=2,
    )
    watchdog_min: float = setting(
        0.25, "... but never sooner than after this long [s] (this VM stalls for tens of "
        "ms when both cores are busy).", gt=0,
    )
    start_timeout: float = setting(
        120.0, "The processes must all be ready this long after their start [s].", gt=0
    )
    stop_timeout: float = setting(
        5.0, "The arm must reach idle this long after a safe stop is ordered [s]; then the "
        "processes are stopped anyway.", gt=0,
    )
    join_timeout: float = setting(
        5.0, "A process that has not exited this long after the shutdown is killed [s].", gt=0
    )
    robot_watchdog: float = setting(
        0.05, "The simulated WAM idles the arm (zero torque) when its newest command is older "
        "than this [s], as the real WAM's safety module does.", gt=0,
    )
    planner_silence: float = setting(
        1.5, "The control process holds the last setpoint when the planning process has not "
        "beaten for this long [s] ...", gt=0,
    )
    planner_timeout: float = setting(
        3.0, "... and stops the arm safely after this long [s] (keep it above the "
        "supervisor's planning stall limit, so that the fault names the planner).", gt=0
    )
    invalid_frames: int = setting(
        100, "This many mocap frames in a row with non-finite markers are a fault of the mocap "
        "stream: the run stops safely (single bad frames are rejected and counted).", ge=1,
    )
    plan_late_max: float = setting(
        0.1, "A live plan ready later than this after its start time is withdrawn (the arm "
        "would jump onto it); the current plan stays [s].", ge=0,
    )
    plan_jump_max: float = setting(
        20.0, "... and one ready after its start time only if switching to it steps the "
        "controller's PD torque by at most this on every joint, kp |dq| + kd |dqd| against "
        "the current plan [N m] (a plan 0.1 s late stepped J1 by 90 N m and the WAM's "
        "safety module faulted on the torque).", gt=0,
    )
    plan_latency_max: float = setting(
        0.55, "Live plans start after the measured solve time (runtime.plan_latency_quantile "
        "of the last runtime.plan_latency_window successful solves, times "
        "runtime.plan_latency_margin, kept apart for new catches and for warm replans; at "
        "least planner.latency), at most this long after the prediction [s]. Only a slow "
        "machine reaches it.", gt=0,
    )
    plan_latency_quantile: float = setting(
        100.0, "... the quantile [%] of the recent solve times that sets a live plan's start "
        "offset (100: the slowest of them). A plan whose solve takes longer is ready after "
        "its own start: p75 left 10 % of a SIL run's plans late (the planner process shares "
        "its CPU with the control loop, whose preemptions stretch a solve by 1.4x).",
        gt=0, le=100,
    )
    plan_latency_margin: float = setting(
        1.75, "... times this margin (the live benchmark, 5 x 60 s per config: 1.0 % of the "
        "plans late with 1.5, 0.6-0.7 % with 1.75, the same throws returned; one SIL run: "
        "2.1 % with 1.2). The slowest new catches of the window then start about 0.2 s after "
        "their prediction.", ge=1.0, le=5.0,
    )
    plan_latency_window: int = setting(
        20, "... over this many recent successful solves (of each kind).", ge=1, le=1000,
    )
    ring_seconds: float = setting(
        8.0, "Each ring channel holds this long of its stream [s] (a logger stalled for less "
        "loses nothing).", gt=0,
    )
    dashboard_hz: float = setting(4.0, "Refresh rate of the dashboard [Hz].", gt=0, le=30)
    status_every: float = setting(
        2.0, "`--headless`: seconds between status lines [s].", gt=0
    )
    inject: str = setting(
        "", "Fault injection for tests: mocap_nan (the mocap stream turns to NaN), "
        "planner_error (the planner raises), or empty (none).",
        choices=("", "mocap_nan", "planner_error"),
    )
    inject_at: float = setting(2.0, "Run time of the injected fault [s].", ge=0)

    def validate(self, prefix: str) -> None:
        if self.world != "lab":
            return
        world = f"{join_key(prefix, 'world')} = 'lab'"
        if self.robot != "can":
            raise ConfigError(f"{join_key(prefix, 'robot')} = {self.robot!r}: {world} needs "
                              f"can (the lab's WAM over CAN; no sim process simulates it)")
        if self.mocap_source != "natnet":
            raise ConfigError(f"{join_key(prefix, 'mocap_source')} = {self.mocap_source!r}: "
                              f"{world} needs natnet (Motive's stream; no sim process "
                              f"simulates the cameras)")
