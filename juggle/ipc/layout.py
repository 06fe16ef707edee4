"""Record layouts of the channels: fixed numpy structured dtypes with ``seq`` and ``t`` first."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from juggle.errors import JuggleError

HEADER_BYTES = 64  # one cache line of channel header before the records

DTypeFields = Sequence[tuple[str, Any] | tuple[str, Any, Any]]


class ChannelError(JuggleError):
    """A channel cannot be created, attached or used (the message names the channel)."""


def record_dtype(fields: DTypeFields) -> np.dtype:
    """A record dtype: ``seq`` (uint64, 1-based per channel) and ``t`` (float64 [s], the
    writer's clock at publication) followed by ``fields`` (numpy ``(name, type[, shape])``
    tuples). Aligned, so every 8-byte field is read and written in one access."""
    names = [f[0] for f in fields]
    for reserved in ("seq", "t"):
        if reserved in names:
            raise ChannelError(f"record field {reserved!r} is reserved (every record has it)")
    return np.dtype([("seq", np.uint64), ("t", np.float64), *fields], align=True)


def describe(dtype: np.dtype) -> Any:
    """A JSON-friendly description of ``dtype`` (numpy's ``descr``, padding included), for
    log sidecars; :func:`from_description` reverses it."""
    return np.lib.format.dtype_to_descr(dtype)


def from_description(descr: Any) -> np.dtype:
    """The dtype described by :func:`describe` (also after a JSON round trip, which turns
    numpy's tuples into lists)."""
    def field(d: list) -> tuple:
        name, kind = d[0], d[1]
        kind = [field(x) for x in kind] if isinstance(kind, list) else kind
        return (name, kind, tuple(d[2])) if len(d) > 2 else (name, kind)
    if isinstance(descr, str):
        return np.dtype(descr)
    return np.lib.format.descr_to_dtype([field(list(d)) for d in descr])
