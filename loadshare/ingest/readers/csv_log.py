"""CSV logs: ``time_s`` then one column per channel, ``,`` or ``;``
delimited, ``#`` comment lines, empty cells or ``NaN`` for missing samples.

Files come from loggers and from spreadsheets, and are read as both write
them: a UTF-8 byte-order mark, ``\r\n`` line ends, blank lines anywhere
(empty, whitespace only, or an empty spreadsheet row of delimiters only,
``,,,``), skipped as comments are, and a last row without a line end.  Line
numbers in messages are always those of the file.  A last row without a
line end is taken when it is whole (see :func:`_check_open_row`); otherwise
the file is refused as truncated, saying why.

Reading streams the file in byte blocks cut at line ends, into one reused
buffer.  Each block is hashed (sha256, for the provenance) and parsed at
once, in two halves on two threads.  Rows of plain decimal numbers, nearly
every row of a field log, are parsed and calibrated by the compiled kernel
of :mod:`.csv_numbers`; from the first row it does not take (a comment or
blank line, an unusual number, a bad cell) to the end of the half, pyarrow's
CSV parser takes over, and only when pyarrow refuses a piece is it re-read
line by line in Python, to drop the comment lines or to name the exact line
and column at fault.  Without a calibration (``scale=None``, raw float64
values) pyarrow parses every block.
"""
from __future__ import annotations

import hashlib
import math
import queue
import threading
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pyarrow as pa
import pyarrow.csv as pacsv

from loadshare.errors import InputError
from loadshare.ingest.readers import csv_numbers
from loadshare.ingest.readers.base import JITTER, Block, LogFile, LogPart, check_time, scaled

NAME = "CSV"
SUFFIXES = (".csv", ".txt")
DATA_SUFFIXES = (".csv",)  # a .txt in data/ is a note unless daq.files lists it
TIME = "time_s"
NULLS = ["", "NaN", "nan", "NAN", "-nan", "-NaN"]
BLOCK_BYTES = 1 << 24
#: options of :func:`open_log` and their defaults (bytes of the file parsed at once)
OPTIONS = {"block_bytes": BLOCK_BYTES}
SPLIT_BYTES = 1 << 20  # a read block at least this long is parsed as two halves at once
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


_BLANK = " \t\r\n\f\v,;"


def _skip(line: str) -> bool:
    """A comment or a blank line: nothing, white space or delimiters only
    (a spreadsheet writes an empty row of its range as ``,,,``; it holds no
    time, so it can be no sample)."""
    s = line.strip(_BLANK)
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


def _first_times(path, head, start, first_line, delim, whole):
    """Times of the first data rows (for t0 and the step), parsed in Python.
    ``whole``: ``head`` is the whole file, so its last line counts even
    without a line end."""
    times = []
    lineno = first_line
    lines = head[start:].split(b"\n")
    for raw in lines if whole else lines[:-1]:
        lineno += 1
        text = raw.decode("utf-8", errors="replace")
        if _skip(text):
            continue
        try:
            v = _time_cell(text, delim)
        except ValueError:
            cell = text.split(delim, 1)[0].strip()
            if cell in NULLS:
                raise InputError("time_s is missing or not a number", file=path, line=lineno) from None
            raise InputError(f"column {TIME}: {cell!r} is not a number", file=path, line=lineno) from None
        if not math.isfinite(v):
            raise InputError("time_s is missing or not a number", file=path, line=lineno)
        times.append(v)
        if len(times) >= _DT_ROWS:
            break
    return times


def _shape(cell: str):
    """How a number is written: (digits after the point, exponent digits),
    -1 where there is no point or no exponent."""
    c = cell.strip()
    mant, _, exp = c.replace("E", "e").partition("e")
    point = mant.find(".")
    return (len(mant) - point - 1 if point >= 0 else -1,
            len(exp.lstrip("+-")) if "e" in c.lower() else -1)


#: rows above the last one whose last cell shows how its column is written
_SHAPE_ROWS = 64
_SHAPE_MIN = 8


