"""``loadshare dem calibrate-sand [--particles N] [--friction LIST] [--rolling LIST] [--json FILE]``

The angle-of-repose calibration of the paper's Section 4.2.1
(:mod:`loadshare.dem.sand_calibration`): funnel pours of 5x enlarged sand
onto the 80 mm disc, sliding friction swept at no rolling resistance, then
rolling resistance swept at the best friction, both interpolated to the
laboratory 33.0 deg (Table 3, Eq. 4) and checked by one more pour.  Prints
the table and the calibrated values; ``--json`` writes ``lab_angle_deg``,
``sweep`` (each ``mu``, ``mu_r``, ``angle_eq4_deg``, ``angle_slope_deg``)
and ``calibrated``.
"""
from __future__ import annotations

import os
import sys
import time

from loadshare.errors import InputError


def _floats(text: str, key: str) -> list[float]:
    try:
        vals = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise InputError(f"expected comma-separated numbers, got {text!r}", key=key) from None
    if not vals or any(not (v >= 0) for v in vals):
        raise InputError(f"expected non-negative numbers, got {text!r}", key=key)
    return vals


def add_arguments(parser) -> None:
    from loadshare.dem.sand_calibration import DEFAULT_ROLLING, PAPER_FRICTIONS, PourConfig

    d = PourConfig()
    parser.add_argument("--particles", type=int, default=d.n_particles,
                        help=f"grains per pour (default {d.n_particles})")
    parser.add_argument("--friction", default=",".join(f"{v:g}" for v in PAPER_FRICTIONS),
                        help="sliding friction coefficients swept at mu_r = 0 "
                             "(default: the paper's 0.4,0.45,...,0.7)")
    parser.add_argument("--rolling", default=",".join(f"{v:g}" for v in DEFAULT_ROLLING),
                        help="rolling friction coefficients swept at the best friction "
                             "(default 0.1,0.15,0.2; empty string: none)")
    parser.add_argument("--disc", type=float, default=1e3 * d.disc_diameter_m,
                        help=f"disc diameter D, mm (default {1e3 * d.disc_diameter_m:g})")
    parser.add_argument("--drop-height", type=float, default=1e3 * d.drop_height_m,
                        help=f"funnel outlet above the disc H, mm (default {1e3 * d.drop_height_m:g})")
    parser.add_argument("--d-min", type=float, default=1e3 * d.d_min_m,
                        help=f"smallest (enlarged) grain diameter, mm (default {1e3 * d.d_min_m:g})")
    parser.add_argument("--d-max", type=float, default=1e3 * d.d_max_m,
                        help=f"largest (enlarged) grain diameter, mm (default {1e3 * d.d_max_m:g})")
    parser.add_argument("--pour-rate", type=float, default=d.pour_rate_kg_s,
                        help=f"mass fed into the funnel, kg/s (default {d.pour_rate_kg_s:g})")
    parser.add_argument("--lab-angle", type=float, default=None,
                        help="laboratory angle of repose, deg (default 33.0, Table 3)")
    parser.add_argument("--no-check", action="store_true",
                        help="skip the confirming pour at the calibrated values")
    parser.add_argument("--seed", type=int, default=d.seed, help="seed of the pour")
    parser.add_argument("--repeats", type=int, default=1,
                        help="confirming pours at the calibrated values, seeds SEED, SEED+1, ...; "
                             "their mean Eq. 4 angle is the result (the laboratory averages 5; default 1)")
    parser.add_argument("--refine", type=int, default=2,
                        help="times a confirming angle outside +-0.5 deg joins the curve and the "
                             "value is re-interpolated and confirmed again (default 2)")
    parser.add_argument("--threads", type=int, default=None,
                        help="numba threads per pour (default: 1 below 4000 grains)")
    parser.add_argument("--jobs", type=int, default=1,
                        help="pours of one sweep step run side by side in this many processes")
    parser.add_argument("--json", default=None, help="write the sweep and the calibrated values here")
    parser.add_argument("--quiet", action="store_true", help="no progress on stderr")


def _config(args):
    from loadshare.dem.sand_calibration import PourConfig

    if args.particles < 10:
        raise InputError("must be at least 10", key="--particles")
    d = PourConfig()
    disc = 1e-3 * args.disc
    # the funnel scales with the disc when a smaller rig is asked for
    scale = min(1.0, disc / d.disc_diameter_m)
    return PourConfig(n_particles=args.particles, disc_diameter_m=disc,
                      drop_height_m=1e-3 * args.drop_height, d_min_m=1e-3 * args.d_min,
                      d_max_m=1e-3 * args.d_max, pour_rate_kg_s=args.pour_rate,
                      outlet_diameter_m=max(d.outlet_diameter_m * scale, 4.0e-3 * args.d_max),
                      funnel_top_diameter_m=max(d.funnel_top_diameter_m * scale, 10e-3 * args.d_max),
                      funnel_height_m=d.funnel_height_m * max(scale, 0.75),
                      seed=args.seed, threads=args.threads)


def run(args) -> int:
    from loadshare.dem.sand_calibration import (LAB_ANGLE_DEG, calibrate, estimate_seconds,
                                                format_table)

    for key, val, least in (("--jobs", args.jobs, 1), ("--repeats", args.repeats, 1),
                            ("--refine", args.refine, 0)):
        if val < least:
            raise InputError(f"must be at least {least}", key=key)
    frictions = _floats(args.friction, "--friction")
    rolling = _floats(args.rolling, "--rolling") if args.rolling.strip() else []
    base = _config(args)
    lab = LAB_ANGLE_DEG if args.lab_angle is None else args.lab_angle
    n_pours = len(frictions) + len(rolling) + (0 if args.no_check else args.repeats)
    each = estimate_seconds(base)
    print(f"{n_pours} pours of {base.n_particles} grains ({1e3 * base.d_min_m:g}-"
          f"{1e3 * base.d_max_m:g} mm) onto a {1e3 * base.disc_diameter_m:g} mm disc; "
          f"estimated {each / 60:.1f} min each, {n_pours * each / 60 / min(args.jobs, os.cpu_count() or 1):.0f} min "
          f"in all "
          f"(fewer pours when friction alone meets the angle; up to {args.refine} more confirming "
          f"steps of {args.repeats} when the first misses)", flush=True)

    def progress(text):
        print(text, file=sys.stderr, flush=True)

    t0 = time.perf_counter()
    result = calibrate(base, frictions=frictions, rolling=rolling, lab_angle_deg=lab,
                       check=not args.no_check, progress=None if args.quiet else progress,
                       jobs=args.jobs, repeats=args.repeats, refine=args.refine)
    result["wall_s"] = time.perf_counter() - t0
    result["config"] = {"disc_diameter_m": base.disc_diameter_m, "drop_height_m": base.drop_height_m,
                        "d_min_m": base.d_min_m, "d_max_m": base.d_max_m,
                        "pour_rate_kg_s": base.pour_rate_kg_s, "seed": base.seed}
    print(format_table(result))
    print(f"{base.n_particles} grains per pour, {len(result['sweep'])} pours, "
          f"{result['wall_s'] / 60:.1f} min in all")
    if args.json:
        from loadshare.atomic import write_json

        write_json(args.json, result)
        print(f"wrote {args.json}")
    return 0
