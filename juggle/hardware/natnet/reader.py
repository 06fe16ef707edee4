"""A bounds-checked little-endian cursor over a payload: the decoders' only way to read bytes.

Every read checks the bytes left first and raises :class:`PacketError` ("truncated") instead of
reading past the end; counts are checked against the bytes they would need *before* anything is
allocated or looped over, so a corrupted count (say 2^31 markers) costs one comparison, not a
second of looping or a gigabyte of memory.
"""

from __future__ import annotations

import struct

import numpy as np

from juggle.hardware.natnet.errors import malformed, truncated

_I16, _I32, _U32, _U64 = struct.Struct("<h"), struct.Struct("<i"), struct.Struct("<I"), \
    struct.Struct("<Q")
_F32, _F64 = struct.Struct("<f"), struct.Struct("<d")


class Reader:
    """Reads ``view[pos:end]`` front to back.

    Args:
        view: the payload. start, end: the window to read [bytes] (default: all of it).
        what: a name for error messages ("frame", "model definitions", ...).
    """

    __slots__ = ("end", "pos", "view", "what")

    def __init__(self, view: bytes | memoryview, start: int = 0, end: int | None = None,
                 what: str = "payload") -> None:
        self.view = memoryview(view)
        self.pos = start
        self.end = len(self.view) if end is None else end
        self.what = what

    @property
    def remaining(self) -> int:
        return self.end - self.pos

    def need(self, n: int, item: str) -> int:
        """Claim ``n`` bytes for ``item``; returns their offset."""
        if n < 0:
            raise malformed(f"{self.what}: {item}: negative length {n} at offset {self.pos}")
        if n > self.end - self.pos:
            raise truncated(f"{self.what}: {item} needs {n} bytes at offset {self.pos}, "
                            f"{self.end - self.pos} left")
        at = self.pos
        self.pos += n
        return at

    def int16(self, item: str = "int16") -> int:
        return int(_I16.unpack_from(self.view, self.need(2, item))[0])

    def int32(self, item: str = "int32") -> int:
        return int(_I32.unpack_from(self.view, self.need(4, item))[0])

    def uint32(self, item: str = "uint32") -> int:
        return int(_U32.unpack_from(self.view, self.need(4, item))[0])

    def uint64(self, item: str = "uint64") -> int:
        return int(_U64.unpack_from(self.view, self.need(8, item))[0])

    def float32(self, item: str = "float32") -> float:
        return float(_F32.unpack_from(self.view, self.need(4, item))[0])

    def float64(self, item: str = "float64") -> float:
        return float(_F64.unpack_from(self.view, self.need(8, item))[0])

    def bytes(self, n: int, item: str = "bytes") -> bytes:
        at = self.need(n, item)
        return bytes(self.view[at:at + n])

    def floats(self, n: int, item: str = "floats") -> np.ndarray:
        """``n`` float32 values as a new float64 array (n,)."""
        at = self.need(4 * n, item)
        with np.errstate(invalid="ignore"):  # a signalling NaN in corrupt data: just NaN
            return np.frombuffer(self.view, dtype="<f4", count=n, offset=at).astype(float)

    def records(self, dtype: np.dtype, n: int, item: str) -> np.ndarray:
        """``n`` packed records of ``dtype`` (a copy, so the payload buffer can be reused)."""
        at = self.need(dtype.itemsize * n, item)
        return np.frombuffer(self.view, dtype=dtype, count=n, offset=at).copy()

    def count(self, min_item_bytes: int, item: str, limit: int = 1 << 20) -> int:
        """An int32 count of items of at least ``min_item_bytes`` each: malformed if negative
        or above ``limit``, truncated if the items cannot fit in the bytes left."""
        n = self.int32(f"{item} count")
        if n < 0 or n > limit:
            raise malformed(f"{self.what}: {item} count {n} at offset {self.pos - 4} "
                            f"(valid: 0 to {limit})")
        if n * min_item_bytes > self.end - self.pos:
            raise truncated(f"{self.what}: {n} {item} need at least {n * min_item_bytes} "
                            f"bytes, {self.end - self.pos} left")
        return n

    def cstring(self, item: str = "string", limit: int | None = None) -> str:
        """A NUL-terminated string (truncated without its NUL within ``limit`` bytes). Names are
        UTF-8; bytes that are not (a Windows code page) are replaced, not fatal."""
        stop = self.end if limit is None else min(self.end, self.pos + limit)
        raw = bytes(self.view[self.pos:stop])
        k = raw.find(b"\0")
        if k < 0:
            raise truncated(f"{self.what}: {item} at offset {self.pos} has no terminating NUL")
        self.pos += k + 1
        return raw[:k].decode("utf-8", errors="replace")

    def fixed_string(self, n: int, item: str = "string") -> str:
        """A string in a fixed field of ``n`` bytes, up to its first NUL (the rest is ignored:
        Motive leaves stale bytes there)."""
        raw = self.bytes(n, item)
        return raw.split(b"\0", 1)[0].decode("utf-8", errors="replace")

    def window(self, n: int, item: str) -> Reader:
        """A reader of the next ``n`` bytes (a section with a byte count); this one skips them."""
        at = self.need(n, item)
        return Reader(self.view, at, at + n, f"{self.what} {item}")

    def done(self, item: str) -> None:
        """Malformed unless every byte of the window has been read."""
        if self.pos != self.end:
            raise malformed(f"{self.what}: {item} has {self.end - self.pos} bytes left over")

