"""The bus between processes: a spawned child (as the live run starts its processes) and a
process started independently (its own resource tracker)."""

import multiprocessing
import subprocess
import sys
from pathlib import Path

from juggle.hardware.canbus import ShmBus
from tests.hardware.canbus import node_proc
from tests.hardware.canbus.conftest import leftovers
from tests.hardware.canbus.node_proc import PING, PONG, frame, intact

ROOT = Path(__file__).resolve().parents[3]
PINGS = 300  # with 64-frame rings: a ping-pong never has more than one frame in flight


def test_ping_pong_with_a_spawned_child(owner):
    ctx = multiprocessing.get_context("spawn")
    ready, result = ctx.Event(), ctx.Queue()
    child = ctx.Process(target=node_proc.echo, args=(owner.channel, 1, PINGS, ready, result),
                        daemon=True)
    child.start()
    try:
        assert ready.wait(30), "the child did not open its node"
        bad = []
        with ShmBus(owner.channel, node=0) as host:
            for k in range(PINGS):
                host.send(frame(PING, k))
                msg = host.recv(timeout=10)
                if msg is None or not intact(msg, PONG, k):
                    bad.append((k, msg))
                    break
            errors, foreign, overruns = result.get(timeout=30)
            assert (host.overruns, host.received) == (0, PINGS)
        child.join(30)
        assert bad == [] and errors == [] and overruns == 0
        assert foreign is False  # it shares the owner's resource tracker
        assert child.exitcode == 0
        assert len(leftovers(owner.channel)) == 5  # the child's end unlinked nothing
    finally:
        if child.is_alive():
            child.kill()


def test_an_independent_process_attaches_foreign_and_leaves_the_bus(owner):
    with ShmBus(owner.channel, node=0) as host:
        # capture_output: run() returns once the child's resource tracker (which shares its
        # stderr) is gone too, i.e. after it would have unlinked what it thought leaked
        run = subprocess.run([sys.executable, "-m", "tests.hardware.canbus.node_proc",
                              owner.channel, "2", "20"], cwd=ROOT, capture_output=True,
                             text=True, timeout=60, check=True)
        assert run.stdout.strip() == "foreign", run.stderr
        assert "leaked" not in run.stderr
        got = [host.recv(0) for _ in range(20)]
        assert all(m is not None and intact(m, PONG, k) for k, m in enumerate(got))
        assert owner.holders()[2] == 0  # it released its node
    assert len(leftovers(owner.channel)) == 5

