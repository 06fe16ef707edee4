"""Every command line of the README's Usage block, run as a user runs it (a subprocess in the
repository): long runs in short variants, output files in a temporary directory, the lab's
lines against no lab (they must end in their documented one-line error). A README line
without an entry here fails the coverage test, so no documented command breaks unnoticed."""

from __future__ import annotations

import itertools
import os
import re
import shlex
import subprocess
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from juggle.config.loader import REPO_ROOT

README = REPO_ROOT / "README.md"
_channels = itertools.count()


def usage_commands() -> list[str]:
    """The command lines of the first bash block of the README's Usage section, without
    their comments."""
    text = README.read_text()
    section = text.split("\n## Usage\n", 1)[1].split("\n## ", 1)[0]
    block = section.split("```bash\n", 1)[1].split("```", 1)[0]
    out = []
    for line in block.splitlines():
        cmd = re.split(r"\s{2,}#", line, maxsplit=1)[0].strip()
        if cmd:
            out.append(cmd)
    return out


@dataclass(frozen=True)
class Case:
    """How a README line runs here: the argv (from the line and the workspace), the exit
    status it must end with, and what its output must say."""

    argv: Callable[[Workspace], list[str]]
    code: int = 0
    says: str = ""
    env: dict[str, str | None] | None = None


class Workspace:
    """A temporary directory with what the commands read (takes) and what they leave for
    each other (a run log, a sweep)."""

    def __init__(self, root: Path) -> None:
        self.root = root
        self.logs = root / "logs"
        self.logs.mkdir()
        self.run_dir: Path | None = None
        self.sweep_dir = root / "sweep"
        self.study_dir = root / "study"
        self._takes()

    def path(self, name: str) -> str:
        return str(self.root / name)

    def _takes(self) -> None:
        sys.path.insert(0, str(REPO_ROOT))
        try:
            from tests.io.test_takes import _scene, write_motive_csv
        finally:
            sys.path.pop(0)
        from juggle.io.takes import write_take_npz

        t, balls, _, _ = _scene(np.random.default_rng(0))
        write_motive_csv(self.root / "take.csv", t, balls)
        write_take_npz(self.root / "take.npz", t, [b for b in np.stack(balls, axis=1)])

    def logged(self) -> list[str]:
        return ["--set", f"logging.dir={self.logs}"]

    def newest_sim(self) -> str:
        sims = sorted(p for p in self.logs.iterdir() if p.is_dir() and p.name[:4] == "sim-")
        assert sims, f"no juggle sim log in {self.logs}"
        return str(sims[-1])

    def newest_run(self) -> str:
        runs = sorted(p for p in self.logs.iterdir() if p.is_dir() and p.name[:2] == "20")
        assert runs, f"no run log in {self.logs}"
        return str(runs[-1])


def _juggle(*args: str) -> Callable[[Workspace], list[str]]:
    return lambda ws: ["juggle", *args]


def _channel() -> str:
    return f"can.channel=juggle-readme-{os.getpid()}-{next(_channels)}"


