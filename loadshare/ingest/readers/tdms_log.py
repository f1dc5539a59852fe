"""NI TDMS logs (as a cDAQ logger writes them), read with npTDMS's
streaming access: only the metadata is read at open, data channel by
channel in slices, each read from the file's own bytes for the slice
(:mod:`.tdms_runs`), so memory follows the slice, not the log.

Each channel carries ``wf_increment`` (step, s), ``wf_start_offset`` (s since
``campaign.start_time``, default 0) and optionally ``unit_string``.
Channels with the same start, step and length form one :class:`LogPart`.
"""
from __future__ import annotations

import logging

import numpy as np
from nptdms import TdmsFile

from loadshare.errors import InputError
from loadshare.ingest.readers import tdms_runs
from loadshare.ingest.readers.base import Block, LogFile, LogPart, scaled

NAME = "TDMS"
SUFFIXES = (".tdms",)
BLOCK_ROWS = 1 << 18
#: options of :func:`open_log` and their defaults (samples per channel read at once)
OPTIONS = {"block_rows": BLOCK_ROWS}


def sniff(head: bytes) -> bool:
    return head.startswith(b"TDSm")


class _Complaints(logging.Handler):
    """npTDMS reports a truncated file as a logged warning; collect them."""

    def __init__(self):
        super().__init__(logging.WARNING)
        self.messages = []

    def emit(self, record):
        self.messages.append(record.getMessage())


def _open(path):
    loggers = [logging.getLogger(n) for n in ("nptdms", "nptdms.reader", "nptdms.tdms_segment")]
    handler = _Complaints()
    saved = [(lg.handlers, lg.propagate) for lg in loggers]
    for lg in loggers:  # collect npTDMS's complaints instead of printing them
        lg.handlers = [handler]
        lg.propagate = False
    try:
        f = TdmsFile.open(path)
    except Exception as exc:  # npTDMS raises many types for corrupt files
        raise InputError(f"corrupt TDMS file ({type(exc).__name__}: {exc})", file=path) from None
    finally:
        for lg, (h, p) in zip(loggers, saved):
            lg.handlers = h
            lg.propagate = p
    if handler.messages:
        f.close()
        raise InputError(f"truncated or corrupt TDMS file ({handler.messages[0]})", file=path)
    return f


def open_log(path, head: bytes, *, block_rows: int = BLOCK_ROWS) -> LogFile:
    """Read the TDMS metadata and group channels by time base."""
    size = path.stat().st_size
    log = LogFile(path=path, format="tdms", plugin=__import__(__name__, fromlist=["x"]), size_bytes=size,
                  private=dict(block_rows=block_rows, where={}))
    with _open(path) as f:
        bases = {}
        seen = {}
        for group in f.groups():
            for ch in group.channels():
                name = ch.name
                if name in seen:
                    raise InputError(f"duplicate channel (in groups {seen[name]!r} and {group.name!r})",
                                     file=path, channel=name)
                seen[name] = group.name
                n = len(ch)
                if n == 0:
                    continue
                props = ch.properties
                if "wf_increment" not in props:
                    raise InputError("has no wf_increment property (its sample step)", file=path, channel=name)
                try:
                    dt = float(props["wf_increment"])
                    t0 = float(props.get("wf_start_offset", 0.0))
                except (TypeError, ValueError):
                    raise InputError("wf_increment or wf_start_offset is not a number", file=path, channel=name) from None
                if not (np.isfinite(dt) and dt > 0 and np.isfinite(t0)):
                    raise InputError(f"wf_increment {dt} is not a positive step", file=path, channel=name)
                if n < 2:
                    raise InputError("has a single sample", file=path, channel=name)
                if not np.issubdtype(ch.dtype, np.number):
                    raise InputError(f"holds {ch.dtype} data, not numbers", file=path, channel=name)
                key = (t0, dt, n)
                bases.setdefault(key, []).append(name)
                log.private["where"][name] = (group.name, name)
                unit = props.get("unit_string")
                if unit is not None:
                    log.private.setdefault("units", {})[name] = str(unit)
    if not bases:
        raise InputError("empty log: no channel holds samples", file=path)
    units = log.private.get("units", {})
    for (t0, dt, n), names in bases.items():
        log.parts.append(LogPart(log=log, channels=names, t0=t0, dt=dt, n=n,
                                 units={c: units[c] for c in names if c in units}))
    return log


def iter_blocks(part: LogPart, channels, on_bytes=None, scale=None):
    log = part.log
    step = log.private["block_rows"]
    bytes_per_row = log.size_bytes / max(1, sum(p.n * len(p.channels) for p in log.parts))
    with _open(log.path) as f, open(log.path, "rb") as fh:
        objs = [f[log.private["where"][c][0]][c] for c in channels]
        # npTDMS's own slicing reads whole TDMS chunks: kept only where the runs are not known
        readers = [tdms_runs.sample_reader(f, obj, fh) for obj in objs]
        for a in range(0, part.n, step):
            b = min(part.n, a + step)
            values = {}
            for c, obj, rd in zip(channels, objs, readers):
                try:
                    values[c] = np.asarray(obj[a:b], dtype=np.float64) if rd is None else rd.read(a, b)
                except Exception as exc:
                    raise InputError(f"corrupt TDMS data ({type(exc).__name__}: {exc})", file=log.path,
                                     channel=c) from None
                if values[c].size != b - a:
                    raise InputError("truncated TDMS data", file=log.path, channel=c)
                if scale is not None:
                    values[c] = scaled([values[c]], b - a, *scale[c])
            yield Block(start=a, time=part.t0 + np.arange(a, b) * part.dt, values=values)
            if on_bytes is not None:
                on_bytes(int((b - a) * len(channels) * bytes_per_row))
