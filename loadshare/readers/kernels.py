"""Numba kernels of the ingest's hot loops: one pass over each block.

They release the GIL (``nogil``) so that reading, hashing and parsing of
the next block run beside them.
"""
from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def scale_masked(values, bitmap, bit_offset, has_mask, a, b, out):
    """``out[i] = a * values[i] + b`` (float32), NaN where the Arrow validity
    bit of sample ``i`` is clear (a missing cell)."""
    for i in range(values.size):
        if has_mask:
            j = i + bit_offset
            if not (bitmap[j >> 3] >> (j & 7)) & 1:
                out[i] = np.nan
                continue
        out[i] = a * values[i] + b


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


@numba.njit(cache=True, nogil=True)
def nan_stats(x):
    """``(number of NaN, min, max)`` of the finite values of ``x``."""
    n_nan = 0
    lo = np.inf
    hi = -np.inf
    for v in x:
        if v != v:
            n_nan += 1
        else:
            if v < lo:
                lo = v
            if v > hi:
                hi = v
    return n_nan, float(lo), float(hi)
