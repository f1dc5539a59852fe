"""Where a command's outputs go, and its progress bars.

``-`` as an output path means standard output. Standard output then
carries that one output and nothing else, so that ``loadshare share c.nc
--json - | jq .`` reads clean JSON: while a command runs with :class:`Outputs`
naming ``-``, everything else it prints (summaries, notes, a library's
messages) goes to standard error. Notes such as ``wrote FILE`` always go to
standard error. Files are written atomically; an output to standard output
is composed completely before its first byte is written.

Progress bars (tqdm) are drawn only when standard error is a terminal: a
log file or a pipe never receives carriage-return redraws.
"""
from __future__ import annotations

import contextlib
import sys
import tempfile
from pathlib import Path

from loadshare.errors import InputError

STDOUT = "-"


def to_stdout(dest) -> bool:
    return dest is not None and str(dest) == STDOUT


def note(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


class Outputs(contextlib.AbstractContextManager):
    """The outputs of one command run, by option name: ``Outputs(json=args.json, report=args.report)``.

    At most one of them may be ``-``. Inside the ``with`` block ``print``
    goes to standard error while one of them is ``-``.
    """

    def __init__(self, **dests):
        named = [name for name, d in dests.items() if to_stdout(d)]
        if len(named) > 1:
            opts = ", ".join("--" + n.replace("_", "-") for n in named)
            raise InputError(f"only one output can go to standard output ('-'), not {opts}", key=named[1])
        self.uses_stdout = bool(named)
        self._stdout = sys.stdout
        self._redirect = None

    def __enter__(self):
        self._stdout = sys.stdout
        if self.uses_stdout:
            self._redirect = contextlib.redirect_stdout(sys.stderr)
            self._redirect.__enter__()
        return self

    def __exit__(self, *exc):
        if self._redirect is not None:
            self._redirect.__exit__(*exc)
            self._redirect = None
        return False

    def json(self, dest, obj) -> None:
        """``obj`` as JSON (NaN as null) to ``dest``."""
        from loadshare.atomic import json_text, write_json

        if to_stdout(dest):
            self._write_stdout(json_text(obj))
        else:
            write_json(dest, obj)
            note(f"wrote {dest}")

    def text(self, dest, text: str) -> None:
        from loadshare.atomic import write_text

        if to_stdout(dest):
            self._write_stdout(text)
        else:
            write_text(dest, text)
            note(f"wrote {dest}")

    def file(self, dest, write, suffix: str = "") -> None:
        """Output made by ``write(path)`` (a PDF, a netCDF file): to ``dest``, or
        written to a temporary file and copied to standard output."""
        if not to_stdout(dest):
            write(dest)
            note(f"wrote {dest}")
            return
        with tempfile.TemporaryDirectory(prefix="loadshare-") as tmp:
            path = Path(tmp) / f"output{suffix}"
            write(path)
            data = path.read_bytes()
        buf = getattr(self._stdout, "buffer", None)
        if buf is None:  # a text-only stream (some test harnesses): no binary output there
            raise InputError("standard output takes no binary data here; give a file name", key="-")
        self._stdout.flush()
        buf.write(data)
        buf.flush()

    def _write_stdout(self, text: str) -> None:
        self._stdout.write(text if text.endswith("\n") else text + "\n")
        self._stdout.flush()


def progress_enabled(force: bool | None = None) -> bool:
    """A bar is drawn when forced, or by default when standard error is a terminal."""
    if force is not None:
        return bool(force)
    return bool(getattr(sys.stderr, "isatty", lambda: False)())


def progress(total=None, desc=None, unit="it", force=None):
    """A tqdm bar on standard error, disabled off a terminal (the calls still work)."""
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit=unit, file=sys.stderr, dynamic_ncols=True, leave=False,
                disable=not progress_enabled(force))


class StepProgress:
    """A progress callback ``(done, total, info)`` for :mod:`dem_core` runs, drawn as a tqdm bar.

    A new bar starts when ``total`` changes (settling, then loading).
    """

    def __init__(self, desc="DEM", unit="step", force=None):
        self.desc, self.unit, self.force = desc, unit, force
        self._bar = None
        self._total = None

    def __call__(self, done, total, info="") -> None:
        if self._bar is None or total != self._total:
            self.close()
            self._bar = progress(total=total, desc=self.desc, unit=self.unit, force=self.force)
            self._total = total
        self._bar.update(max(0, int(done) - self._bar.n))
        if info:
            self._bar.set_postfix_str(info, refresh=False)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None
