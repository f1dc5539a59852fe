"""CSV logs: ``time_s`` then one column per channel, ``,`` or ``;``
delimited, ``#`` comment lines, empty cells or ``NaN`` for missing samples.

Reading streams the file in byte blocks cut at line ends; each block is
parsed by pyarrow's multithreaded CSV parser (the fast path).  Only when a
block fails to parse (comment or blank lines inside the data, a bad cell)
is it re-read line by line in Python, either to drop the comment lines or
to name the exact line and column at fault.  The sha256 of the file is
computed on the same pass.
"""
from __future__ import annotations

import hashlib
import math
import queue
import threading

import numpy as np
import pyarrow as pa
import pyarrow.csv as pacsv

from ..errors import InputError
from .base import Block, LogFile, LogPart, check_time, scaled

NAME = "CSV"
SUFFIXES = (".csv", ".txt")
TIME = "time_s"
NULLS = ["", "NaN", "nan", "NAN", "-nan", "-NaN"]
BLOCK_BYTES = 1 << 24
_DT_ROWS = 256


def _is_text(head: bytes) -> bool:
    if b"\x00" in head:
        return False
    try:
        head.decode("utf-8")
    except UnicodeDecodeError as exc:
        # a multi-byte character cut by the end of the sample is still text
        if exc.start < len(head) - 3:
            return False
    return True


def sniff(head: bytes) -> bool:
    return _is_text(head) and not head.startswith(b"TDSm")


def describe(head: bytes) -> str:
    return "text" if _is_text(head) else "binary"


def _skip(line: str) -> bool:
    s = line.strip()
    return not s or s.startswith("#")


def _header(path, head: bytes):
    """(header line number, byte offset after the header, delimiter, names)."""
    offset = 0
    lineno = 0
    if head.startswith(b"\xef\xbb\xbf"):
        offset = 3
    while True:
        end = head.find(b"\n", offset)
        if end < 0:
            with open(path, "rb") as fh:
                fh.seek(offset)
                rest = fh.readline()
            end = offset + len(rest) - 1 if rest.endswith(b"\n") else offset + len(rest)
            raw = rest.rstrip(b"\n")
        else:
            raw = head[offset:end]
        lineno += 1
        text = raw.decode("utf-8", errors="replace").rstrip("\r")
        nxt = end + 1
        if not _skip(text):
            break
        if nxt >= len(head) and end < 0:
            raise InputError("empty log: no header row", file=path)
        offset = nxt
        if offset >= len(head):
            raise InputError("empty log: no header row", file=path)
    delim = ";" if text.count(";") > text.count(",") else ","
    names = [c.strip().strip('"') for c in text.split(delim)]
    if names[0] != TIME:
        raise InputError(f"first column is {names[0]!r}, expected {TIME!r}", file=path, line=lineno)
    if len(names) < 2:
        raise InputError("header names no channel after time_s", file=path, line=lineno)
    seen = {}
    for i, n in enumerate(names):
        if not n:
            raise InputError(f"column {i + 1} of the header has no name", file=path, line=lineno)
        if n in seen:
            raise InputError(f"duplicate channel in the header (columns {seen[n] + 1} and {i + 1})",
                             file=path, line=lineno, channel=n)
        seen[n] = i
    return lineno, min(nxt, max(len(head), nxt)), delim, names


def _time_cell(text: str, delim: str) -> float:
    """The time_s value of one data line (ValueError when it is not a number)."""
    return float(text.split(delim, 1)[0].strip())


def _first_times(path, head, start, first_line, delim):
    """Times of the first data rows (for t0 and the step), parsed in Python."""
    times = []
    lineno = first_line
    for raw in head[start:].split(b"\n")[:-1]:
        lineno += 1
        text = raw.decode("utf-8", errors="replace")
        if _skip(text):
            continue
        try:
            v = _time_cell(text, delim)
        except ValueError:
            cell = text.split(delim, 1)[0].strip()
            raise InputError(f"column {TIME}: {cell!r} is not a number", file=path, line=lineno) from None
        if not math.isfinite(v):
            raise InputError("time_s is missing or not a number", file=path, line=lineno)
        times.append(v)
        if len(times) >= _DT_ROWS:
            break
    return times


