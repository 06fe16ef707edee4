"""``ShmBus``: a python-can bus between processes over the shared-memory rings.

``can.Bus(interface="juggle_shm", channel="juggle-sil", node=1)`` (the ``can.interface``
entry point in pyproject.toml) attaches node 1 of the bus the owner made with
:func:`~juggle.hardware.canbus.segments.create_bus`. The control process and the WAM
emulator each open one node, as the host and the pucks share the lab's CAN bus.

- **send** appends the frame to this node's ring and returns: it never blocks (``timeout``
  is accepted and ignored), there is no arbitration, no ACK and no bus load. A full ring
  overwrites its oldest frame; the readers that fall behind lose the oldest and count them
  (:attr:`ShmBus.overruns`).
- **receive** reads the other nodes' rings (and its own with ``receive_own_messages``):
  frames of one sender arrive in their order, without loss unless overrun; the frames found
  pending at one poll are merged by the senders' ``time.monotonic_ns()``. A frame sent
  before this bus attached is not received (as on a real bus).
- **blocking**: ``recv(timeout)`` polls: without sleeping for its first ``spin`` [s]
  (default 0.3 ms: a reply on this bus comes within about 0.1 ms, and a process that sleeps
  may wake milliseconds late on a loaded machine), then sleeping ``poll_interval`` [s]
  between polls (0: spin throughout). ``timeout=None`` waits for ever, 0 polls once and
  never spins. A spinning recv holds the GIL up to ``sys.getswitchinterval()`` at a time.
- **filters**: python-can's software filtering (``can_filters``) in :meth:`can.BusABC.recv`.
- **errors and state**: error frames travel as any frame (``is_error_frame``), but the bus
  makes none (no bit errors, no error counters) and :attr:`state` is always ACTIVE. Once the
  owner has closed the bus, send and recv raise :class:`can.CanOperationError`.
- **threads**: one lock for sending (python-can's periodic tasks send from a thread), one
  for receiving; :meth:`shutdown` takes both.
"""

from __future__ import annotations

import contextlib
import os
import threading
import time
from collections import deque
from typing import Any

import numpy as np
from can import BusABC, CanInitializationError, CanOperationError, CanProtocol, Message
from can.typechecking import AutoDetectedConfig, CanFilters

from juggle.hardware.canbus.frame import FRAME, pack, unpack
from juggle.hardware.canbus.rings import Frame, FrameReader, FrameRing
from juggle.hardware.canbus.segments import (
    HEADER_WORDS,
    MAGIC,
    OPEN,
    VERSION,
    W_CAPACITY,
    W_ITEMSIZE,
    W_MAGIC,
    W_NODES,
    W_STATE,
    W_VERSION,
    BusSpec,
    attaches_foreign,
    available_channels,
    claim_node,
    read_table,
)
from juggle.ipc import ChannelError, Segment

INTERFACE = "juggle_shm"
POLL_INTERVAL = 50e-6  # [s] sleep between polls of a waiting recv
SPIN = 300e-6  # [s] polls without sleeping at the start of a waiting recv (a reply's wait)


