"""What every channel end shares: a segment whose numpy/memory views ``close()`` drops."""

from __future__ import annotations

from typing import TYPE_CHECKING

from juggle.ipc.layout import ChannelError
from juggle.ipc.segment import Segment


class ChannelEnd:
    """Base of the slot and ring ends: ``_views`` names the attributes holding views of the
    segment; after :meth:`close` using them raises :class:`ChannelError` (not an
    AttributeError, nor a touch of freed memory)."""

    _views: tuple[str, ...] = ()
    segment: Segment

    if not TYPE_CHECKING:  # hidden from mypy, which would give every unknown attribute its type
        def __getattr__(self, name):
            # reached only for a missing attribute: a view after close(), or a real typo
            if name in type(self)._views:
                raise ChannelError(f"channel {self.segment.label}: closed")
            raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    @property
    def name(self) -> str:
        return self.segment.label

    def close(self) -> None:
        """Drop the views and detach (idempotent); using this end afterwards raises
        :class:`ChannelError`."""
        for view in self._views:
            vars(self).pop(view, None)
        self.segment.close()
