"""Raw log readers, one registered reader per format.

``read_log(path)`` looks at a file's first bytes (not its name) and hands it
to the reader that recognises them: :mod:`.csv_log` (text) or
:mod:`.tdms_log` (NI TDMS, lead-in ``TDSm``).  A file whose suffix claims a
format its content does not have is an error; ``format=`` names the reader
instead of sniffing.  The rest of the package sees only
:class:`~.base.LogFile` / :class:`~.base.LogPart` / :class:`~.base.Block`.

A reader is anything with the attributes of :class:`Reader` (a module will
do); :func:`register_reader` makes it known, under its ``NAME`` in lower
case, which is also the ``format`` of the :class:`~.base.LogFile` it gives.
Each reader declares its options (``OPTIONS``: name -> default); an option
goes to the reader that declares it, so one set of options serves a
campaign of mixed formats.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any, Iterator, Mapping, Protocol, runtime_checkable

from loadshare.errors import InputError
from loadshare.ingest.readers import csv_log, tdms_log
from loadshare.ingest.readers.base import Block, LogFile, LogPart


@runtime_checkable
class Reader(Protocol):
    """What a log format reader provides."""

    NAME: str  #: the format's name as people write it ("CSV"); its lower case is the registry key
    SUFFIXES: tuple[str, ...]  #: file name endings that claim this format (".csv")
    OPTIONS: Mapping[str, Any]  #: keyword options of ``open_log`` and their defaults

    def sniff(self, head: bytes) -> bool:
        """Whether the file's first bytes are of this format."""

    def open_log(self, path: Path, head: bytes, **options: Any) -> LogFile:
        """Read the header: parts, channels, time bases (``LogFile.plugin`` is the reader)."""

    def iter_blocks(self, part: LogPart, channels: list, on_bytes=None, scale=None) -> Iterator[Block]:
        """The part's values block by block (see :meth:`LogPart.blocks`)."""


_READERS: dict[str, Reader] = {}
_FALLBACK: set[str] = set()
_HEAD = 1 << 16


def register_reader(reader: Reader, *, fallback: bool = False) -> Reader:
    """Make ``reader`` known (replacing one of the same name); returns it.

    Readers are sniffed in the order they were registered, a ``fallback``
    reader (one that takes any text, as CSV does) after all the others.
    """
    missing = [a for a in ("NAME", "SUFFIXES", "OPTIONS", "sniff", "open_log", "iter_blocks")
               if not hasattr(reader, a)]
    if missing:
        raise TypeError(f"{reader!r} is not a log reader: it lacks {', '.join(missing)}")
    key = reader.NAME.lower()
    _READERS.pop(key, None)
    _READERS[key] = reader
    (_FALLBACK.add if fallback else _FALLBACK.discard)(key)
    return reader


def readers() -> dict[str, Reader]:
    """The registered readers by format name, in the order they are sniffed."""
    return {k: _READERS[k] for k in sorted(_READERS, key=lambda k: k in _FALLBACK)}


def data_suffixes() -> tuple[str, ...]:
    """Suffixes of the files the ingest takes from a campaign's ``data/`` by
    itself: each reader's ``DATA_SUFFIXES`` (its ``SUFFIXES`` when it has none)."""
    out = []
    for r in _READERS.values():
        out += [s for s in getattr(r, "DATA_SUFFIXES", r.SUFFIXES) if s not in out]
    return tuple(sorted(out))


def sniff(head: bytes):
    """The reader that recognises ``head`` (the file's first bytes), or None."""
    return next((r for r in readers().values() if r.sniff(head)), None)


def reader_options(reader: Reader, options: Mapping[str, Any]) -> dict[str, Any]:
    """The part of ``options`` that ``reader`` declares; an option no reader declares is an error."""
    known = {n for r in _READERS.values() for n in r.OPTIONS}
    unknown = sorted(set(options) - known)
    if unknown:
        listing = "; ".join(f"{k}: {', '.join(r.OPTIONS) or 'none'}" for k, r in _READERS.items())
        raise InputError(f"unknown reader option(s) {', '.join(unknown)} (options by format: {listing})")
    return {k: v for k, v in options.items() if k in reader.OPTIONS}


def read_log(path, format: str | None = None, **options) -> LogFile:
    """Open a raw log: detect its format from its content and read its header.

    ``format`` (a registered name, ``"csv"``, ``"tdms"``) skips the
    detection and the suffix check.  ``options`` go to the reader that
    declares them (``block_bytes`` for CSV, ``block_rows`` for TDMS).
    Raises :class:`InputError` for an empty file, a file of no known
    format, content that contradicts the suffix, or an unknown format.
    """
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            head = fh.read(_HEAD)
    except FileNotFoundError:
        raise InputError("log file does not exist", file=path) from None
    except OSError as exc:
        raise InputError(f"cannot read log file ({exc.strerror})", file=path) from None
    if not head:
        raise InputError("empty log: the file has no content", file=path)
    if format is not None:
        reader = _READERS.get(str(format).lower())
        if reader is None:
            raise InputError(f"unknown log format {format!r} (known: {', '.join(readers())})", file=path)
        return reader.open_log(path, head, **reader_options(reader, options))
    reader = sniff(head)
    claimed = next((r for r in readers().values() if path.suffix.lower() in r.SUFFIXES), None)
    if reader is None:
        what = f"a {claimed.NAME} file" if claimed else "a " + " or ".join(sorted(r.NAME for r in _READERS.values())) + " log"
        raise InputError(f"is not {what}: its content is {csv_log.describe(head)}", file=path)
    if claimed is not None and claimed is not reader:
        raise InputError(f"has suffix {path.suffix} but holds {reader.NAME} data, not {claimed.NAME}", file=path)
    return reader.open_log(path, head, **reader_options(reader, options))


register_reader(tdms_log)
register_reader(csv_log, fallback=True)

#: the built-in readers, tried in this order (kept for callers of the old name)
PLUGINS = (tdms_log, csv_log)

__all__ = ["read_log", "register_reader", "readers", "reader_options", "data_suffixes", "sniff", "Reader",
           "PLUGINS", "LogFile", "LogPart", "Block"]
