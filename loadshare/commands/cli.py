"""The ``loadshare`` command line.

Each subcommand is a thin shell over a library function; the library never
prints errors itself. Any :class:`~loadshare.errors.InputError` becomes one
line on stderr and exit code 2 (``--debug`` shows the traceback instead).
"""
from __future__ import annotations

import argparse
import importlib
import sys
import warnings

from loadshare import __version__
from loadshare.errors import InputError

#: subcommand -> (module holding ``add_arguments(parser)`` and ``run(args)``, one-line help)
COMMANDS = {
    "ingest": ("loadshare.commands.ingest", "read a field campaign folder into one canonical netCDF file"),
    "info": ("loadshare.commands.info", "print a readable summary of a campaign netCDF file"),
    "synth": ("loadshare.commands.synth", "generate a synthetic field campaign (with its truth beside it)"),
    "demo": ("loadshare.commands.demo", "synthetic campaign -> ingest -> sharing -> models -> loop -> report"),
    "share": ("loadshare.commands.share", "sleeper load-sharing ratios under single and dual axles"),
    "compare": ("loadshare.commands.compare", "difference of sharing ratios between two campaigns"),
    "report": ("loadshare.commands.report", "self-contained HTML report of a campaign"),
    "loop": ("loadshare.commands.loop", "close the loop: residual, cause, added effect, error before/after"),
    "batch": ("loadshare.commands.batch", "many campaigns as tasks on a dask cluster: one table, one index page"),
    "dem": ("loadshare.commands.dem", "DEM ballast-bed runs driven by a measured rail-seat load"),
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="loadshare",
        description="Turn a railway track field campaign into sleeper load-sharing "
        "ratios, track models and a validated DEM model of the ballast bed.",
    )
    parser.add_argument("--version", action="version", version=f"loadshare {__version__}")
    parser.add_argument("--debug", action="store_true", help="show full tracebacks on errors")
    add_subcommands(parser, COMMANDS, dest="command", metavar="COMMAND", module_key="_module")
    return parser


def add_subcommands(parser, table: dict, *, dest: str, metavar: str, module_key: str) -> None:
    """One subparser per entry of ``table`` (name -> (module, one-line help)); each module
    adds its own options, and ``module_key`` names the module that runs the command."""
    sub = parser.add_subparsers(dest=dest, metavar=metavar)
    for name, (module, help_text) in table.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        p.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                       help="show full tracebacks on errors")
        p.set_defaults(**{module_key: module})
        importlib.import_module(module).add_arguments(p)


def _show_warning(message, category, filename, lineno, file=None, line=None):
    print(f"loadshare: warning: {message}", file=sys.stderr)


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "command", None):
        # no command is a usage error: the help goes where errors go
        parser.print_help(sys.stderr)
        return 2
    debug = bool(getattr(args, "debug", False))
    if not debug:
        warnings.showwarning = _show_warning
    try:
        rc = importlib.import_module(args._module).run(args)
    except InputError as exc:
        if debug:
            raise
        print(f"loadshare: error: {exc.one_line()}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("loadshare: interrupted", file=sys.stderr)
        return 130
    return int(rc or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
