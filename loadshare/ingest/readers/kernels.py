"""Numba kernel of the time check: one pass over each block's times.

Where NumPy needs a dozen temporary arrays (steps, deviations, the ideal
time base), the loop stops at the first bad sample; it releases the GIL so
that reading, hashing and parsing of the next block run beside it.
(Scaling and min/max stay in NumPy, whose vectorised loops are faster.)
"""
from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def first_bad_time(t, prev, has_prev, t0, start, dt, jitter):
    """First sample that breaks uniform sampling ``t_i = t0 + (start + i) dt``.

    Returns ``(kind, i)``: 0 none, 1 not finite, 2 not increasing, 3 a step
    off ``dt`` by more than ``jitter * dt``, 4 more than ``dt / 2`` from the
    uniform time base.
    """
    last = prev
    for i in range(t.size):
        ti = t[i]
        if not np.isfinite(ti):
            return 1, i
        if has_prev or i > 0:
            step = ti - last
            if step <= 0.0:
                return 2, i
            if abs(step - dt) > jitter * dt:
                return 3, i
        if abs(ti - (t0 + (start + i) * dt)) > 0.5 * dt:
            return 4, i
        last = ti
    return 0, -1
