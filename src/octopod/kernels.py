"""The compiled kernels (issue 12): a thin wrapper over the Cython extension ``_nekernel``.

:func:`solve` is the minimum-norm Newton–Euler solve of :func:`octopod.dynamics.solve` sample by
sample in compiled code (the per-leg elimination, the per-leg Cholesky change of variables, the
reduced normal equations formed leg by leg and the expansion — ``_nekernel.pyx`` says how); the
NumPy code of :mod:`octopod.dynamics` (``reduce``, ``expand``) is its tested reference twin.
``AVAILABLE`` is False only where the extension was not built (then dynamics uses NumPy); the
tests require it.
"""

from __future__ import annotations

import numpy as np

try:
    from . import _nekernel
except ImportError:             # not built (a source tree without `pip install -e .`)
    _nekernel = None

AVAILABLE = _nekernel is not None

#: the order of the Q blocks the kernel takes
_Q_KEYS = (("2", "6"), ("2", "19"), ("6", "9"), ("19", "21"), ("9", "12"), ("12", "21"),
           ("12", "foot"))


def solve(system):
    """Minimum-norm x (n, 342, 2) of a :class:`octopod.dynamics.System`, static [..., 0] and
    dynamic [..., 1], any contact pattern (a stance leg has 8 reduced unknowns, a swing leg 5),
    and per sample (smallest / largest Cholesky pivot)² of the reduced normal matrix (n,) — 0 where
    it is not positive definite (x is NaN there) — for :func:`octopod.dynamics._check_rank`."""
    if _nekernel is None:
        raise ImportError("octopod._nekernel is not built: run `pip install -e .`")
    n = len(system)
    f = lambda a: np.asarray(a, dtype=float)  # noqa: E731  (strided views are fine)
    x = np.zeros((n, 8 * 42 + 6, 2))
    ratio = np.empty(n)
    contact = np.ascontiguousarray(system.contact, dtype=bool).view(np.uint8)
    _nekernel.solve(*(f(system.Q[k]) for k in _Q_KEYS), f(system.Cq), f(system.D),
                    f(system.b_leg), f(system.b_mod), contact, x, ratio)
    return x, ratio
