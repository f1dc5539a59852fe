"""Raw log readers.

``read_log(path)`` looks at a file's first bytes (not its name) and hands it
to the format plugin that recognises them: :mod:`.csv_log` (text) or
:mod:`.tdms_log` (NI TDMS, lead-in ``TDSm``).  A file whose suffix claims a
format its content does not have is an error.  The rest of the package sees
only :class:`~.base.LogFile` / :class:`~.base.LogPart` / :class:`~.base.Block`.
"""
from __future__ import annotations

from pathlib import Path

from loadshare.errors import InputError
from loadshare.ingest.readers import csv_log, tdms_log
from loadshare.ingest.readers.base import Block, LogFile, LogPart

#: format plugins, tried in order on a file's first bytes
PLUGINS = (tdms_log, csv_log)

_HEAD = 1 << 16


def sniff(head: bytes):
    """The plugin that recognises ``head`` (the file's first bytes), or None."""
    return next((p for p in PLUGINS if p.sniff(head)), None)


def read_log(path, **options) -> LogFile:
    """Open a raw log: detect its format from its content and read its header.

    ``options`` go to the plugin's ``open_log`` (e.g. ``block_bytes`` for CSV,
    ``block_rows`` for TDMS).  Raises :class:`InputError` for an empty file,
    a file of no known format, or content that contradicts the suffix.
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
    plugin = sniff(head)
    claimed = next((p for p in PLUGINS if path.suffix.lower() in p.SUFFIXES), None)
    if plugin is None:
        what = f"a {claimed.NAME} file" if claimed else "a CSV or TDMS log"
        raise InputError(f"is not {what}: its content is {csv_log.describe(head)}", file=path)
    if claimed is not None and claimed is not plugin:
        raise InputError(f"has suffix {path.suffix} but holds {plugin.NAME} data, not {claimed.NAME}", file=path)
    return plugin.open_log(path, head, **options)


__all__ = ["read_log", "sniff", "PLUGINS", "LogFile", "LogPart", "Block"]
