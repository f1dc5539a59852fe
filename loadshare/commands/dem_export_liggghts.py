"""``loadshare dem export-liggghts RUN -o DIR [--run] [--np N]``

Writes the bed of a ``dem run`` folder at its load start, with its walls,
contact laws and the sleeper driven by the measured load history, as a
LIGGGHTS deck (:mod:`loadshare.dem.liggghts_run`); with ``--run`` also runs
it (``mpirun -np N liggghts -in in.dem``).  Read the result back with
``loadshare dem import-liggghts DIR``.
"""
from __future__ import annotations

from pathlib import Path


def add_arguments(parser) -> None:
    parser.add_argument("run", help="a folder written by 'loadshare dem run'")
    parser.add_argument("-o", "--out", required=True, help="folder for the deck (created)")
    parser.add_argument("--run", dest="execute", action="store_true",
                        help="also run the deck with LIGGGHTS (Debian package liggghts)")
    parser.add_argument("--np", type=int, default=1, help="MPI ranks for --run (default 1)")
    parser.add_argument("--presettle", type=float, default=0.0,
                        help="seconds the exported bed first settles under the load-start load "
                             "(it carries no shear springs; default 0: that settlement counts)")
    parser.add_argument("--contact-frames", type=int, default=100,
                        help="contact lists dumped evenly over the load history, for 'dem report' "
                             "and the energies (default 100; 0: none)")


def run(args) -> int:
    import sys

    from loadshare.dem.liggghts_run import export_run
    from loadshare.errors import InputError

    out = Path(args.out)
    if args.contact_frames < 0:
        raise InputError(f"--contact-frames must be 0 or more, got {args.contact_frames}")
    info = export_run(Path(args.run), out, presettle_s=args.presettle,
                      contact_frames=args.contact_frames)
    print(f"wrote the LIGGGHTS deck of {info['run']} ({info['n_spheres']} spheres, "
          f"{info['n_probe_grains']} at the accelerometer depth) into {out}", file=sys.stderr)
    if args.execute:
        from dem_core import DemInputError
        from dem_core.liggghts import run_deck

        try:
            res = run_deck(out, ranks=args.np)
        except DemInputError as exc:
            raise InputError(str(exc), file=out) from None
        print(f"LIGGGHTS ran {res['steps']} steps on {res['ranks']} rank(s) in "
              f"{res['loop_s']:.1f} s ({1e3 * res['loop_s'] / max(1, res['steps']):.3f} ms/step)",
              file=sys.stderr)
    return 0
