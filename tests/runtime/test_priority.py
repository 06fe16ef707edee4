"""The scheduling plan: the pipeline's tiers with SCHED_FIFO, squeezed under an rtprio limit,
and the normal scheduler's niceness (and what the run says) without it."""

import pytest

from juggle.config import load_config
from juggle.config.fields import ConfigError
from juggle.config.loader import REPO_ROOT
from juggle.runtime.priority import Grant, Placement, plan, shift_nice, squeeze
from juggle.runtime.processes import process_names, schedule

CFG = load_config(REPO_ROOT / "config/sim.yaml")
NAMES = process_names(CFG)
ROOT = Grant(99, -20, frozenset({0, 1}))
NO_PRIVILEGE = Grant(0, 0, frozenset({0, 1}), "no CAP_SYS_NICE and RLIMIT_RTPRIO 0")


def test_with_fifo_the_whole_pipeline_ranks_above_normal_work_in_tiers():
    sched = schedule(CFG, NAMES, ROOT)
    fifo = {n: p.fifo for n, p in sched.placements.items()}
    assert fifo == {"control": 80, "sim": 70, "mocap": 60, "tracking": 55, "supervisor": 50,
                    "planning": 40, "logger": 20}
    assert sched.fifo and sched.warnings == ()
    assert sched.messages[0].startswith("scheduling: control FIFO 80 cpu 1, sim FIFO 70 cpu 0")
    # pinned as configured; the supervisor runs anywhere
    assert sched.placements["planning"].cpu == 1 and sched.placements["supervisor"].cpu is None


def test_the_viewer_stays_on_the_normal_scheduler():
    cfg = load_config(REPO_ROOT / "config/sim.yaml", ["foxglove.enabled=true"])
    p = schedule(cfg, process_names(cfg), ROOT).placements["foxglove"]
    assert p.fifo is None and p.nice == cfg.runtime.foxglove_nice


def test_the_lab_has_no_sim_process_to_place():
    cfg = load_config(REPO_ROOT / "config/lab.yaml")
    assert "sim" not in schedule(cfg, process_names(cfg), ROOT).placements


def test_an_rtprio_limit_squeezes_the_tiers_in_their_order():
    sched = schedule(CFG, NAMES, Grant(10, 0, frozenset({0, 1}), "RLIMIT_RTPRIO 10"))
    fifo = {n: p.fifo for n, p in sched.placements.items()}
    assert fifo == {"control": 10, "sim": 9, "mocap": 8, "tracking": 7, "supervisor": 6,
                    "planning": 5, "logger": 4}
    assert sched.fifo
    assert "limited to priority 10 (RLIMIT_RTPRIO 10)" in sched.warnings[0]


def test_squeeze_keeps_equal_levels_equal_and_shares_the_floor():
    assert squeeze({"a": 80, "b": 80, "c": 10}, 99) == {"a": 80, "b": 80, "c": 10}
    assert squeeze({"a": 80, "b": 80, "c": 10}, 5) == {"a": 5, "b": 5, "c": 4}
    assert squeeze({"a": 3, "b": 2, "c": 1}, 1) == {"a": 1, "b": 1, "c": 1}


def test_without_fifo_every_process_runs_at_its_niceness_and_the_run_says_what_is_lost():
    sched = schedule(CFG, NAMES, NO_PRIVILEGE)
    rt = CFG.runtime
    assert not sched.fifo
    for name, p in sched.placements.items():
        assert p.fifo is None
        assert p.nice == getattr(rt, f"{name}_nice"), name
    (refused,) = sched.warnings
    assert "SCHED_FIFO is refused (no CAP_SYS_NICE and RLIMIT_RTPRIO 0)" in refused
    assert "rtprio" in refused  # how to get it
    assert sched.messages[1] == f"warning: {refused}"


def test_refused_negative_niceness_shifts_every_value_up_together():
    assert shift_nice({"a": -10, "b": 0, "c": 5}, 0) == ({"a": 0, "b": 10, "c": 15}, 10)
    assert shift_nice({"a": -10, "b": 15}, 0) == ({"a": 0, "b": 19}, 10)  # capped at 19
    assert shift_nice({"a": -10}, -20) == ({"a": -10}, 0)
    sched = plan(["control", "planning"], {}, {"control": 0, "planning": 0},
                 {"control": -5, "planning": 5, "supervisor": 0}, NO_PRIVILEGE)
    assert sched.placements["control"] == Placement(None, None, 0)
    assert sched.placements["planning"] == Placement(None, None, 10)
    assert "run 5 nicer than configured" in sched.warnings[0]


def test_a_cpu_the_process_may_not_use_runs_anywhere_with_a_warning():
    sched = plan(["control"], {"control": 3}, {"control": 80}, {}, ROOT)
    assert sched.placements["control"] == Placement(None, 80, 0)
    assert "control: CPU 3 is not available (this process may use 0,1)" in sched.warnings[0]


def test_fifo_processes_keep_their_niceness_for_a_refused_fifo_at_their_start():
    # the plan's FIFO is what the probe saw; a child refused later falls back to its nice
    p = schedule(CFG, NAMES, ROOT).placements["tracking"]
    assert (p.fifo, p.nice) == (55, CFG.runtime.tracking_nice)


def test_under_the_normal_scheduler_only_the_arms_loops_keep_their_cpu():
    sched = schedule(CFG, NAMES, NO_PRIVILEGE)
    cpus = {n: p.cpu for n, p in sched.placements.items()}
    assert cpus == {"control": 1, "sim": 0, "mocap": None, "tracking": None,
                    "supervisor": None, "planning": None, "logger": None}
    cfg = load_config(REPO_ROOT / "config/sim.yaml",
                      ["runtime.pinned_without_fifo=[control, sim, tracking]"])
    assert schedule(cfg, NAMES, NO_PRIVILEGE).placements["tracking"].cpu == 0
    # with FIFO every process keeps its CPU, and a priority-0 process is a normal one
    cfg = load_config(REPO_ROOT / "config/sim.yaml", ["runtime.logger_priority=0"])
    placed = schedule(cfg, NAMES, ROOT).placements
    assert placed["tracking"].cpu == 0 and placed["logger"] == Placement(None, None, 19)


def test_a_process_name_the_setting_does_not_know_is_an_error_naming_it():
    with pytest.raises(ConfigError, match=r"runtime.pinned_without_fifo\[1\] = 'tracker'"):
        load_config(REPO_ROOT / "config/sim.yaml",
                    ["runtime.pinned_without_fifo=[control, tracker]"])


def test_the_wam_over_can_without_fifo_is_named_in_a_warning_of_its_own():
    cfg = load_config(REPO_ROOT / "config/sil.yaml")
    sched = schedule(cfg, process_names(cfg), NO_PRIVILEGE)
    assert len(sched.warnings) == 2
    assert sched.warnings[1].startswith("runtime.robot can without SCHED_FIFO for control")
    assert sched.messages[-1] == f"warning: {sched.warnings[1]}"
    assert len(schedule(cfg, process_names(cfg), ROOT).warnings) == 0