CASES: dict[str, Case] = {
    "juggle --help": Case(_juggle("--help"), says="replay"),
    "juggle model": Case(_juggle("model"), says="funnel"),
    "juggle model --png arm.png": Case(lambda ws: ["juggle", "model", "--png",
                                                   ws.path("arm.png")]),
    "juggle model --png arm.png --q 0.3 -1.57 -1.2 1.2": Case(
        lambda ws: ["juggle", "model", "--png", ws.path("arm2.png"), "--q", "0.3", "-1.57",
                    "-1.2", "1.2"]),
    "juggle config show": Case(_juggle("config", "show"), says="planner:"),
    "juggle config show --set balls.count=1 --set control.kp=[200,200,100,100]": Case(
        _juggle("config", "show", "--set", "balls.count=1", "--set",
                "control.kp=[200,200,100,100]"), says="200.0"),
    "juggle config check config/sim.yaml": Case(_juggle("config", "check", "config/sim.yaml"),
                                                says="OK"),
    "juggle config doc": Case(_juggle("config", "doc"), says="planner.library"),
    "juggle track take.csv --out tracks.csv --catch-height 1.0": Case(
        lambda ws: ["juggle", "track", ws.path("take.csv"), "--out", ws.path("tracks.csv"),
                    "--catch-height", "1.0"], says="throws toward the robot"),
    "juggle track take.npz --out tracks.csv": Case(
        lambda ws: ["juggle", "track", ws.path("take.npz"), "--out", ws.path("tracks2.csv")]),
    "juggle track take.csv --up-axis z --yaw 90 --offset 0 0 0.5": Case(
        lambda ws: ["juggle", "track", ws.path("take.csv"), "--up-axis", "z", "--yaw", "90",
                    "--offset", "0", "0", "0.5"]),
    "juggle plan --png plan.png": Case(lambda ws: ["juggle", "plan", "--png",
                                                   ws.path("plan.png")], says="converged"),
    "juggle plan --set plan.catch=[0.4,-0.2] --set throw.target=[1.2,0.8,1.1] --compare": Case(
        _juggle("plan", "--set", "plan.catch=[0.4,-0.2]", "--set",
                "throw.target=[1.2,0.8,1.1]", "--compare"), says="IPOPT"),
    "juggle sim": Case(lambda ws: ["juggle", "sim", "--throws", "2", *ws.logged()],
                       says="success"),
    "juggle sim --balls 1 --throws 100 --seed 3 --json": Case(
        lambda ws: ["juggle", "sim", "--balls", "1", "--throws", "2", "--seed", "3", "--json",
                    *ws.logged()], says='"robot_success_rate"'),
    "juggle sim --frequency 0.5 --no-collisions": Case(
        lambda ws: ["juggle", "sim", "--frequency", "0.5", "--no-collisions", "--throws", "2",
                    *ws.logged()]),
    "juggle sim --throws 10 --record logs/session.mp4": Case(
        lambda ws: ["juggle", "sim", "--throws", "1", "--record", ws.path("session.mp4"),
                    *ws.logged()]),
    "juggle sim --viewer": Case(_juggle("sim", "--viewer"), code=2, says="needs a display",
                                env={"DISPLAY": None}),
    "juggle sweep --quick": Case(
        lambda ws: ["juggle", "sweep", "--quick", "--throws", "1", "--out",
                    ws.path("quick"), *ws.logged()], says="success_maps.png"),
    "juggle sweep": Case(
        lambda ws: ["juggle", "sweep", "--throws", "1", "--set", "sweep.frequencies=[0.5]",
                    "--out", str(ws.sweep_dir), *ws.logged()]),
    "juggle sweep --replot DIR": Case(lambda ws: ["juggle", "sweep", "--replot",
                                                  str(ws.sweep_dir)]),
    "juggle sweep --grid control.kp=[200,200,100,100],[300,300,150,150] --grid balls=1,3": Case(
        lambda ws: ["juggle", "sweep", "--grid", "control.kp=[200,200,100,100],[300,300,150,150]",
                    "--grid", "balls=1", "--throws", "1", "--out", ws.path("grid"),
                    *ws.logged()], says="success_per_point.png"),
    "juggle sweep --quick --ray": Case(
        lambda ws: ["juggle", "sweep", "--quick", "--throws", "1", "--workers", "2", "--ray",
                    "--out", ws.path("ray"), *ws.logged()], says="local Ray"),
    "juggle sim --participant 3 --condition 3": Case(
        lambda ws: ["juggle", "sim", "--participant", "3", "--condition", "3", "--set",
                    "study.attempts=[50,20,2]", "--set", "study.discard=0", "--json",
                    *ws.logged()], says='"protocol"'),
    "juggle study --participants 8": Case(
        lambda ws: ["juggle", "study", "--participants", "1", "--conditions", "1", "--set",
                    "study.attempts=[2,20,50]", "--set", "study.discard=0", "--out",
                    str(ws.study_dir), *ws.logged()], says="Table II"),
    "juggle report DIR": Case(lambda ws: ["juggle", "report", str(ws.study_dir / "sessions"),
                                          "--out", ws.path("report")], says="Table I"),
    "juggle run": Case(lambda ws: ["juggle", "run", "--duration", "3", *ws.logged()],
                       says="stopped: --duration 3 s elapsed"),
    "juggle run --headless --duration 60": Case(
        lambda ws: ["juggle", "run", "--headless", "--duration", "6", *ws.logged()],
        says="stopped: --duration 6 s elapsed"),
    "juggle replay logs/20261213-150102": Case(lambda ws: ["juggle", "replay",
                                                           ws.newest_run()], says="identical"),
    "juggle replay DIR --set planner.jerk_weight=0.01 --strict": Case(
        lambda ws: ["juggle", "replay", ws.newest_run(), "--set", "planner.jerk_weight=0.01",
                    "--strict"], code=1, says="differ"),
    "juggle export LOGDIR": Case(lambda ws: ["juggle", "export", ws.newest_sim(), "--out",
                                             ws.path("sim.mcap")], says="/arm/control"),
    "juggle run --foxglove --foxglove-port 8765": Case(
        lambda ws: ["juggle", "run", "--foxglove", "--foxglove-port", "0", "--headless",
                    "--duration", "4", *ws.logged()], says="Foxglove: ws://127.0.0.1:"),
    "juggle run config/sil.yaml --headless --duration 30": Case(
        lambda ws: ["juggle", "run", "config/sil.yaml", "--headless", "--duration", "5",
                    "--set", _channel(), *ws.logged()], says="stopped: --duration 5 s elapsed"),
    "juggle run --set runtime.mocap_source=natnet": Case(
        lambda ws: ["juggle", "run", "--set", "runtime.mocap_source=natnet", "--headless",
                    "--duration", "3", *ws.logged()], says="stopped: --duration 3 s elapsed"),
    "juggle config check config/lab.yaml": Case(_juggle("config", "check", "config/lab.yaml"),
                                                says="OK"),
    # the lab's lines without the lab: their documented errors, one line each
    "juggle wam check config/lab.yaml": Case(_juggle("wam", "check", "config/lab.yaml"),
                                             code=2, says="cannot open the CAN bus"),
    "juggle mocap listen config/lab.yaml --save take.npz": Case(
        lambda ws: ["juggle", "mocap", "listen", "config/lab.yaml", "--save",
                    ws.path("lab.npz"), "--set", "natnet.connect_timeout=0.5"], code=2,
        says="juggle: error: NatNet"),
    "juggle run config/lab.yaml": Case(
        lambda ws: ["juggle", "run", "config/lab.yaml", "--headless", "--duration", "3",
                    *ws.logged()], code=1, says="cannot open the CAN bus"),
    "python tools/bench.py [NAME ...] [--json]": Case(
        lambda ws: [sys.executable, "tools/bench.py", "kinematics", "--json"],
        says='"machine_reference_us"'),
    "python tools/make_model.py": Case(
        lambda ws: [sys.executable, "tools/make_model.py", "--out", ws.path("wam.xml")],
        says="wrote"),
}
# commands that read what an earlier one wrote (in README order they come after it)
NEEDS = {"juggle sweep --replot DIR": "juggle sweep",
         "juggle export LOGDIR": "juggle sim",
         "juggle report DIR": "juggle study --participants 8",
         "juggle replay logs/20261213-150102": "juggle run --headless --duration 60",
         "juggle replay DIR --set planner.jerk_weight=0.01 --strict":
             "juggle run --headless --duration 60"}


