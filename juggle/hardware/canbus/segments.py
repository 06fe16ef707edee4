"""The bus's shared memory: a control table and one ring per node, and the owner's handle.

A bus on channel ``C`` with ``N`` nodes is ``N + 1`` POSIX shared-memory segments (files in
/dev/shm on Linux), created by one owner (:func:`create_bus`) and unlinked by it
(:meth:`BusOwner.close`):

- ``C-node0`` ... ``C-node{N-1}``: one :class:`~juggle.ipc.Ring` of
  :data:`~juggle.hardware.canbus.frame.FRAME` records per node. Its node is its only writer;
  every other node reads it, which makes a broadcast bus.
- ``C-bus``: the control table, uint64 words: 0 magic, 1 layout version, 2 nodes, 3 ring
  capacity, 4 frame size, 5 the owner's pid, 6-7 the owner's resource-tracker pipe
  (``st_dev``, ``st_ino``), 8 state (1 open, 2 closed by the owner), 9-15 reserved, then one
  word per node: the pid holding it (0: free; informational). The owner writes the magic
  last: a table with its magic has all its rings.

**Node claims.** A node is held through an exclusive ``flock`` on its ring's file, taken
without waiting (:func:`claim_node`): atomic between any processes, and released by the
kernel when the holder closes it or dies, so a crashed node never blocks its index. Linux
only (it needs /dev/shm); where that file does not exist there is no claim, and two buses on
one node would both write its ring (a misconfiguration this cannot then detect).

**Attaching independently started processes.** Python 3.11's resource tracker of a process
that attaches a segment unlinks it when that process ends, unless the process shares the
owner's tracker (a child started by the owner's ``multiprocessing``); see
:mod:`juggle.ipc.segment`. :func:`attaches_foreign` tells the two apart by the tracker's
pipe, whose identity the owner writes into the table.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import re
import sys
import warnings
from dataclasses import dataclass
from multiprocessing import resource_tracker
from pathlib import Path

import numpy as np

from juggle.hardware.canbus.frame import FRAME
from juggle.ipc import ChannelError, Segment, memory_ordering_ok
from juggle.ipc.channels import ChannelSpec, create_all, unlink_all

SHM_DIR = Path("/dev/shm")
MAGIC = int.from_bytes(b"JGLCANB1", "little")
VERSION = 1
HEADER_WORDS = 16
MAX_NODES = 64
OPEN, CLOSED = 1, 2
_CHANNEL = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,199}")
(W_MAGIC, W_VERSION, W_NODES, W_CAPACITY, W_ITEMSIZE, W_OWNER, W_TRACKER_DEV, W_TRACKER_INO,
 W_STATE) = range(9)


@dataclass(frozen=True)
class BusSpec:
    """A bus: its ``channel`` name, ``nodes`` (rings) and ring ``capacity`` [frames]. A
    picklable value; the segment names derive from it."""

    channel: str
    nodes: int = 4
    capacity: int = 1024

    def __post_init__(self) -> None:
        if not _CHANNEL.fullmatch(self.channel):
            raise ChannelError(f"bus channel {self.channel!r}: use 1-200 letters, digits, "
                               "'_', '.', '-' (a shared-memory name), starting with a letter "
                               "or digit")
        if not 1 <= self.nodes <= MAX_NODES:
            raise ChannelError(f"bus {self.channel}: nodes {self.nodes} (1..{MAX_NODES})")
        if self.capacity < 2:
            raise ChannelError(f"bus {self.channel}: capacity {self.capacity} (at least 2)")

    @property
    def control_name(self) -> str:
        return f"{self.channel}-bus"

    def ring_spec(self, node: int) -> ChannelSpec:
        return ChannelSpec(f"node{node}", FRAME, self.capacity)

    def ring_name(self, node: int) -> str:
        return self.ring_spec(node).segment_name(self.channel)

    def segment_names(self) -> list[str]:
        return [self.control_name, *(self.ring_name(k) for k in range(self.nodes))]


def control_bytes(nodes: int) -> int:
    return 8 * (HEADER_WORDS + nodes)


def _tracker_pipe() -> tuple[int, int] | None:
    """(st_dev, st_ino) of this process's resource-tracker pipe, if it has one."""
    fd = getattr(resource_tracker._resource_tracker, "_fd", None)  # private: no public getter
    if fd is None:
        return None
    try:
        st = os.fstat(fd)
    except OSError:
        return None
    return st.st_dev, st.st_ino


