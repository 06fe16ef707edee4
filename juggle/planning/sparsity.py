"""Fixed sparsity patterns: build a sparse matrix's structure once, then only update values.

A :class:`Pattern` collects dense blocks (a row range times a column list); :meth:`freeze` turns
it into a CSC matrix and a permutation, after which a flat value vector in block order becomes
the CSC data array with one fancy-indexing step. OSQP keeps its factorisation structure as long
as the pattern is the same (``update(Ax=...)``), which is what makes re-solves cheap.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp


@dataclass(frozen=True)
class Block:
    """Where one dense block's values live in the flat value vector (row-major order)."""

    start: int
    rows: int
    cols: int

    @property
    def stop(self) -> int:
        return self.start + self.rows * self.cols


class Pattern:
    """Structure of a sparse (m, n) matrix assembled from dense blocks."""

    def __init__(self, n_cols: int) -> None:
        self.n_cols = n_cols
        self.n_rows = 0
        self._rows: list[np.ndarray] = []
        self._cols: list[np.ndarray] = []
        self._size = 0
        self.csc: sp.csc_matrix | None = None
        self._perm: np.ndarray | None = None

    def add_rows(self, count: int) -> int:
        """Reserve ``count`` new rows; returns the first row index."""
        first = self.n_rows
        self.n_rows += count
        return first

    def block(self, row0: int, n_rows: int, cols: np.ndarray | list[int]) -> Block:
        """A dense block over rows row0 .. row0 + n_rows - 1 and the given columns."""
        cols = np.asarray(cols, dtype=np.int64)
        r = np.repeat(np.arange(row0, row0 + n_rows), cols.size)
        c = np.tile(cols, n_rows)
        self._rows.append(r)
        self._cols.append(c)
        b = Block(self._size, n_rows, cols.size)
        self._size += r.size
        return b

    def diagonal(self, row0: int, cols: np.ndarray) -> Block:
        """One entry per row: (row0 + i, cols[i]); values are laid out as a (len, 1) block."""
        cols = np.asarray(cols, dtype=np.int64)
        self._rows.append(np.arange(row0, row0 + cols.size))
        self._cols.append(cols)
        b = Block(self._size, cols.size, 1)
        self._size += cols.size
        return b

    @property
    def nnz(self) -> int:
        return self._size

    def freeze(self, upper: bool = False) -> sp.csc_matrix:
        """Build the CSC structure (``upper``: keep only entries on or above the diagonal, for
        OSQP's P). Entries at the same position are summed."""
        rows = np.concatenate(self._rows) if self._rows else np.zeros(0, np.int64)
        cols = np.concatenate(self._cols) if self._cols else np.zeros(0, np.int64)
        if upper and np.any(rows > cols):
            raise ValueError("an upper-triangular pattern has an entry below the diagonal")
        # Give every entry a unique id, let scipy sort (and merge duplicates), read the order.
        ids = np.arange(1, rows.size + 1, dtype=float)
        m = sp.csc_matrix((ids, (rows, cols)), shape=(self.n_rows, self.n_cols))
        m.sum_duplicates()
        m.sort_indices()
        dup = sp.csc_matrix((np.ones(rows.size), (rows, cols)), shape=m.shape)
        dup.sum_duplicates()
        if np.any(dup.data > 1):
            raise ValueError("blocks overlap: give each matrix entry one block")
        self._perm = m.data.astype(np.int64) - 1
        self.csc = sp.csc_matrix((np.zeros(rows.size), m.indices, m.indptr), shape=m.shape)
        return self.csc

    def csc_data(self, values: np.ndarray) -> np.ndarray:
        """The CSC data array for a flat vector of block values (length nnz)."""
        assert self._perm is not None, "freeze() first"
        return values[self._perm]