def _last_time(path, size, start, delim):
    with open(path, "rb") as fh:
        a = max(start, size - (1 << 16))
        fh.seek(a)
        tail = fh.read()
    if tail.strip() and not tail.endswith(b"\n"):
        # loggers end every row with a line end; a file cut while being
        # written (or copied) ends inside a row whose last value may look whole
        last = tail.rsplit(b"\n", 1)[-1].decode("utf-8", errors="replace").strip()
        if not _skip(last):
            raise InputError(f"truncated or corrupt: the last row {last[:40]!r} has no line end", file=path)
    lines = tail.split(b"\n")
    if a > start:
        lines = lines[1:]  # the first may be cut
    for raw in reversed(lines):
        text = raw.decode("utf-8", errors="replace")
        if _skip(text):
            continue
        try:
            v = _time_cell(text, delim)
        except ValueError:
            raise InputError(f"last row is truncated or corrupt: {text.strip()[:40]!r}", file=path) from None
        if not math.isfinite(v):
            raise InputError("last row has no time_s", file=path)
        return v
    return None


def open_log(path, head: bytes, *, block_bytes: int = BLOCK_BYTES) -> LogFile:
    """Read the header, the first rows and the last row of a CSV log.

    The time base follows from them: step ``dt`` from the median of the first
    steps, sample count ``n = round((t_last - t0) / dt) + 1``, then ``dt``
    refined to ``(t_last - t0) / (n - 1)``.  Every row is checked against
    it while the blocks are read.
    """
    size = path.stat().st_size
    hline, start, delim, names = _header(path, head)
    if len(head) < size and head.rfind(b"\n") < start:
        head = open(path, "rb").read(start + (1 << 16))
    times = _first_times(path, head, start, hline, delim)
    if not times:
        raise InputError("empty log: a header but no samples", file=path)
    if len(times) < 2:
        raise InputError("has a single sample: its sample rate cannot be known", file=path)
    steps = np.diff(times)
    dt = float(np.median(steps))
    if not dt > 0:
        raise InputError("time is not increasing in the first rows", file=path, line=hline + 1)
    t0 = times[0]
    t_last = _last_time(path, size, start, delim)
    n = int(round((t_last - t0) / dt)) + 1
    if n < 2:
        raise InputError("time is not increasing: the last row is earlier than the first", file=path)
    dt = (t_last - t0) / (n - 1)
    log = LogFile(path=path, format="csv", plugin=__import__(__name__, fromlist=["x"]), size_bytes=size,
                  private=dict(start=start, first_line=hline + 1, delim=delim, names=names, block_bytes=block_bytes))
    log.parts.append(LogPart(log=log, channels=names[1:], t0=float(t0), dt=float(dt), n=n))
    return log




def _arrow(buf: bytes, names, include, delim):
    return pacsv.read_csv(
        pa.py_buffer(buf),
        read_options=pacsv.ReadOptions(column_names=names, use_threads=True, block_size=1 << 22),
        parse_options=pacsv.ParseOptions(delimiter=delim, ignore_empty_lines=False),
        convert_options=pacsv.ConvertOptions(column_types={n: pa.float64() for n in include},
                                             include_columns=include, null_values=NULLS,
                                             strings_can_be_null=True, check_utf8=False),
    )


def _diagnose(path, buf: bytes, first_line: int, names, include, delim):
    """Name the first faulty line/column of a block that pyarrow refused."""
    idx = [names.index(c) for c in include]
    for k, raw in enumerate(bytes(buf).split(b"\n")):
        text = raw.decode("utf-8", errors="replace").rstrip("\r")
        if _skip(text):
            continue
        cells = text.split(delim)
        line = first_line + k
        if len(cells) != len(names):
            raise InputError(f"row has {len(cells)} fields, the header has {len(names)} (truncated or corrupt row)",
                             file=path, line=line)
        for i in idx:
            cell = cells[i].strip()
            if cell in NULLS:
                continue
            try:
                float(cell)
            except ValueError:
                raise InputError(f"column {names[i]}: {cell[:30]!r} is not a number", file=path, line=line,
                                 channel=None if i == 0 else names[i]) from None


