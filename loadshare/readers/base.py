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

from ..errors import InputError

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

    def blocks(self, channels=None, *, on_bytes=None):
        """Iterate :class:`Block` of raw values of ``channels`` (default: all)."""
        return self.log.plugin.iter_blocks(self, list(self.channels if channels is None else channels), on_bytes)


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


def check_time(block: Block, part: LogPart, prev_t):
    """Check uniform sampling of one block against its part's time base.

    Each step must be positive and within ``JITTER * dt`` of ``dt``; the
    time must stay within half a step of ``t0 + i * dt`` so that sample
    ``i`` is unambiguous.  Raises :class:`InputError` naming the line.
    """
    t = block.time
    if t.size == 0:
        return prev_t
    bad = np.flatnonzero(~np.isfinite(t))
    if bad.size:
        raise InputError("time_s is missing or not a number", file=part.path, line=block.line_of(int(bad[0])))
    steps = np.diff(t) if prev_t is None else np.diff(t, prepend=prev_t)
    off = 1 if prev_t is None else 0
    if steps.size:
        nonmono = np.flatnonzero(steps <= 0)
        if nonmono.size:
            r = int(nonmono[0]) + off
            raise InputError(f"time is not increasing: t = {t[r]:.9g} s follows {t[r] - steps[r - off]:.9g} s",
                             file=part.path, line=block.line_of(r))
        irregular = np.flatnonzero(np.abs(steps - part.dt) > JITTER * part.dt)
        if irregular.size:
            r = int(irregular[0]) + off
            raise InputError(f"irregular time: step {steps[r - off]:.6g} s at t = {t[r]:.9g} s differs from the "
                             f"sample step {part.dt:.6g} s by more than 1 %", file=part.path, line=block.line_of(r))
    ideal = part.t0 + (block.start + np.arange(t.size)) * part.dt
    drift = np.flatnonzero(np.abs(t - ideal) > 0.5 * part.dt)
    if drift.size:
        r = int(drift[0])
        raise InputError(f"irregular time: t = {t[r]:.9g} s is more than half a step from the uniform time base "
                         f"{ideal[r]:.9g} s (t0 {part.t0:.9g} s, step {part.dt:.6g} s)", file=part.path,
                         line=block.line_of(r))
    return float(t[-1])
