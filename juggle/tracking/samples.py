"""A bounded buffer of recent (t, x) measurements of one ball, newest last."""

from __future__ import annotations

from collections import deque

import numpy as np


class Samples:
    """The last ``capacity`` measurements; O(1) appends, arrays on request."""

    def __init__(self, capacity: int) -> None:
        self.capacity = capacity
        self._items: deque[tuple[float, list[float]]] = deque(maxlen=capacity)

    def __len__(self) -> int:
        return len(self._items)

    def append(self, t: float, x: list[float] | np.ndarray) -> None:
        """Add a measurement at time ``t`` [s] at position ``x`` (3,) [m]."""
        self._items.append((t, x.tolist() if isinstance(x, np.ndarray) else x))

    def last(self, n: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """The newest ``n`` (default all) samples: times (n,) [s], positions (n, 3) [m]."""
        items = list(self._items)[-n:] if n is not None else list(self._items)
        t = np.array([a for a, _ in items], dtype=float)
        x = np.array([b for _, b in items], dtype=float).reshape(-1, 3)
        return t, x

    def lists(self, n: int | None = None) -> tuple[list[float], list[list[float]]]:
        """The newest ``n`` (default all) samples as plain lists: times, positions."""
        items = self._items
        if n is not None and n < len(items):  # the newest n, without copying the whole deque
            items = [items[i] for i in range(-n, 0)]  # type: ignore[assignment]
        return [a for a, _ in items], [b for _, b in items]

    def clear(self) -> None:
        """Forget every sample."""
        self._items.clear()