class BusOwner:
    """The owner's handle of a bus (from :func:`create_bus`): :meth:`close` marks the bus
    closed and unlinks every segment. A context manager."""

    def __init__(self, spec: BusSpec, control: Segment, rings: dict[str, Segment]) -> None:
        self.spec = spec
        self._control = control
        self._rings = rings
        self._words = control.array(np.uint64, HEADER_WORDS + spec.nodes, 0)

    @property
    def channel(self) -> str:
        return self.spec.channel

    @property
    def closed(self) -> bool:
        return self._control.closed

    def holders(self) -> list[int]:
        """The pid holding each node (0: free) as the table says."""
        if self.closed:
            raise ChannelError(f"bus {self.channel}: closed")
        return [int(p) for p in self._words[HEADER_WORDS:]]

    def close(self) -> None:
        """Mark the bus closed (attached nodes then raise on use) and unlink its segments;
        idempotent. Nodes still attached keep their mappings until they shut down."""
        if self._control.closed:
            return
        self._words[W_STATE] = CLOSED
        del self._words
        self._control.unlink()
        unlink_all(self._rings)

    def __enter__(self) -> BusOwner:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def create_bus(channel: str, nodes: int = 4, capacity: int = 1024) -> BusOwner:
    """Create the bus ``channel`` with ``nodes`` rings of ``capacity`` frames each (the
    owner's job, once per run); on failure nothing is left behind. Raises
    :class:`~juggle.ipc.ChannelError` if a segment of that name exists (see
    :func:`unlink_stale`)."""
    spec = BusSpec(channel, nodes, capacity)
    if not memory_ordering_ok():
        warnings.warn(f"bus {channel}: this CPU is not x86-64, the rings' memory ordering is "
                      "unverified (see juggle.ipc)", stacklevel=2)
    rings = create_all([spec.ring_spec(k) for k in range(nodes)], channel)
    try:
        control = Segment.create(spec.control_name, control_bytes(nodes), spec.control_name)
    except BaseException:
        unlink_all(rings)
        raise
    words = control.array(np.uint64, HEADER_WORDS, 0)
    words[W_VERSION:W_STATE + 1] = [VERSION, nodes, capacity, FRAME.itemsize, os.getpid(),
                                    *(_tracker_pipe() or (0, 0)), OPEN]
    words[W_MAGIC] = MAGIC  # last: the table is complete
    del words
    return BusOwner(spec, control, rings)


def read_table(channel: str) -> np.ndarray | None:
    """A copy of the header words of bus ``channel``'s control table, read from its file
    (without attaching, so no resource tracker is involved); None if there is no such file
    or it is no complete bus table."""
    path = SHM_DIR / BusSpec(channel).control_name
    try:
        raw = path.read_bytes()[:8 * HEADER_WORDS]
    except OSError:
        return None
    if len(raw) < 8 * HEADER_WORDS:
        return None
    words = np.frombuffer(raw, dtype=np.uint64).copy()
    return words if int(words[W_MAGIC]) == MAGIC else None


def attaches_foreign(header: np.ndarray | None) -> bool:
    """Whether this process must attach ``foreign`` (not under the owner's resource
    tracker): always on Python 3.13+ (``track=False`` is clean), otherwise unless this
    process shares the tracker the owner recorded. Without a header (no /dev/shm): True,
    the harmless error (a child of the owner would only make the owner's tracker print a
    KeyError at the unlink)."""
    if sys.version_info >= (3, 13) or header is None:
        return True
    mine = _tracker_pipe()
    owner = (int(header[W_TRACKER_DEV]), int(header[W_TRACKER_INO]))
    return mine is None or owner == (0, 0) or mine != owner


def claim_node(spec: BusSpec, node: int, holder: int = 0) -> int | None:
    """Hold ``node`` of ``spec``: an exclusive non-blocking ``flock`` on its ring file.
    Returns the file descriptor (close it to release), or None where the file is not in
    /dev/shm (no claim possible). Raises :class:`~juggle.ipc.ChannelError` if another bus
    holds the node (``holder``: the pid the table names, for the message)."""
    try:
        fd = os.open(SHM_DIR / spec.ring_name(node), os.O_RDWR | os.O_CLOEXEC)
    except FileNotFoundError:
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        who = f" (pid {holder})" if holder else ""
        raise ChannelError(f"bus {spec.channel}: node {node} is in use{who}; each node "
                           "belongs to one bus instance") from None
    return fd


def node_free(spec: BusSpec, node: int) -> bool:
    """Whether ``node`` is free now (a claim could succeed; it may be taken a moment later)."""
    try:
        fd = claim_node(spec, node)
    except ChannelError:
        return False
    if fd is not None:
        os.close(fd)
    return True


def available_channels() -> list[str]:
    """The channels of the complete bus tables in /dev/shm."""
    found = []
    with contextlib.suppress(OSError):
        for path in sorted(SHM_DIR.glob("*-bus")):
            channel = path.name[:-4]
            with contextlib.suppress(ChannelError):
                if read_table(channel) is not None:
                    found.append(channel)
    return found


def unlink_stale(channel: str, nodes: int | None = None) -> list[str]:
    """Remove the segments of bus ``channel`` left by a crashed owner; returns the names
    removed. Refuses while the owner named in the table is alive. ``nodes``: how many rings
    to look for when the table is gone (default :data:`MAX_NODES`)."""
    spec = BusSpec(channel)
    header = read_table(channel)
    if header is not None:
        owner = int(header[W_OWNER])
        if int(header[W_STATE]) == OPEN and _alive(owner):
            raise ChannelError(f"bus {channel}: its owner (pid {owner}) is alive; it unlinks "
                               "the bus itself")
        nodes = int(header[W_NODES])
    names = [spec.control_name, *(f"{channel}-node{k}" for k in range(nodes or MAX_NODES))]
    removed = []
    for name in names:
        with contextlib.suppress(FileNotFoundError):
            (SHM_DIR / name).unlink()
            removed.append(name)
    return removed


def _alive(pid: int) -> bool:
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except (ProcessLookupError, OverflowError):
        return False
    except PermissionError:
        return True
    return True
