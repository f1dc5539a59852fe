"""Compiled parser for the rows of a CSV log that hold plain decimal numbers.

Field logs are rows of numbers such as ``0.0125,-1.03e-02,,NaN``.  This
kernel reads such rows straight into the ingest's arrays, calibrated on the
way (``a * raw + b`` in float64, stored as float32), in one pass over the
bytes and without holding the GIL, so that two blocks parse at once.

It accepts only what is certain, and hands everything else back:

* a cell is ``-?D+(.D+)?([eE][+-]?D{1,4})?`` (``D`` a digit), empty, or
  ``NaN`` / ``nan`` (both missing);
* a row has exactly the header's number of cells, a time, and ends in
  ``\\n`` or ``\\r\\n``.

Any other byte (a comment or blank line, spaces, quotes, ``inf``, a short
row) or an empty time cell (a spreadsheet's empty row ``,,,``) stops it with
status :data:`FALLBACK`, and the caller parses the block with pyarrow,
which also names the faulty line.  So the kernel only ever
makes the common case fast; it never decides what is valid.

Values are correctly rounded, hence bit for bit those of pyarrow's parser:
a cell ``m * 10**e`` with the integer ``m < 2**53`` and ``|e| <= 22`` is one
IEEE multiplication or division of two exactly representable numbers
(Clinger's fast path, *How to read floating point numbers accurately*,
PLDI 1990).  Cells outside that range (more than 15 significant digits, say)
also fall back.
"""
from __future__ import annotations

import numba
import numpy as np

OK, FULL, FALLBACK = 0, 1, 2

_POW10 = np.array([10.0 ** k for k in range(23)])  # exact in float64 up to 1e22
_MANT_MAX = 1 << 53
_NL, _CR, _DOT, _MINUS, _PLUS = 10, 13, 46, 45, 43
_ZERO, _NINE, _TEN = np.uint64(48), np.uint64(9), np.uint64(10)


@numba.njit(cache=True, nogil=True, inline="always")
def _cell(buf, i, end_a, end_b, pow10):
    """Parse the cell starting at ``buf[i]``, which must end at a byte equal
    to ``end_a`` or ``end_b``.  Returns ``(ok, value, missing, i_end)``.
    ``buf`` ends with a line end, so no scan runs past it."""
    c = buf[i]
    if c == end_a or c == end_b:
        return True, 0.0, True, i               # empty cell: missing
    if c == 78 or c == 110:                     # 'N' / 'n': NaN or nan
        if buf[i + 1] == 97 and buf[i + 2] == c:
            c3 = buf[i + 3]
            if c3 == end_a or c3 == end_b:
                return True, 0.0, True, i + 3
        return False, 0.0, False, i
    neg = c == _MINUS
    if neg:
        i += 1
    m = np.uint64(0)
    j = i
    while True:
        d = np.uint64(buf[i]) - _ZERO  # wraps for bytes below '0': one compare
        if d > _NINE:
            break
        m = m * _TEN + d
        i += 1
    ndig = i - j
    if ndig == 0:
        return False, 0.0, False, i
    e10 = 0
    if buf[i] == _DOT:
        i += 1
        j = i
        while True:
            d = np.uint64(buf[i]) - _ZERO
            if d > _NINE:
                break
            m = m * _TEN + d
            i += 1
        if i == j:
            return False, 0.0, False, i
        e10 = j - i
        ndig += i - j
    # more than 18 digits (leading zeros included) may have overflowed m
    if ndig > 18:
        return False, 0.0, False, i
    c = buf[i]
    if c == 101 or c == 69:  # 'e' / 'E'
        i += 1
        eneg = False
        if buf[i] == _MINUS or buf[i] == _PLUS:
            eneg = buf[i] == _MINUS
            i += 1
        ev = 0
        j = i
        while True:
            d = np.int64(buf[i]) - 48
            if d < 0 or d > 9:
                break
            ev = ev * 10 + d
            i += 1
        if i == j or i - j > 4:
            return False, 0.0, False, i
        e10 += -ev if eneg else ev
        c = buf[i]
    if not (c == end_a or c == end_b):
        return False, 0.0, False, i
    if m == 0:
        v = 0.0
    elif m >= np.uint64(_MANT_MAX) or e10 > 22 or e10 < -22:
        return False, 0.0, False, i
    elif e10 >= 0:
        v = float(m) * pow10[e10]
    else:
        v = float(m) / pow10[-e10]
    return True, -v if neg else v, False, i


@numba.njit(cache=True, nogil=True)
def parse_rows(buf, pos, delim, ncols, colmap, gain, offset, t_out, v_out):
    """Parse whole rows of ``buf`` (uint8) from byte ``pos`` on.

    ``colmap[c]``: where file column ``c`` goes, ``0`` the time (``t_out``,
    float64, s as written), ``k >= 1`` channel row ``k - 1`` of ``v_out``
    (float32, ``gain[k-1] * raw + offset[k-1]`` computed in float64), ``-1``
    not read.  Missing cells become NaN; a missing time falls back.

    Returns ``(status, rows, pos)``: :data:`OK` when every row up to the end
    of ``buf`` was read, :data:`FULL` when the arrays filled up first (``pos``
    is the start of the next row), :data:`FALLBACK` when a row is not of the
    accepted form (``pos`` is the start of that row; rows before it are
    filled in).
    """
    n = buf.size
    if n == 0 or buf[n - 1] != _NL:
        return FALLBACK, 0, pos  # the scans below rely on a final line end
    cap = t_out.size
    rows = 0
    nan32 = np.float32(np.nan)
    pow10 = _POW10
    while pos < n:
        if rows >= cap:
            return FULL, rows, pos
        row_start = pos
        i = pos
        for c in range(ncols):
            last = c == ncols - 1
            end_a = _NL if last else delim
            end_b = _CR if last else delim
            ok, v, missing, i = _cell(buf, i, end_a, end_b, pow10)
            if not ok:
                return FALLBACK, rows, row_start
            k = colmap[c]
            if k == 0:
                if missing:  # no time: a row of delimiters (blank) or a fault, for pyarrow to sort out
                    return FALLBACK, rows, row_start
                t_out[rows] = v
            elif k > 0:
                if missing:
                    v_out[k - 1, rows] = nan32
                elif offset[k - 1] != 0.0:
                    v_out[k - 1, rows] = np.float32(v * gain[k - 1] + offset[k - 1])
                else:
                    v_out[k - 1, rows] = np.float32(v * gain[k - 1])
            if not last:
                i += 1
        if buf[i] == _CR:
            i += 1
            if buf[i] != _NL:
                return FALLBACK, rows, row_start
        pos = i + 1
        rows += 1
    return OK, rows, pos
