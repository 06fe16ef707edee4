"""Real-time settings: each one either takes effect or becomes a warning, never an exception.

The tests change the test process itself (its CPU affinity and scheduler); the ``restore``
fixture puts both back whatever happens. Memory locking is tried against a fake libc only: a
real ``mlockall(MCL_FUTURE)`` would lock every later allocation of the test process.
"""

import errno
import json
import os
import shutil
import subprocess
import sys

import pytest

from juggle.config.loader import REPO_ROOT
from juggle.runtime import realtime

SET_AFFINITY = os.sched_setaffinity  # kept: a test removes it from os for a while
SET_SCHEDULER = os.sched_setscheduler
NOTHING = {"cpu": None, "fifo": None, "nice": None, "mlock": False}


@pytest.fixture
def restore():
    cpus = os.sched_getaffinity(0)
    policy, param = os.sched_getscheduler(0), os.sched_getparam(0)
    yield cpus
    if os.sched_getscheduler(0) != policy:
        SET_SCHEDULER(0, policy, param)
    if os.sched_getaffinity(0) != cpus:
        SET_AFFINITY(0, cpus)
    # the normal scheduler, in case anything got past the checks above
    if os.sched_getscheduler(0) == os.SCHED_FIFO:
        SET_SCHEDULER(0, os.SCHED_OTHER, os.sched_param(0))


def test_nothing_asked_nothing_done(restore):
    assert realtime.apply(None, None, False) == (NOTHING, [])
    assert os.sched_getaffinity(0) == restore


def test_pinning_to_an_existing_cpu_works_or_warns(restore):
    cpu = max(restore)
    got, warnings = realtime.apply(cpu, None, False)
    if got["cpu"] is None:  # a container may forbid it: then it says so
        assert len(warnings) == 1 and f"cannot pin to CPU {cpu}" in warnings[0]
    else:
        assert got == {**NOTHING, "cpu": cpu} and warnings == []
        assert os.sched_getaffinity(0) == {cpu}


@pytest.mark.parametrize("cpu", [4096, 10**6, 2**40, -1])
def test_an_impossible_cpu_is_a_warning(restore, cpu):
    got, warnings = realtime.apply(cpu, None, False)
    assert got == NOTHING
    assert len(warnings) == 1 and warnings[0].startswith(f"cannot pin to CPU {cpu}: ")
    assert os.sched_getaffinity(0) == restore  # unchanged


def test_no_affinity_call_on_this_platform_is_a_warning(restore, monkeypatch):
    monkeypatch.delattr(os, "sched_setaffinity")
    got, warnings = realtime.apply(0, None, False)
    assert got == NOTHING and "cannot pin to CPU 0" in warnings[0]


def test_sched_fifo_takes_effect_or_warns(restore):
    got, warnings = realtime.apply(None, 1, False)
    try:
        if got["fifo"] is None:  # not privileged
            assert len(warnings) == 1 and warnings[0].startswith("cannot use SCHED_FIFO 1: ")
        else:  # root or CAP_SYS_NICE: really on SCHED_FIFO 1
            assert got == {**NOTHING, "fifo": 1} and warnings == []
            assert os.sched_getscheduler(0) == os.SCHED_FIFO
            assert os.sched_getparam(0).sched_priority == 1
    finally:
        if os.sched_getscheduler(0) == os.SCHED_FIFO:
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    assert os.sched_getscheduler(0) != os.SCHED_FIFO


@pytest.mark.parametrize("priority", [100, 1000, -1, 2**40])
def test_an_impossible_priority_is_a_warning(restore, priority):
    got, warnings = realtime.apply(None, priority, False)
    assert got == NOTHING
    assert len(warnings) == 1
    assert warnings[0].startswith(f"cannot use SCHED_FIFO {priority}: ")
    assert os.sched_getscheduler(0) != os.SCHED_FIFO


def test_a_refused_scheduler_is_a_warning(restore, monkeypatch):
    def refuse(*_):
        raise PermissionError(errno.EPERM, "Operation not permitted")

    monkeypatch.setattr(os, "sched_setscheduler", refuse)
    got, warnings = realtime.apply(None, 80, False)
    assert got == NOTHING
    assert warnings == ["cannot use SCHED_FIFO 80: [Errno 1] Operation not permitted"]


def test_every_failure_is_reported(restore, monkeypatch):
    monkeypatch.setattr(os, "sched_setscheduler", lambda *_: (_ for _ in ()).throw(OSError()))
    monkeypatch.setattr(realtime.ctypes, "CDLL", FakeLibc(result=-1))
    monkeypatch.setattr(realtime.ctypes, "get_errno", lambda: errno.ENOMEM)
    got, warnings = realtime.apply(10**6, 50, True)
    assert got == NOTHING
    assert [w.split(":")[0] for w in warnings] == ["cannot pin to CPU 1000000",
                                                   "cannot use SCHED_FIFO 50",
                                                   "cannot lock memory"]


# -- niceness (in a child: a process cannot lower its niceness again without the privilege) --


