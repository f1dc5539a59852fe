"""Compiled pass over one block of a channel: how many samples are missing
(NaN), the range of the others, and where the runs of missing samples lie.

One pass instead of the half dozen NumPy reductions and temporaries it
replaces (min, max, isnan, nonzero, fmin, fmax, diff), and it releases the
GIL, so the ingest's reader threads run beside it.
"""
from __future__ import annotations

import numba
import numpy as np

#: runs a block may report before the caller falls back to NumPy
MAX_RUNS = 256


@numba.njit(cache=True, nogil=True)
def block_summary(x, min_len, runs):
    """``(n_missing, lo, hi, n_runs)`` of the float32 block ``x``.

    ``lo``, ``hi``: smallest and largest sample that is not NaN (``inf``,
    ``-inf`` when there is none).  ``runs[k] = (start, end)`` (end exclusive,
    block indices) for the runs of NaN that are at least ``min_len`` long or
    touch either end of the block (they may continue in the neighbouring
    block).  ``n_runs`` is ``-1`` when there were more than ``len(runs)``.
    """
    n = x.size
    lo = np.inf
    hi = -np.inf
    n_nan = 0
    n_runs = 0
    overflow = False
    start = -1
    for i in range(n):
        v = x[i]
        if v != v:
            n_nan += 1
            if start < 0:
                start = i
            continue
        if v < lo:
            lo = v
        if v > hi:
            hi = v
        if start >= 0:
            if i - start >= min_len or start == 0:
                n_runs, overflow = _record(runs, n_runs, overflow, start, i)
            start = -1
    if start >= 0:
        n_runs, overflow = _record(runs, n_runs, overflow, start, n)
    return n_nan, lo, hi, -1 if overflow else n_runs


@numba.njit(cache=True, nogil=True, inline="always")
def _record(runs, n_runs, overflow, start, end):
    if n_runs < runs.shape[0]:
        runs[n_runs, 0] = start
        runs[n_runs, 1] = end
        return n_runs + 1, overflow
    return n_runs, True
