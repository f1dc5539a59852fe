"""``loadshare dem import-liggghts DIR [--json FILE]``

Reads what LIGGGHTS wrote in a deck folder from ``dem export-liggghts``
back into ``dem run``'s dataset (``DIR/dem_result.nc``, with the energy
terms) and contact snapshots (``DIR/dem_contacts.nc``, where the deck
dumped its contacts), so that ``loadshare dem report DIR`` analyses it as a
run, and compares it,
as ``dem run`` does, with the measured sleeper displacement and ballast
acceleration, and with dem_core's own run of the same bed.
"""
from __future__ import annotations

from pathlib import Path


def add_arguments(parser) -> None:
    parser.add_argument("deck", help="a deck folder from 'loadshare dem export-liggghts', after its run")
    parser.add_argument("--json", default=None, help="write the comparison as JSON to this file ('-': stdout)")


def run(args) -> int:
    from dem_core.output import write_dataset

    from loadshare.commands._output import Outputs
    from loadshare.dem.liggghts_run import import_run
    from loadshare.dem.validation import format_comparison

    deck = Path(args.deck)
    with Outputs(json=args.json) as outs:
        ds, comp, snapshots = import_run(deck)
        write_dataset(ds, deck / "dem_result.nc")
        if snapshots:
            from dem_core.output import write_contact_snapshots

            write_contact_snapshots(deck / "dem_contacts.nc", snapshots,
                                    attrs={"source": "LIGGGHTS dumps read by loadshare dem import-liggghts"})
        if "per_wheel" in comp or "displacement_peak_error_pct" in comp:
            print(format_comparison(comp))
        eng = comp.get("engines")
        if eng:
            print(f"peak sleeper displacement: dem_core {eng['dem_core_peak_displacement_mm']:.3f} mm, "
                  f"LIGGGHTS {eng['liggghts_peak_displacement_mm']:.3f} mm; largest difference of "
                  f"the histories {eng['largest_history_difference_pct_of_peak']:.1f} % of the peak")
        if args.json:
            outs.json(args.json, comp)
    return 0
