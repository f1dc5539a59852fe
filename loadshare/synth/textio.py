"""Fast fixed-point text formatting of numeric tables (Numba kernel).

A DAQ log of a few passages holds millions of numbers; formatting them
one by one in Python takes longer than the physics.  This kernel writes
``value`` as ``[-]I.FFFFFF`` with ``decimals`` fractional digits (rounded
half away from zero), columns separated by ``delimiter`` and rows by
``\\n``, straight into a byte buffer.
"""
from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def _format_table(values, decimals, delimiter):
    n, m = values.shape
    scale = 1
    for _ in range(decimals):
        scale *= 10
    # at most 19 integer digits + sign + point + decimals + separator
    buf = np.empty(n * m * (22 + decimals), dtype=np.uint8)
    digits = np.empty(24, dtype=np.uint8)
    pos = 0
    for i in range(n):
        for j in range(m):
            v = values[i, j]
            if v != v:
                # NaN: empty cell (a missing sample)
                pass
            else:
                x = v * scale
                q = np.int64(x + 0.5) if x >= 0 else -np.int64(-x + 0.5)
                if q < 0:
                    buf[pos] = 45  # '-'
                    pos += 1
                    q = -q
                ip = q // scale
                fp = q - ip * scale
                nd = 0
                if ip == 0:
                    digits[0] = 48
                    nd = 1
                while ip > 0:
                    digits[nd] = 48 + ip % 10
                    ip //= 10
                    nd += 1
                for k in range(nd - 1, -1, -1):
                    buf[pos] = digits[k]
                    pos += 1
                if decimals > 0:
                    buf[pos] = 46  # '.'
                    pos += 1
                    for k in range(decimals - 1, -1, -1):
                        digits[k] = 48 + fp % 10
                        fp //= 10
                    for k in range(decimals):
                        buf[pos] = digits[k]
                        pos += 1
            buf[pos] = delimiter if j < m - 1 else 10
            pos += 1
    return buf[:pos]


def format_table(values: np.ndarray, decimals: int = 6, delimiter: str = ",") -> bytes:
    """Bytes of ``values`` (2-D) as delimited fixed-point text, one row per line."""
    v = np.ascontiguousarray(values, dtype=np.float64)
    if v.ndim != 2:
        raise ValueError("format_table needs a 2-D array")
    if np.nanmax(np.abs(v), initial=0.0) * 10.0 ** decimals >= 9e18:
        raise ValueError("value too large for fixed-point text")
    return _format_table(v, int(decimals), ord(delimiter)).tobytes()