class ShmBus(BusABC):
    """Node ``node`` (0..N-1) of the shared-memory CAN bus ``channel``.

    - ``node=None`` takes the first free node (a string, as config files give, is parsed).
    - ``receive_own_messages``: also receive the frames this node sends (``is_rx=False``).
    - ``spin``, ``poll_interval`` [s]: how a waiting :meth:`recv` polls (module notes).
    - ``preserve_timestamps``: send a message's own ``timestamp``, not ``time.time()``.
    - ``foreign``: attach outside the owner's resource tracker (default: found out, see
      :func:`~juggle.hardware.canbus.segments.attaches_foreign`).
    - other keyword arguments (``bitrate``, ...) are accepted and ignored.

    Raises :class:`can.CanInitializationError` if the bus does not exist, or the node is
    out of range or in use."""

    def __init__(self, channel: str, node: int | str | None = None,
                 receive_own_messages: bool = False, poll_interval: float = POLL_INTERVAL,
                 spin: float = SPIN,
                 preserve_timestamps: bool = False, foreign: bool | None = None,
                 can_filters: CanFilters | None = None, **kwargs: Any) -> None:
        self._segments: list[Segment] = []
        self._claim: int | None = None
        self._pending: deque[Message] = deque()
        self._send_lock = threading.Lock()
        self._recv_lock = threading.Lock()
        self.receive_own_messages = bool(receive_own_messages)
        self.preserve_timestamps = bool(preserve_timestamps)
        self.poll_interval = float(poll_interval)
        self.spin = float(spin)
        self.sent = 0
        self.node = -1
        self._lost = self._read = 0  # the readers' counts, kept at shutdown
        self._can_protocol = CanProtocol.CAN_20
        self.channel_info = f"juggle_shm bus {channel}"
        try:
            self._attach(str(channel), None if node is None else int(node), foreign)
        except ChannelError as exc:
            self._detach()
            raise CanInitializationError(str(exc)) from exc
        except BaseException:
            self._detach()
            raise
        self.channel_info = f"juggle_shm bus {self.spec.channel}, node {self.node}"
        super().__init__(channel=channel, can_filters=can_filters, **kwargs)

    # -- attaching ----------------------------------------------------------------------------

    def _attach(self, channel: str, node: int | None, foreign: bool | None) -> None:
        spec = BusSpec(channel)
        header = read_table(channel)
        if foreign is None:
            foreign = attaches_foreign(header)
        self.foreign = foreign
        try:
            control = Segment.attach(spec.control_name, spec.control_name, foreign=foreign)
        except ChannelError:
            raise ChannelError(f"bus {channel}: does not exist (its owner creates it with "
                               "create_bus)") from None
        self._segments.append(control)
        hdr = control.array(np.uint64, HEADER_WORDS, 0)
        if int(hdr[W_MAGIC]) != MAGIC or int(hdr[W_VERSION]) != VERSION \
                or int(hdr[W_ITEMSIZE]) != FRAME.itemsize:
            raise ChannelError(f"bus {channel}: {spec.control_name} is no complete "
                               f"juggle_shm bus table of version {VERSION}")
        nodes, capacity = int(hdr[W_NODES]), int(hdr[W_CAPACITY])
        self.spec = spec = BusSpec(channel, nodes, capacity)
        self._holders = control.array(np.uint64, nodes, 8 * HEADER_WORDS)
        self._state = control.bytes_view(8 * W_STATE, 8).cast("Q")
        self._check_open()
        if node is None:
            node = self._claim_first_free(spec)
        else:
            if not 0 <= node < nodes:
                raise ChannelError(f"bus {channel}: node {node} out of range (0..{nodes - 1})")
            self._claim = claim_node(spec, node, int(self._holders[node]))
        self.node = node
        self._holders[node] = os.getpid()

        def ring_segment(k: int) -> Segment:
            name = spec.ring_name(k)
            seg = Segment.attach(name, f"{channel}/node{k}", foreign=foreign)
            self._segments.append(seg)
            return seg

        self._ring = FrameRing(ring_segment(node), capacity)
        heard = [k for k in range(nodes) if k != node or self.receive_own_messages]
        self._readers = [FrameReader(ring_segment(k), capacity, from_start=False)
                         for k in heard]

    def _claim_first_free(self, spec: BusSpec) -> int:
        for k in range(spec.nodes):
            try:
                self._claim = claim_node(spec, k)
            except ChannelError:
                continue
            if self._claim is None:
                raise ChannelError(f"bus {spec.channel}: node=None needs /dev/shm to claim a "
                                   "node; give the node index")
            return k
        raise ChannelError(f"bus {spec.channel}: all {spec.nodes} nodes are in use")

    def _check_open(self) -> None:
        state = getattr(self, "_state", None)
        if state is None:
            raise CanOperationError(f"{self.channel_info}: shut down")
        if state[0] != OPEN:
            raise CanOperationError(f"{self.channel_info}: the bus was closed by its owner")

    # -- python-can's interface ---------------------------------------------------------------

    @property
    def nodes(self) -> int:
        return self.spec.nodes

    @property
    def overruns(self) -> int:
        """Frames this node lost because a sender's ring lapped it (the oldest ones)."""
        return self._lost + sum(r.dropped for r in vars(self).get("_readers", ()))

    @property
    def received(self) -> int:
        """Frames read from the rings (before python-can's filters)."""
        return self._read + sum(r.received for r in vars(self).get("_readers", ()))

    def send(self, msg: Message, timeout: float | None = None) -> None:
        """Append ``msg`` to this node's ring (never blocks; ``timeout`` is ignored). Raises
        :class:`~juggle.hardware.canbus.frame.FrameError` (a ValueError) for a frame classic
        CAN cannot carry, :class:`can.CanOperationError` once shut down or closed."""
        with self._send_lock:
            self._check_open()
            arb, dlc, flags, data = pack(msg)
            t = msg.timestamp if self.preserve_timestamps else time.time()
            self._ring.publish_frame(t, time.monotonic_ns(), arb, dlc, flags, self.node, data)
            self.sent += 1

    def _recv_internal(self, timeout: float | None) -> tuple[Message | None, bool]:
        start = time.monotonic()
        deadline = None if timeout is None else start + timeout
        spin_until = start + self.spin
        while True:
            with self._recv_lock:
                if not self._pending:
                    self._check_open()
                    self._poll()
                if self._pending:
                    return self._pending.popleft(), False
            now = time.monotonic()
            if deadline is not None and now >= deadline:
                return None, False
            if now < spin_until or self.poll_interval <= 0:
                continue  # spinning (holds the GIL up to sys.getswitchinterval())
            time.sleep(self.poll_interval if deadline is None
                       else min(self.poll_interval, deadline - now))

    def _poll(self) -> None:
        """Move every frame pending in the rings to :attr:`_pending`, merged by send time."""
        batches = [r.frames() for r in self._readers if r.waiting]
        batches = [b for b in batches if b]
        if not batches:
            return
        recs: list[Frame] = batches[0]
        if len(batches) > 1:  # by (mono, node, seq)
            recs = sorted((f for b in batches for f in b), key=lambda f: (f[2], f[6], f[0]))
        me, channel, pending = self.node, self.spec.channel, self._pending
        for _seq, t, _mono, arb, dlc, flags, node, data in recs:
            pending.append(unpack(arb, dlc, flags, data, t, channel, node != me))

    def shutdown(self) -> None:
        """Release the node and detach (idempotent). The owner's segments stay."""
        if self._is_shutdown:
            return
        super().shutdown()  # stops the periodic tasks first: they send
        with self._send_lock, self._recv_lock:
            self._detach()

    def _detach(self) -> None:
        holders = vars(self).pop("_holders", None)
        if holders is not None and self.node >= 0 and int(holders[self.node]) == os.getpid():
            holders[self.node] = 0
        del holders
        vars(self).pop("_state", None)
        readers = vars(self).pop("_readers", [])
        self._lost += sum(r.dropped for r in readers)
        self._read += sum(r.received for r in readers)
        for end in [*readers, vars(self).pop("_ring", None)]:
            if end is not None:
                end.close()
        for seg in self._segments:
            seg.close()
        self._segments.clear()
        if self._claim is not None:
            with contextlib.suppress(OSError):
                os.close(self._claim)
            self._claim = None

    @staticmethod
    def _detect_available_configs() -> list[AutoDetectedConfig]:
        """One config per bus table in /dev/shm (``node`` left to the caller: None takes a
        free one)."""
        return [{"interface": INTERFACE, "channel": ch} for ch in available_channels()]
