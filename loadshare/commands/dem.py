"""``loadshare dem SUBCOMMAND``: the DEM ballast bed, one module per subcommand.

Each entry of :data:`DEM_COMMANDS` names a module with ``add_arguments(parser)``
and ``run(args)``, as the top-level commands do.
"""
from __future__ import annotations

import importlib
import sys

#: subcommand -> (module, one-line help)
DEM_COMMANDS = {
    "run": ("loadshare.commands.dem_run",
            "one passage's rail-seat load on a DEM bed, compared with the measured response"),
    "report": ("loadshare.commands.dem_report", "Section 4.3 analyses of DEM runs, clean beside sandy"),
    "validate": ("loadshare.commands.dem_validate",
                 "the clump ballast bed under the measured rail-seat load against the "
                 "measurement, with the loop on the DEM"),
    "export-liggghts": ("loadshare.commands.dem_export_liggghts",
                        "a dem run's bed, walls, laws and load history as a LIGGGHTS deck"),
    "import-liggghts": ("loadshare.commands.dem_import_liggghts",
                        "a LIGGGHTS run of an exported deck back into dem run's results and comparison"),
    "calibrate-sand": ("loadshare.commands.dem_calibrate_sand", "angle of repose of enlarged sand: calibrates mu and mu_r"),
}


def add_arguments(parser) -> None:
    from loadshare.commands.cli import add_subcommands

    add_subcommands(parser, DEM_COMMANDS, dest="dem_command", metavar="SUBCOMMAND",
                    module_key="_dem_module")
    parser.set_defaults(_dem_parser=parser)


def run(args) -> int:
    module = getattr(args, "_dem_module", None)
    if module is None:
        args._dem_parser.print_help(sys.stderr)
        return 2
    return importlib.import_module(module).run(args)