def test_every_usage_line_has_a_case():
    lines = usage_commands()
    assert len(lines) >= 20
    missing = [c for c in lines if c not in CASES]
    stale = [c for c in CASES if c not in lines]
    assert not missing, f"README usage lines without a case in tests/test_readme.py: {missing}"
    assert not stale, f"cases for lines no longer in the README: {stale}"


@pytest.fixture(scope="module")
def ws(tmp_path_factory):
    return Workspace(tmp_path_factory.mktemp("readme"))


@pytest.mark.parametrize("line", usage_commands())
def test_usage_line_runs(line, ws):
    case = CASES[line]
    need = NEEDS.get(line)
    if need is not None:  # what this one reads, also when it runs alone
        if line.startswith("juggle replay"):
            _ensure(ws, "juggle run --headless --duration 60",
                    lambda: any((d / "channels.json").exists() for d in ws.logs.glob("20*")))
        elif line.startswith("juggle report"):
            _ensure(ws, need, lambda: (ws.study_dir / "sessions").exists())
        elif line.startswith("juggle export"):
            _ensure(ws, need, lambda: any(ws.logs.glob("sim-*/channels.json")))
        else:
            _ensure(ws, need, lambda: (ws.sweep_dir / "points").exists())
    argv = case.argv(ws)
    if argv[0] == "juggle":
        argv = [sys.executable, "-m", "juggle.cli.main", *argv[1:]]
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    for k, v in (case.env or {}).items():
        if v is None:
            env.pop(k, None)
        else:
            env[k] = v
    proc = subprocess.run(argv, capture_output=True, text=True, env=env, cwd=REPO_ROOT,
                          timeout=600)
    out = proc.stdout + proc.stderr
    shown = f"$ {shlex.join(argv)}\n{out[-3000:]}"
    assert proc.returncode == case.code, shown
    assert case.says in out, shown
    if case.code == 2:  # a user error: one line, no traceback
        assert "Traceback" not in proc.stderr, shown
        assert len(proc.stderr.strip().splitlines()) == 1, shown


def _ensure(ws: Workspace, line: str, done: Callable[[], bool]) -> None:
    """Run README line ``line`` (its case) unless ``done()`` already holds."""
    if done():
        return
    argv = CASES[line].argv(ws)
    argv = [sys.executable, "-m", "juggle.cli.main", *argv[1:]]
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    proc = subprocess.run(argv, capture_output=True, text=True, env=env, cwd=REPO_ROOT,
                          timeout=600)
    assert proc.returncode == 0 and done(), proc.stdout + proc.stderr
