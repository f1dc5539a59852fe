"""Quality findings told once per channel and kind.

A campaign of 200 files with one channel the channel map lacks has 200
findings of it, one per file, and all of them are kept in ``/quality``.  What
a reader needs is one line: the channel, what is wrong, how many files and
which first.  The ingest's warnings and ``loadshare info`` both print that
line from the same grouping.
"""
from __future__ import annotations

from dataclasses import dataclass, field

#: files named in a grouped line before "and N more"
FIRST_FILES = 3


@dataclass
class Group:
    """The findings of one kind on one channel (or one stream)."""

    kind: str
    channel: str
    stream: str
    details: list = field(default_factory=list)  # distinct, in order of first appearance
    files: list = field(default_factory=list)    # distinct, in order of first appearance
    count: int = 0

    def files_phrase(self, first: int = FIRST_FILES) -> str:
        """``data/a.csv`` or ``8 files: data/a.csv, data/b.csv, data/c.csv and 5 more``
        ("" when the findings name no file)."""
        n = len(self.files)
        if n == 0:
            return ""
        if n == 1:
            return self.files[0]
        shown = ", ".join(self.files[:first])
        return f"{n} files: {shown}" + (f" and {n - first} more" if n > first else "")

    def line(self) -> str:
        """One line: what, then where it was seen."""
        text = self.details[0] if self.details else ""
        if len(self.details) > 1:
            text += f" (and {len(self.details) - 1} other reading{'s' if len(self.details) > 2 else ''})"
        where = self.files_phrase()
        if not where and self.count > 1:
            where = f"{self.count} findings"
        return f"{text} ({where})" if where else text


def group(findings) -> list:
    """Group finding mappings (keys ``kind``, ``channel``, ``stream``,
    ``file``, ``detail``; missing keys read as "") by ``(kind, channel)``,
    stream-wide findings (no channel) by ``(kind, stream)``; groups in order
    of their first finding."""
    out = {}
    for f in findings:
        kind, channel = str(f.get("kind", "")), str(f.get("channel", "") or "")
        stream = str(f.get("stream", "") or "")
        key = (kind, channel, "" if channel else stream)
        g = out.get(key)
        if g is None:
            g = out[key] = Group(kind, channel, stream)
        g.count += 1
        detail, file = str(f.get("detail", "") or ""), str(f.get("file", "") or "")
        if detail and detail not in g.details:
            g.details.append(detail)
        if file and file not in g.files:
            g.files.append(file)
    return list(out.values())
