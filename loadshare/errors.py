"""Errors that reach the user as one line.

Every problem with a user's input is raised as :class:`InputError` (or a
subclass) carrying *where* it is (file, line, channel, key) and *what* is
wrong.  The command line turns it into ``loadshare: error: WHERE: WHAT`` and
exit code 2; only ``--debug`` shows a traceback.
"""
from __future__ import annotations

import os


class InputError(Exception):
    """A problem with the user's input, reported on one line.

    Parameters
    ----------
    message : str
        What is wrong, in words a field engineer understands.
    file : str or path, optional
        The file in which the problem is.
    line : int, optional
        1-based line number inside ``file``.
    channel : str, optional
        The channel concerned.
    key : str, optional
        The manifest key concerned (``campaign.id`` ...).
    """

    def __init__(self, message, *, file=None, line=None, channel=None, key=None):
        self.message = str(message)
        self.file = os.fspath(file) if file is not None else None
        self.line = line
        self.channel = channel
        self.key = key
        super().__init__(self.one_line())

    def where(self) -> str:
        parts = []
        if self.file is not None:
            parts.append(self.file if self.line is None else f"{self.file}:{self.line}")
        if self.channel is not None:
            parts.append(f"channel {self.channel}")
        if self.key is not None:
            parts.append(f"key {self.key}")
        return ", ".join(parts)

    def one_line(self) -> str:
        w = self.where()
        text = f"{w}: {self.message}" if w else self.message
        return " ".join(text.split())


class DataQualityWarning(UserWarning):
    """Something a real site produces that is kept but must be seen:
    a dead transducer, a long gap, an ignored channel."""
