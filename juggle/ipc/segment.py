"""One shared-memory block with an owner, and the Python 3.11 pitfalls around it.

The owner (the supervisor) creates every segment and is the only one that unlinks it; the
processes attach by name. Two pitfalls of ``multiprocessing.shared_memory`` are handled here
(measured on Python 3.11, see ``../shared/reference/runtime-notes.md``):

- **Resource tracker (CPython gh-82300).** A process that attaches registers the segment with
  *its* resource tracker, which unlinks it when the process ends. Processes started by the
  owner's ``multiprocessing`` share the owner's tracker, so attaching there is harmless (and
  must not unregister: the owner's unlink would then fail). A process started any other way
  must pass ``foreign=True``, which unregisters after attaching (Python 3.13+: ``track=False``).
- **Views before close.** ``close()`` while numpy views of the buffer exist gives no error, and
  touching such a view afterwards crashes the interpreter. A :class:`Segment` hands out views
  only through :meth:`Segment.array` and drops them before closing; a closed channel raises
  :class:`~juggle.ipc.layout.ChannelError` instead of touching freed memory.
"""

from __future__ import annotations

import contextlib
import platform
import sys
from multiprocessing import resource_tracker, shared_memory

import numpy as np

from juggle.ipc.layout import ChannelError

_TSO = ("x86_64", "amd64", "i386", "i686", "x86")


def memory_ordering_ok(machine: str | None = None) -> bool:
    """True on CPUs whose memory model makes the seqlock correct with plain stores (x86 TSO)."""
    return (machine or platform.machine()).lower() in _TSO


class Segment:
    """A named shared-memory block. Use :meth:`create` (owner) or :meth:`attach` (users)."""

    def __init__(self, shm: shared_memory.SharedMemory, owner: bool, label: str) -> None:
        self._shm: shared_memory.SharedMemory | None = shm
        self._raw = shm
        self._unlinked = False
        self.owner = owner
        self.label = label
        self.name = shm.name
        self.size = shm.size
        self._views: list[np.ndarray] = []
        self._bytes: list[memoryview] = []

    @classmethod
    def create(cls, name: str, size: int, label: str = "") -> Segment:
        """Create a segment of ``size`` bytes (zeroed by the system); the caller owns it."""
        try:
            shm = shared_memory.SharedMemory(name=name, create=True, size=size)
        except FileExistsError as exc:
            raise ChannelError(f"channel {label or name}: shared memory {name!r} exists already "
                               "(another run, or a crashed one: remove /dev/shm/" f"{name})") \
                from exc
        return cls(shm, True, label or name)

    @classmethod
    def attach(cls, name: str, label: str = "", foreign: bool = False) -> Segment:
        """Attach to an existing segment. ``foreign``: this process was not started by the
        owner's multiprocessing (then its resource tracker must not own the segment)."""
        try:
            if sys.version_info >= (3, 13) and foreign:
                shm = shared_memory.SharedMemory(name=name, track=False)  # type: ignore[call-arg]
            else:
                shm = shared_memory.SharedMemory(name=name)
                if foreign:
                    resource_tracker.unregister(shm._name, "shared_memory")  # type: ignore[attr-defined]
        except FileNotFoundError as exc:
            raise ChannelError(f"channel {label or name}: no shared memory {name!r} (is the "
                               "supervisor running?)") from exc
        return cls(shm, False, label or name)

    @property
    def closed(self) -> bool:
        return self._shm is None

    def array(self, dtype: np.dtype | type, count: int, offset: int) -> np.ndarray:
        """A numpy view of ``count`` items of ``dtype`` at byte ``offset``; dropped at close."""
        if self._shm is None:
            raise ChannelError(f"channel {self.label}: closed")
        dt = np.dtype(dtype)
        if offset + dt.itemsize * count > self.size:
            raise ChannelError(f"channel {self.label}: view past the segment's end")
        view = np.ndarray((count,), dtype=dt, buffer=self._shm.buf, offset=offset)
        self._views.append(view)
        return view

    def bytes_view(self, offset: int, size: int) -> memoryview:
        """A memoryview of ``size`` bytes at ``offset`` (released at close)."""
        if self._shm is None:
            raise ChannelError(f"channel {self.label}: closed")
        if offset + size > self.size:
            raise ChannelError(f"channel {self.label}: view past the segment's end")
        buf = self._shm.buf
        assert buf is not None  # an open segment has its buffer
        mv = buf[offset:offset + size]
        self._bytes.append(mv)
        return mv

    def close(self) -> None:
        """Drop the views and detach (idempotent). Users of the views must be gone."""
        shm, self._shm = self._shm, None
        if shm is None:
            return
        self._views.clear()
        for mv in self._bytes:
            mv.release()
        self._bytes.clear()
        shm.close()

    def unlink(self) -> None:
        """Remove the segment from the system (owner only; idempotent)."""
        if not self.owner:
            raise ChannelError(f"channel {self.label}: only its owner unlinks it")
        self.close()
        if self._unlinked:
            return
        self._unlinked = True
        with contextlib.suppress(FileNotFoundError):
            self._raw.unlink()
