"""What every log format plugin returns: a :class:`LogFile` made of
:class:`LogPart` (channels sharing one time base), read block by block.

Times are seconds since ``campaign.start_time``; values are raw (before the
calibration of sensors.csv).  Within a part time is uniform:
``t_i = t0 + i * dt`` up to a jitter of 1 % of ``dt`` per step.
"""
from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from loadshare.errors import InputError
from loadshare.ingest.readers import kernels

#: largest allowed deviation of one time step from the nominal step, as a fraction of it
JITTER = 0.01


@dataclass
class Block:
    """Rows ``start .. start + len(time)`` of a part: times [s] and raw values per channel."""

    start: int
    time: np.ndarray
    values: dict
    lines: object = None  # first line number (int) or per-row line numbers (ndarray), None for binary formats

    def line_of(self, row: int):
        if self.lines is None:
            return None
        if isinstance(self.lines, (int, np.integer)):
            return int(self.lines) + int(row)
        return int(self.lines[row])

    def where(self, row: int) -> str:
        line = self.line_of(row)
        return f"line {line}" if line is not None else f"sample {self.start + row}"


@dataclass
class LogPart:
    """Channels of one log file that share a time base."""

    log: "LogFile"
    channels: list
    t0: float
    dt: float
    n: int
    units: dict = field(default_factory=dict)
    group: str = ""

    @property
    def t_end(self) -> float:
        return self.t0 + (self.n - 1) * self.dt

    @property
    def path(self) -> Path:
        return self.log.path

    def blocks(self, channels=None, *, on_bytes=None, scale=None):
        """Iterate :class:`Block` of values of ``channels`` (default: all).

        Values are raw float64; with ``scale = {channel: (a, b)}`` they are
        ``a * raw + b`` as float32 instead, computed in the same pass that
        converts the parsed data (calibration without an extra copy).
        """
        chans = list(self.channels if channels is None else channels)
        return self.log.plugin.iter_blocks(self, chans, on_bytes, scale)


@dataclass
class LogFile:
    """One log file, opened (its header read) but not yet read."""

    path: Path
    format: str
    plugin: object
    size_bytes: int
    parts: list = field(default_factory=list)
    sha256: str | None = None
    private: dict = field(default_factory=dict)

    def digest(self) -> str:
        """sha256 of the file's bytes (computed once; CSV reading computes it on the way)."""
        if self.sha256 is None:
            h = hashlib.sha256()
            with open(self.path, "rb") as fh:
                for chunk in iter(lambda: fh.read(1 << 22), b""):
                    h.update(chunk)
            self.sha256 = h.hexdigest()
        return self.sha256


def scaled(chunks, size, a, b):
    """``a * x + b`` as float32 over consecutive float64 ``chunks`` (NumPy
    arrays, or pyarrow arrays whose missing cells become NaN) of ``size``
    values in all.  Arrow data are read in place (no intermediate copy)."""
    out = np.empty(size, dtype=np.float32)
    i = 0
    for x in chunks:
        j = i + len(x)
        if isinstance(x, np.ndarray):
            _affine(x, a, b, out[i:j])
        else:
            bufs = x.buffers()
            if bufs[1] is None:
                out[i:j] = np.nan
                i = j
                continue
            values = np.frombuffer(bufs[1], dtype=np.float64)[x.offset: x.offset + len(x)]
            _affine(values, a, b, out[i:j])
            if x.null_count:
                # missing cells from the validity bitmap (far cheaper than is_null())
                bits = np.frombuffer(bufs[0], dtype=np.uint8)
                valid = np.unpackbits(bits, bitorder="little", count=x.offset + len(x))[x.offset:]
                out[i:j][np.flatnonzero(valid == 0)] = np.nan
        i = j
    return out


def _affine(x, a, b, out):
    # the offset is added in float64, before rounding to float32: a raw value
    # with a large offset would otherwise lose its small difference
    if b:
        np.add(x * a, b, out=out, casting="unsafe")
    else:
        np.multiply(x, a, out=out, casting="unsafe")


def check_time(block: Block, part: LogPart, prev_t):
    """Check uniform sampling of one block against its part's time base.

    Each step must be positive and within ``JITTER * dt`` of ``dt``; the
    time must stay within half a step of ``t0 + i * dt`` so that sample
    ``i`` is unambiguous.  Raises :class:`InputError` naming the line.
    """
    t = np.ascontiguousarray(block.time, dtype=np.float64)
    if t.size == 0:
        return prev_t
    kind, r = kernels.first_bad_time(t, 0.0 if prev_t is None else prev_t, prev_t is not None,
                                     part.t0, block.start, part.dt, JITTER)
    if kind == 0:
        return float(t[-1])
    before = t[r - 1] if r > 0 else prev_t
    where = dict(file=part.path, line=block.line_of(r))
    if kind == 1:
        raise InputError("time_s is missing or not a number", **where)
    if kind == 2:
        raise InputError(f"time is not increasing: t = {t[r]:.9g} s follows {before:.9g} s", **where)
    if kind == 3:
        raise InputError(f"irregular time: step {t[r] - before:.6g} s at t = {t[r]:.9g} s differs from the "
                         f"sample step {part.dt:.6g} s by more than 1 %", **where)
    ideal = part.t0 + (block.start + r) * part.dt
    raise InputError(f"irregular time: t = {t[r]:.9g} s is more than half a step from the uniform time base "
                     f"{ideal:.9g} s (t0 {part.t0:.9g} s, step {part.dt:.6g} s)", **where)