def _parse(path, buf: bytes, first_line: int, names, include, delim):
    """Table of one block and the line numbers of its rows (int: first line of consecutive rows)."""
    try:
        return _arrow(buf, names, include, delim), first_line
    except pa.ArrowInvalid as exc:
        fast_error = exc
    _diagnose(path, buf, first_line, names, include, delim)
    # the block parses line by line: it holds comment or blank lines; drop them
    kept, lines = [], []
    for k, raw in enumerate(bytes(buf).split(b"\n")):
        if not _skip(raw.decode("utf-8", errors="replace")):
            kept.append(raw)
            lines.append(first_line + k)
    if not kept:
        return None, None
    try:
        return _arrow(b"\n".join(kept) + b"\n", names, include, delim), np.asarray(lines)
    except pa.ArrowInvalid:
        msg = str(fast_error).splitlines()[0]
        raise InputError(f"cannot be parsed as CSV ({msg})", file=path, line=first_line) from None


def _produce(part: LogPart, include, out, stop):
    """Read, hash and parse blocks (all of which release the GIL) ahead of the
    consumer; puts ``(table, lines, nbytes, first_line)`` then ``None`` or an exception."""
    log = part.log
    p = log.private
    names, delim = p["names"], p["delim"]

    def put(item):
        while not stop.is_set():
            try:
                out.put(item, timeout=0.1)
                return True
            except queue.Full:
                continue
        return False

    hq = queue.Queue(maxsize=2)
    h = hashlib.sha256()

    def hasher():  # hashlib releases the GIL: hashing runs beside parsing
        while True:
            data = hq.get()
            if data is None:
                return
            h.update(data)

    ht = threading.Thread(target=hasher, daemon=True)
    ht.start()
    try:
        line = p["first_line"]
        with open(log.path, "rb") as fh:
            hq.put(fh.read(p["start"]))
            carry = b""
            while not stop.is_set():
                chunk = fh.read(p["block_bytes"])
                if chunk:
                    hq.put(chunk)
                    buf = carry + chunk if carry else chunk
                    cut = buf.rfind(b"\n")
                    if cut < 0:
                        carry = buf
                        continue
                    carry = buf[cut + 1:]
                    view = memoryview(buf)[: cut + 1]
                else:
                    if not carry.strip():
                        break
                    view, carry = memoryview(carry), b""
                table, lines = _parse(log.path, view, line, names, include, delim)
                if isinstance(lines, np.ndarray):
                    nl = bytes(view).count(b"\n") + (0 if bytes(view[-1:]) == b"\n" else 1)
                else:
                    nl = table.num_rows  # fast path: one row per line
                if not put((table, lines, len(view), line)):
                    return
                line += nl
                if not chunk:
                    break
        hq.put(None)
        ht.join()
        log.sha256 = h.hexdigest()
        put(None)
    except BaseException as exc:  # handed to the consumer, which raises it
        put(exc)
    finally:
        if ht.is_alive():
            hq.put(None)


def iter_blocks(part: LogPart, channels, on_bytes=None, scale=None):
    log = part.log
    names = log.private["names"]
    unknown = [c for c in channels if c not in names]
    if unknown:
        raise KeyError(f"{log.path}: no channel {unknown[0]}")
    include = [TIME] + list(channels)
    q = queue.Queue(maxsize=1)
    stop = threading.Event()
    worker = threading.Thread(target=_produce, args=(part, include, q, stop), daemon=True)
    worker.start()
    row = 0
    prev_t = None
    try:
        while True:
            item = q.get()
            if item is None:
                break
            if isinstance(item, BaseException):
                raise item
            table, lines, nbytes, line = item
            if table is not None and table.num_rows:
                t = table.column(0).to_numpy()
                if row + t.size > part.n:
                    raise InputError(f"irregular time: more rows than the time span {part.t0:.9g}..{part.t_end:.9g} s "
                                     f"holds at a step of {part.dt:.6g} s", file=log.path, line=line)
                if scale is None:
                    values = {c: table.column(i + 1).to_numpy() for i, c in enumerate(channels)}
                else:
                    values = {c: scaled(table.column(i + 1).chunks,
                                        t.size, *scale[c]) for i, c in enumerate(channels)}
                block = Block(start=row, time=t, values=values, lines=lines)
                del table
                prev_t = check_time(block, part, prev_t)
                row += t.size
                yield block
            if on_bytes is not None:
                on_bytes(nbytes)
    finally:
        stop.set()
        worker.join()
    if row != part.n:
        raise InputError(f"irregular time: {row} rows where the time span {part.t0:.9g}..{part.t_end:.9g} s "
                         f"holds {part.n} samples at a step of {part.dt:.6g} s", file=log.path)