def _check_open_row(path, text, above, ncols, delim, dt):
    """Accept or refuse the last row of a file that has no line end.

    A file cut while being written or copied ends inside a row, and that
    row may look whole.  It is taken when (1) it has every field, (2) every
    cell is a number or missing, (3) its time is one step ``dt`` (within the
    1 % jitter) after the row above, and (4) where the rows above write their
    last cell in one fixed form (a logger's ``%.6f``, say), its last cell is
    written the same way: only the last cell can be cut once every field is
    there, and a cut one is shorter (``-1412.51`` of ``-1412.513672``), or
    empty.  ``above`` are the texts of the data rows before it, nearest last.
    Returns the row's time [s]; raises :class:`InputError` saying which test
    failed.
    """
    shown = repr(text.strip()[:40])
    cells = text.split(delim)
    if len(cells) < ncols:
        raise InputError(f"truncated or corrupt: the last row has no line end and {len(cells)} of the header's "
                         f"{ncols} fields ({shown})", file=path)
    if len(cells) > ncols:
        raise InputError(f"truncated or corrupt: the last row has no line end and {len(cells)} fields where the "
                         f"header has {ncols} ({shown})", file=path)
    for cell in cells:
        c = cell.strip()
        if c in NULLS:
            continue
        try:
            float(c)
        except ValueError:
            raise InputError(f"truncated or corrupt: the last row has no line end and {c[:30]!r} is not a number "
                             f"({shown})", file=path) from None
    try:
        t = _time_cell(text, delim)
    except ValueError:
        t = math.nan
    if not math.isfinite(t):
        raise InputError(f"truncated or corrupt: the last row has no line end and no time_s ({shown})", file=path)
    if above:
        try:
            t_prev = _time_cell(above[-1], delim)
        except ValueError:
            t_prev = math.nan
        if math.isfinite(t_prev) and not abs((t - t_prev) - dt) <= JITTER * dt:
            raise InputError(f"truncated or corrupt: the last row has no line end and its time {t:.9g} s is not one "
                             f"step ({dt:.6g} s) after the row above ({t_prev:.9g} s)", file=path)
    last = [r.rsplit(delim, 1)[-1] for r in above[-_SHAPE_ROWS:] if r.count(delim) == ncols - 1]
    shapes = {_shape(c) for c in last if c.strip() not in NULLS}
    fixed = len(last) >= _SHAPE_MIN and len(shapes) == 1 and all(c.strip() not in NULLS for c in last)
    if fixed:
        cell = cells[-1].strip()
        want = shapes.pop()
        if cell in NULLS or _shape(cell) != want:
            what = "is empty" if cell in NULLS else f"{cell!r} is written shorter"
            form = f"{want[0]} decimals" if want[0] >= 0 else "no decimal point"
            if want[1] >= 0:
                form += f" and {want[1]} exponent digits"
            raise InputError(f"truncated or corrupt: the last row has no line end and its last value {what} than "
                             f"the rows above ({form}): cut while written", file=path)
    return t


def _last_time(path, size, start, delim, ncols, dt):
    """Time of the last data row (blank and comment lines after it skipped)."""
    with open(path, "rb") as fh:
        a = max(start, size - (1 << 16))
        fh.seek(a)
        tail = fh.read()
    lines = tail.split(b"\n")
    if a > start:
        lines = lines[1:]  # the first may be cut
    rows = [t for t in (raw.decode("utf-8", errors="replace").rstrip("\r") for raw in lines) if not _skip(t)]
    if not rows:
        return None
    if not _skip(lines[-1].decode("utf-8", errors="replace")):  # the last row has no line end
        return _check_open_row(path, rows[-1], rows[:-1], ncols, delim, dt)
    text = rows[-1]
    try:
        v = _time_cell(text, delim)
    except ValueError:
        raise InputError(f"last row is truncated or corrupt: {text.strip()[:40]!r}", file=path) from None
    if not math.isfinite(v):
        raise InputError("last row has no time_s", file=path)
    return v


def open_log(path, head: bytes, *, block_bytes: int = BLOCK_BYTES) -> LogFile:
    """Read the header, the first rows and the last row of a CSV log.

    The time base follows from them: step ``dt`` from the first rows (the
    slope of time against sample index, so that time-stamp jitter does not
    bias it), sample count ``n = round((t_last - t0) / dt) + 1``, then ``dt``
    refined to ``(t_last - t0) / (n - 1)``.  Every row is checked against
    it while the blocks are read.
    """
    size = path.stat().st_size
    hline, start, delim, names = _header(path, head)
    if len(head) < size and head.rfind(b"\n") < start:
        head = open(path, "rb").read(start + (1 << 16))
    times = _first_times(path, head, start, hline, delim, whole=len(head) >= size)
    if not times:
        raise InputError("empty log: a header but no samples", file=path)
    if len(times) < 2:
        raise InputError("has a single sample: its sample rate cannot be known", file=path)
    steps = np.diff(times)
    dt = float(np.median(steps))
    if not dt > 0:
        raise InputError("time is not increasing in the first rows", file=path, line=hline + 1)
    if len(times) >= 8:
        # a logger's time stamps jitter by a fraction of a step: the median step of the first
        # rows misses the true one by enough to count a long file's rows wrong, so the step is
        # the slope of time against the sample index (least squares; gaps keep their index)
        tt = np.asarray(times, dtype=float)
        idx = np.round((tt - tt[0]) / dt)
        if np.all(np.diff(idx) > 0):
            dt = float(np.polyfit(idx, tt, 1)[0])
    t0 = times[0]
    t_last = _last_time(path, size, start, delim, len(names), dt)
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
        table = _arrow(buf, names, include, delim)
    except pa.ArrowInvalid as exc:
        fast_error = exc
        _diagnose(path, buf, first_line, names, include, delim)
    else:
        if not table.column(0).null_count:
            return table, first_line
        # pyarrow reads an empty line (or a row of delimiters) as a row of
        # missing cells: rows without a time are blank lines or faults, sorted
        # out line by line below
        fast_error = None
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
    except pa.ArrowInvalid as exc:
        msg = str(fast_error or exc).splitlines()[0]
        raise InputError(f"cannot be parsed as CSV ({msg})", file=path, line=first_line) from None


