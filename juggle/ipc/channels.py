"""The channel table of a run: which channels exist, their layouts, and who opens what.

A :class:`ChannelSpec` is a value (picklable: it travels to the processes at their start). The
owner calls :func:`create_all` once; each process opens its ends with :func:`open_writer` and
:func:`open_reader` by name.
"""

from __future__ import annotations

import os
import secrets
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from juggle.ipc.layout import ChannelError
from juggle.ipc.ring import Ring, RingReader, ring_bytes
from juggle.ipc.segment import Segment
from juggle.ipc.slot import Slot, slot_bytes


@dataclass(frozen=True)
class ChannelSpec:
    """One channel: ``name``, record ``dtype``, and ``capacity`` (records of a ring; 0 for a
    latest-value slot)."""

    name: str
    dtype: np.dtype
    capacity: int = 0

    @property
    def is_ring(self) -> bool:
        return self.capacity > 0

    @property
    def nbytes(self) -> int:
        return ring_bytes(self.dtype, self.capacity) if self.is_ring else slot_bytes(self.dtype)

    def segment_name(self, prefix: str) -> str:
        return f"{prefix}-{self.name}"


def new_prefix() -> str:
    """A run's segment prefix, unique on this machine (``juggle-<pid>-<random>``)."""
    return f"juggle-{os.getpid()}-{secrets.token_hex(3)}"


def create_all(specs: Iterable[ChannelSpec], prefix: str) -> dict[str, Segment]:
    """Create every channel's segment (the owner's job); on failure none is left behind."""
    made: dict[str, Segment] = {}
    try:
        for spec in specs:
            if spec.name in made:
                raise ChannelError(f"channel {spec.name}: declared twice")
            made[spec.name] = Segment.create(spec.segment_name(prefix), spec.nbytes, spec.name)
    except BaseException:
        for seg in made.values():
            seg.unlink()
        raise
    return made


def unlink_all(segments: dict[str, Segment]) -> None:
    """Unlink every segment (the owner, at the end; idempotent)."""
    for seg in segments.values():
        seg.unlink()


def _attach(spec: ChannelSpec, prefix: str, foreign: bool) -> Segment:
    return Segment.attach(spec.segment_name(prefix), spec.name, foreign=foreign)


def open_writer(spec: ChannelSpec, prefix: str, foreign: bool = False) -> Slot | Ring:
    """The writing end of ``spec`` (one per channel in the whole run)."""
    seg = _attach(spec, prefix, foreign)
    if spec.is_ring:
        return Ring(seg, spec.dtype, spec.capacity)
    return Slot(seg, spec.dtype, writer=True)


def open_reader(spec: ChannelSpec, prefix: str, foreign: bool = False,
                from_start: bool = True) -> Slot | RingReader:
    """A reading end of ``spec``; a ring reader starts at the oldest record unless
    ``from_start`` is False."""
    seg = _attach(spec, prefix, foreign)
    if spec.is_ring:
        return RingReader(seg, spec.dtype, spec.capacity, from_start=from_start)
    return Slot(seg, spec.dtype, writer=False)
