"""Open what the user gives: a campaign netCDF file or a raw campaign folder."""
from __future__ import annotations

import contextlib
import tempfile
from pathlib import Path

import data_schema

from loadshare.errors import InputError


@contextlib.contextmanager
def opened_campaign(path):
    """Yield the campaign tree of ``path``.

    A folder in the field format is ingested first into a temporary netCDF
    file (removed afterwards) and its passages found; a ``.nc`` file is
    opened as it is.
    """
    path = Path(path)
    if not path.exists():
        raise InputError("no such file or folder", file=path)
    if path.is_dir():
        from loadshare.ingest.campaign_writer import ingest_campaign
        from loadshare.passages.finder import annotate

        with tempfile.TemporaryDirectory(prefix="loadshare-") as tmp:
            nc = Path(tmp) / "campaign.nc"
            ingest_campaign(path, nc, progress=False)
            annotate(nc)
            tree = data_schema.open_campaign(nc, time_index=False)
            try:
                yield tree
            finally:
                _close(tree)
        return
    try:
        tree = data_schema.open_campaign(path, time_index=False)
    except (OSError, ValueError) as exc:
        raise InputError(f"not a readable campaign netCDF file ({exc})", file=path) from None
    try:
        yield tree
    finally:
        _close(tree)


def _close(tree):
    close = getattr(tree, "close", None)
    if close is not None:
        close()