def _table_item(table, channels, scale):
    """``(time, values)`` of a pyarrow table of ``[time_s] + channels``."""
    t = table.column(0).to_numpy()
    if scale is None:
        values = {c: table.column(i + 1).to_numpy() for i, c in enumerate(channels)}
    else:
        values = {c: scaled(table.column(i + 1).chunks, t.size, *scale[c]) for i, c in enumerate(channels)}
    return t, values


class _Rows:
    """Parses a piece ``buf[a:b]`` of whole lines: the compiled kernel
    (:mod:`.csv_numbers`) while the rows are plain numbers, pyarrow (and its
    diagnosis) from the first row that is not.  Items are
    ``(time, values, lines, nbytes, first_line)`` per block of rows."""

    def __init__(self, path, names, include, delim, scale):
        self.path, self.names, self.include, self.delim = path, names, include, delim
        self.channels = include[1:]
        self.scale = scale
        self.compiled = scale is not None  # the kernel calibrates: raw float64 values come from pyarrow
        if self.compiled:
            where = {c: k for k, c in enumerate(include)}
            self.colmap = np.array([where.get(c, -1) for c in names], dtype=np.int64)
            self.gain = np.array([scale[c][0] for c in self.channels], dtype=np.float64)
            self.offset = np.array([scale[c][1] for c in self.channels], dtype=np.float64)

    def fast(self, buf: bytes, a: int, b: int):
        """Compiled parse of ``buf[a:b]`` from its start; returns
        ``(time, values, first row, nbytes)`` per block (rows counted from
        the piece's start), the rows read and the byte offset where it
        stopped (``b`` when it read everything)."""
        items, rows = [], 0
        if not self.compiled:
            return items, rows, a
        arr = np.frombuffer(buf, dtype=np.uint8, count=b - a, offset=a)
        pos = 0
        while pos < arr.size:
            # rows left in the piece, estimated from its next 64 KiB (a short
            # estimate only splits the piece into one more block)
            probe = min(arr.size - pos, 1 << 16)
            per_byte = max(buf.count(b"\n", a + pos, a + pos + probe), 1) / probe
            cap = int((arr.size - pos) * per_byte * 1.02) + 64
            t = np.empty(cap)
            v = np.empty((len(self.channels), cap), dtype=np.float32)
            status, n, end = csv_numbers.parse_rows(arr, pos, ord(self.delim), len(self.names),
                                                    self.colmap, self.gain, self.offset, t, v)
            if n:
                items.append((t[:n], {c: v[k, :n] for k, c in enumerate(self.channels)}, rows, end - pos))
                rows += n
            pos = end
            if status == csv_numbers.FALLBACK:
                break
        return items, rows, a + pos

    def slow(self, buf: bytes, a: int, b: int, line: int):
        """pyarrow parse of ``buf[a:b]`` (first line ``line``); returns the
        items and the number of lines the piece spans."""
        if a >= b:
            return [], 0
        view = memoryview(buf)[a:b]
        table, lines = _parse(self.path, view, line, self.names, self.include, self.delim)
        if isinstance(lines, np.ndarray) or table is None:  # comment or blank lines were dropped
            nlines = buf.count(b"\n", a, b) + (0 if buf[b - 1:b] == b"\n" else 1)
        else:
            nlines = table.num_rows  # one row per line
        if table is None or not table.num_rows:
            return [(None, None, None, len(view), line)], nlines
        t, values = _table_item(table, self.channels, self.scale)
        return [(t, values, lines, len(view), line)], nlines

    def parse(self, buf: bytes, a: int, b: int, line: int, fast=None):
        """Both, in turn; ``fast`` is the result of :meth:`fast` when it was
        run elsewhere.  Returns the items and the number of lines."""
        items, rows, stop = fast if fast is not None else self.fast(buf, a, b)
        items = [(t, v, first + line, nb, first + line) for t, v, first, nb in items]
        rest, nlines = self.slow(buf, stop, b, line + rows)
        return items + rest, rows + nlines


