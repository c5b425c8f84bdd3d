"""Named columns of a chunk's table taken together as the rows of one 2-D array (issue 12): the
run's collectors (``results.Stats``, ``actuators.ActuatorRequirements``) read the same few dozen
columns of every chunk; a ``pipeline.Columns`` holds them as rows of a few 2-D blocks, so one
``take`` of rows replaces a stack of columns one by one.  Where the rows are is worked out once
per layout of the blocks (the same for every chunk of a run).  NumPy only (``octopod check``
imports the collectors without pyarrow)."""

from __future__ import annotations

import numpy as np

__all__ = ["RowTaker"]


class RowTaker:
    """``taker(res)``: the columns ``names`` of ``res`` (a dict of equal-length columns or a
    ``pipeline.Columns``) as a C-contiguous (len(names), n) array of ``dtype``, always a new
    array (the caller may change it)."""

    def __init__(self, names, dtype=np.float64):
        self.names, self.dtype = list(names), np.dtype(dtype)
        self._plans = {}

    def __call__(self, res) -> np.ndarray:
        blocks = getattr(res, "blocks", None)
        if blocks is not None:
            key = tuple(tuple(names) for names, _ in blocks)
            plan = self._plans.get(key)
            if plan is None:
                plan = self._plans[key] = self._plan(blocks)
            if plan is not None:
                b, rows = plan
                return np.take(blocks[b][1], rows, axis=0).astype(self.dtype, copy=False)
        return self.reference(res)

    def reference(self, res) -> np.ndarray:
        """The same, column by column (the slow, obvious twin)."""
        return np.stack([np.asarray(res[k], self.dtype) for k in self.names])

    def _plan(self, blocks):
        """(block, rows) if every name is a row of the same block, else None."""
        for b, (names, _) in enumerate(blocks):
            pos = {k: r for r, k in enumerate(names)}
            if all(k in pos for k in self.names):
                return b, np.array([pos[k] for k in self.names], np.intp)
        return None
