"""What the benchmarks share: timing a pass by CPU time."""

import time

import numpy as np


def best_of(repeat, fn):
    """The best of ``repeat`` passes, in CPU seconds of this process (time.process_time: on a
    shared machine the wall clock also counts the time the process waits for a core)."""
    best = np.inf
    for _ in range(repeat):
        t0 = time.process_time()
        fn()
        best = min(best, time.process_time() - t0)
    return best