def _produce(part: LogPart, include, scale, out, stop):
    """Read, hash and parse blocks (all of which release the GIL) ahead of the
    consumer; puts ``(time, values, lines, nbytes, first_line)`` items, then
    ``None`` or an exception.  A read block is parsed as two pieces at once
    (the second in a helper thread): parsing is most of the work."""
    log = part.log
    p = log.private
    names, delim = p["names"], p["delim"]
    rows_of = _Rows(log.path, names, include, delim, scale)

    def put(item):
        while not stop.is_set():
            try:
                out.put(item, timeout=0.1)
                return True
            except queue.Full:
                continue
        return False

    h = hashlib.sha256()
    # two helpers: one hashes the block just read, one parses the second
    # half of it while this thread parses the first (hashlib, the kernel and
    # pyarrow all release the GIL)
    pool = ThreadPoolExecutor(max_workers=2)
    block = p["block_bytes"]
    # one buffer, reused: the bytes after the last line end move to its front
    # once the block is parsed and hashed (a fresh bytes object per block
    # costs page faults and a copy as large as the parsing of a block)
    buf = bytearray(2 * block)
    try:
        line = p["first_line"]
        with open(log.path, "rb", buffering=0) as fh:
            h.update(fh.read(p["start"]))
            fill = 0
            while not stop.is_set():
                if len(buf) < fill + block:  # a line longer than a block: a larger buffer
                    # (a new one: the old may still be exported to a finishing helper)
                    grown = bytearray(fill + block)
                    grown[:fill] = buf[:fill]
                    buf = grown
                got = fh.readinto(memoryview(buf)[fill:fill + block])
                hashed = pool.submit(h.update, memoryview(buf)[fill:fill + got]) if got else None
                if got:
                    cut = buf.rfind(b"\n", 0, fill + got)
                    if cut < 0:
                        hashed.result()
                        fill += got
                        continue
                    end = cut + 1
                else:
                    if not bytes(buf[:fill]).strip():
                        break
                    # the last row has no line end (open_log found it whole):
                    # one is added here, after the hash, so that the compiled
                    # path reads it like any other row
                    buf[fill] = 0x0A
                    fill += 1
                    end = fill
                mid = buf.find(b"\n", end // 2, end) + 1 if rows_of.compiled and end >= SPLIT_BYTES else 0
                if 0 < mid < end:
                    # the second half's line numbers are known once the first is
                    # read: its compiled part runs now, its pyarrow part (which
                    # names lines in its errors) after the first half
                    second = pool.submit(rows_of.fast, buf, mid, end)
                    items, n1 = rows_of.parse(buf, 0, mid, line)
                    more, n2 = rows_of.parse(buf, mid, end, line + n1, fast=second.result())
                    items += more
                    nlines = n1 + n2
                else:
                    items, nlines = rows_of.parse(buf, 0, end, line)
                if hashed is not None:
                    hashed.result()
                tail = fill + got - end
                buf[:tail] = buf[end:end + tail]
                fill = tail
                for it in items:
                    if not put(it):
                        return
                line += nlines
                if not got:
                    break
        log.sha256 = h.hexdigest()
        put(None)
    except BaseException as exc:  # handed to the consumer, which raises it
        put(exc)
    finally:
        pool.shutdown(wait=True)


def iter_blocks(part: LogPart, channels, on_bytes=None, scale=None):
    log = part.log
    names = log.private["names"]
    unknown = [c for c in channels if c not in names]
    if unknown:
        raise KeyError(f"{log.path}: no channel {unknown[0]}")
    include = [TIME] + list(channels)
    q = queue.Queue(maxsize=2)
    stop = threading.Event()
    worker = threading.Thread(target=_produce, args=(part, include, scale, q, stop), daemon=True)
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
            t, values, lines, nbytes, line = item
            if t is not None and t.size:
                block = Block(start=row, time=t, values=values, lines=lines)
                # the times first: a row off the time base is named by its line
                prev_t = check_time(block, part, prev_t)
                if row + t.size > part.n:
                    raise InputError(f"irregular time: more rows than the time span {part.t0:.9g}..{part.t_end:.9g} s "
                                     f"holds at a step of {part.dt:.6g} s",
                                     file=log.path, line=block.line_of(part.n - row))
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