def _apply_in_child(*args) -> tuple[dict, list[str]]:
    code = ("import json, sys; from juggle.runtime import realtime; "
            f"print(json.dumps(realtime.apply(*{args!r})))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=REPO_ROOT).stdout
    got, warnings = json.loads(out)
    return got, warnings


def test_niceness_takes_effect():
    start = os.getpriority(os.PRIO_PROCESS, 0)
    want = min(start + 5, 19)  # higher: allowed without the privilege
    got, warnings = _apply_in_child(None, None, False, want)
    assert (got, warnings) == ({**NOTHING, "nice": want}, [])


def test_a_refused_niceness_is_a_warning(monkeypatch):
    def refuse(*_):
        raise PermissionError(errno.EACCES, "Permission denied")

    monkeypatch.setattr(os, "setpriority", refuse)
    got, warnings = realtime.apply(None, None, False, -20)
    assert got == NOTHING
    assert warnings == ["cannot set niceness -20: [Errno 13] Permission denied"]


# -- memory locking (a fake libc) ------------------------------------------------------------


class FakeLibc:
    """Stands in for ctypes.CDLL: records the flags of mlockall and returns ``result``."""

    def __init__(self, result=0, missing=False):
        self.result, self.missing = result, missing
        self.calls: list[int] = []

    def __call__(self, name, use_errno=False):
        if self.missing:
            raise OSError(f"{name}: cannot open shared object file")
        assert use_errno
        return self

    def mlockall(self, flags):
        self.calls.append(flags)
        return self.result


def test_memory_locked(monkeypatch):
    libc = FakeLibc(0)
    monkeypatch.setattr(realtime.ctypes, "CDLL", libc)
    got, warnings = realtime.apply(None, None, True)
    assert got == {**NOTHING, "mlock": True} and warnings == []
    assert libc.calls == [realtime.MCL_CURRENT | realtime.MCL_FUTURE]


def test_memory_lock_refused_is_a_warning(monkeypatch):
    monkeypatch.setattr(realtime.ctypes, "CDLL", FakeLibc(-1))
    monkeypatch.setattr(realtime.ctypes, "get_errno", lambda: errno.EPERM)
    got, warnings = realtime.apply(None, None, True)
    assert got == NOTHING
    assert warnings == [f"cannot lock memory: [Errno {errno.EPERM}] {os.strerror(errno.EPERM)}"]


def test_no_libc_is_a_warning(monkeypatch):
    monkeypatch.setattr(realtime.ctypes, "CDLL", FakeLibc(missing=True))
    monkeypatch.setattr(realtime.ctypes.util, "find_library", lambda _: None)
    got, warnings = realtime.apply(None, None, True)
    assert got == NOTHING and warnings[0].startswith("cannot lock memory: libc.so.6")


# -- what the machine allows (grant) and the niceness as the normal scheduler's fallback ------


def test_grant_probes_fifo_and_leaves_the_scheduler_as_it_was(restore):
    before = os.sched_getscheduler(0), os.sched_getparam(0).sched_priority
    g = realtime.grant(1)
    assert (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority) == before
    assert g.cpus == frozenset(os.sched_getaffinity(0))
    assert g.fifo_max in (0, 1)
    if g.fifo_max == 0:
        assert g.why  # the message says why


def _grant_in_child(*prefix: str) -> dict:
    code = ("import dataclasses, json; from juggle.runtime import realtime; "
            "g = realtime.grant(80); print(json.dumps([g.fifo_max, g.nice_min, g.why]))")
    out = subprocess.run([*prefix, sys.executable, "-c", code], capture_output=True,
                         text=True, check=True, cwd=REPO_ROOT).stdout
    return json.loads(out)


@pytest.mark.skipif(os.geteuid() != 0 or shutil.which("setpriv") is None,
                    reason="needs root and setpriv to take the privilege away")
def test_without_cap_sys_nice_fifo_and_negative_niceness_are_refused():
    assert _grant_in_child()[:2] == [80, -20]  # root
    fifo_max, nice_min, why = _grant_in_child("setpriv", "--bounding-set=-sys_nice",
                                              "--inh-caps=-sys_nice")
    assert (fifo_max, nice_min) == (0, 0)
    assert why == "no CAP_SYS_NICE and RLIMIT_RTPRIO 0"


def test_niceness_is_the_fallback_of_a_refused_fifo(monkeypatch):
    monkeypatch.setattr(os, "sched_setscheduler",
                        lambda *_: (_ for _ in ()).throw(PermissionError(errno.EPERM, "no")))
    calls = []
    monkeypatch.setattr(os, "setpriority", lambda *a: calls.append(a))
    monkeypatch.setattr(os, "getpriority", lambda *_: 7)
    got, warnings = realtime.apply(None, 80, False, 7)
    assert calls == [(os.PRIO_PROCESS, 0, 7)] and got["nice"] == 7 and got["fifo"] is None
    assert warnings == ["cannot use SCHED_FIFO 80: [Errno 1] no"]


def test_niceness_is_left_alone_under_fifo(monkeypatch):
    monkeypatch.setattr(os, "sched_setscheduler", lambda *_: None)
    calls = []
    monkeypatch.setattr(os, "setpriority", lambda *a: calls.append(a))
    got, warnings = realtime.apply(None, 80, False, 19)
    assert calls == [] and got == {**NOTHING, "fifo": 80} and warnings == []
