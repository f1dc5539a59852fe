"""A log reader for NumPy ``.npz`` archives: ``time_s`` and one array per channel.

All channels share the time base of ``time_s`` (uniform: ``t0`` and the
step from its first and last samples).  Registered by the last line.
"""
from __future__ import annotations

import numpy as np

from loadshare.errors import InputError
from loadshare.ingest.readers import register_reader
from loadshare.ingest.readers.base import Block, LogFile, LogPart, scaled

NAME = "NPZ"
SUFFIXES = (".npz",)
OPTIONS = {"block_rows": 4096}  # samples per channel handed on at once


def sniff(head: bytes) -> bool:
    return head.startswith(b"PK\x03\x04") and b"time_s.npy" in head


def open_log(path, head: bytes, *, block_rows: int = 4096) -> LogFile:
    with np.load(path) as z:
        if "time_s" not in z.files:
            raise InputError("npz log has no time_s array", file=path)
        t = np.asarray(z["time_s"], float)
        channels = [c for c in z.files if c != "time_s"]
    if t.size < 2:
        raise InputError("npz log has fewer than two samples", file=path)
    log = LogFile(path=path, format="npz", plugin=READER, size_bytes=path.stat().st_size,
                  private={"block_rows": int(block_rows)})
    log.parts.append(LogPart(log=log, channels=channels, t0=float(t[0]), dt=float((t[-1] - t[0]) / (t.size - 1)),
                             n=int(t.size)))
    return log


def iter_blocks(part: LogPart, channels, on_bytes=None, scale=None):
    step = part.log.private["block_rows"]
    with np.load(part.path) as z:
        data = {c: np.asarray(z[c], float) for c in channels}
    for a in range(0, part.n, step):
        b = min(part.n, a + step)
        values = {c: data[c][a:b] if scale is None else scaled([data[c][a:b]], b - a, *scale[c]) for c in channels}
        yield Block(start=a, time=part.t0 + np.arange(a, b) * part.dt, values=values)


READER = register_reader(__import__(__name__, fromlist=["x"]))
