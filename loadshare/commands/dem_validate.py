"""``loadshare dem validate CAMPAIGN.nc``: the DEM bed against the measurement (Section 4.2.2).

Defaults: the first sleeper with a working rail-seat load channel, its
first loaded passage (``--max-passages``), the first ``--duration`` seconds
of it from just before the first wheel.  The measured rail-seat load drives
the DEM sleeper (:mod:`loadshare.dem.loading`); the simulated sleeper
displacement and the ballast acceleration at the accelerometer's depth are
compared with the measured ones per wheel (:mod:`loadshare.dem.validation`),
then the loop on the DEM (:mod:`loadshare.dem.dem_loop`) adds what the bed
lacks and reports the errors before and after.  Settled beds are kept in
``--cache`` (dem_core checkpoints) and reused.
"""
from __future__ import annotations

import dataclasses
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from loadshare.dem.dem_loop import CANDIDATES
from loadshare.errors import InputError

#: sphere-steps per second of dem_core on two cores for a clump bed, for the time
#: estimate: 2074 spheres of 34-ball stones settled 8.0e5 steps in 194 s
#: (8.5e6/s) beside another job, 4148 spheres 5.7e5 steps in 693 s (3.4e6/s)
#: beside two others; the estimate takes the busier figure
RATE_SPHERE_STEPS_S = 3.4e6


def add_load_arguments(p) -> None:
    """The options of how the measured load drives the DEM (also ``dem run``'s)."""
    p.add_argument("--keep-load-noise", action="store_true",
                   help="drive the DEM with the load record as logged, its sensor noise included "
                        "(default: the noise power taken out against the record before the first wheel)")
    p.add_argument("--band", default="auto",
                   help="upper frequency (Hz) of the acceleration comparison; default 'auto': the "
                        "band in which the rail-seat load carries force above its noise")


def add_arguments(p) -> None:
    p.add_argument("campaign", help="canonical campaign netCDF (from loadshare ingest)")
    p.add_argument("--sleeper", default=None, help="sleeper label (default: the first with a "
                                                  "rail-seat load channel)")
    p.add_argument("--passages", default=None, help="comma-separated passage ids (default: the "
                                                   "loaded passages, at most --max-passages)")
    p.add_argument("--max-passages", type=int, default=1,
                   help="loaded passages to compare, first ones first (default 1)")
    p.add_argument("--duration", type=float, default=0.6,
                   help="simulated seconds of each passage (default 0.6: the first bogie's wheels at "
                        "45 km/h; the first wheel calibrates the subgrade, the others validate)")
    p.add_argument("--depth", type=float, default=None, help="accelerometer depth (m; default sensors)")
    add_load_arguments(p)
    p.add_argument("--bed", choices=("clean", "sandy"), default="clean",
                   help="starting bed (sandy: voids filled as Section 4.1)")
    p.add_argument("--region", choices=("rail-seat", "half-section"), default="rail-seat",
                   help="the bed: a part under the rail seat, or the half cross-section (default rail-seat)")
    p.add_argument("--part-width", type=float, default=0.15, help="rail-seat part width (m)")
    p.add_argument("--grading", default="EN13450-31.5/50",
                   help="ballast grading the stones are sized to (default EN13450-31.5/50)")
    p.add_argument("--grading-scale", type=float, default=2.0,
                   help="coarse-graining of the stone sizes (default 2)")
    p.add_argument("--balls", type=int, default=34, help="balls per stone (default 34)")
    p.add_argument("--sand-content", type=float, default=0.6, help="void fraction filled by sand "
                                                                  "in a sandy bed (default 0.6)")
    p.add_argument("--sand-cg", type=float, default=10.0, help="sand coarse-graining factor")
    p.add_argument("--sand-mu-r", type=float, default=None,
                   help="rolling friction of the sand's contacts (default 0.13: what calibrate-sand "
                        "finds for 33.0 deg at mu 0.65)")
    p.add_argument("--settle-max", type=float, default=8.0,
                   help="simulated settling seconds at most (default 8: half deposition, a quarter each "
                        "for the compaction and under the sleeper)")
    p.add_argument("--seed", type=int, default=1, help="seed of the deposit (default 1)")
    p.add_argument("--cache", default=None, help="settled-bed cache folder (default: next to "
                                                 "the campaign, dem-cache/)")
    p.add_argument("--no-loop", action="store_true", help="compare only, no loop on the DEM")
    p.add_argument("--preload", type=int, default=5,
                   help="passes of the measured load the traffic_compaction candidate puts on the bed first "
                        "(default 5)")
    p.add_argument("--candidates", default=",".join(CANDIDATES),
                   help="loop candidates in order (default: all; bed_compaction and sand_content "
                        "rebuild the bed)")
    p.add_argument("--json", default=None, help="write the result as JSON")
    p.add_argument("-o", "--out", default=None, help="folder for the overlay figure and the compared histories (netCDF)")
    p.add_argument("--threads", type=int, default=None, help="numba threads for the kernels (default: all cores)")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")


def _say(args, msg):
    if not args.quiet:
        print(msg, file=sys.stderr, flush=True)


def _bed_config(args, **over):
    from loadshare.dem.bed import BedConfig

    cfg = BedConfig(region=args.region, part_width_m=args.part_width, grading=args.grading,
                    grading_scale=args.grading_scale, balls=args.balls,
                    settle_max_s=args.settle_max, seed=args.seed, sand_cg=args.sand_cg,
                    sand_content=args.sand_content if args.bed == "sandy" else 0.0)
    if args.sand_mu_r is not None:
        cfg = dataclasses.replace(cfg, sand_mu_r=args.sand_mu_r)
    cfg = dataclasses.replace(cfg, **over)
    cfg.validate()
    return cfg


def default_sleeper(tree) -> str:
    import data_schema

    s = data_schema.sensors_frame(tree)
    sel = s[s["quantity"].astype(str) == "rail_seat_load"]
    if "status" in sel:
        sel = sel[sel["status"].astype(str) == "ok"]
    if len(sel) == 0:
        raise InputError("no working rail_seat_load channel in the campaign", key="sleeper")
    for lab in sel["sleeper"].astype(str):
        acc = s[(s["quantity"].astype(str) == "acceleration") & (s["sleeper"].astype(str) == lab)]
        if len(acc):
            return lab
    return str(sel["sleeper"].astype(str).iloc[0])


def loaded_passages(tree, sleeper, limit) -> list[str]:
    """Passages whose rail-seat load on ``sleeper`` rises above 20 % of the
    campaign's largest, in order."""
    import data_schema

    from loadshare.dem.load_history import passage_histories

    ids = [str(v) for v in data_schema.passages_frame(tree).index]
    peaks = {}
    for pid in ids:
        try:
            peaks[pid] = float(np.nanmax(passage_histories(tree, sleeper, pid)["load_N"]))
        except InputError:
            continue
    if not peaks:
        raise InputError(f"no passage loads sleeper {sleeper}", key="passages")
    top = max(peaks.values())
    return [p for p in ids if peaks.get(p, 0) > 0.2 * top][:max(1, limit)]


def estimate_seconds(cfg, duration_s) -> tuple[int, float]:
    """Particles and a rough wall time (s): settling (at most ``settle_max_s``)
    plus the load run, at :data:`RATE_SPHERE_STEPS_S`."""
    from loadshare.dem.bed import estimate

    e = estimate(cfg)
    steps = (cfg.settle_max_s + duration_s) / e["dt_s"]
    return e["spheres"], e["spheres"] * steps / RATE_SPHERE_STEPS_S


def run(args) -> int:
    import numba

    import data_schema

    from loadshare.dem.dem_loop import run_dem_loop
    from loadshare.dem.load_history import passage_histories, prepared_load
    from loadshare.dem.loading import SAMPLE_RATE_HZ, preloaded_bed, run_load
    from loadshare.dem.validation import overlay_figure

    path = Path(args.campaign)
    if not path.is_file():
        raise InputError("no such campaign file", file=path)
    cands = () if args.no_loop else _candidates(args.candidates)
    if not args.duration > 0:
        raise InputError(f"must be positive, got {args.duration}", key="--duration")
    if args.threads:
        numba.set_num_threads(int(args.threads))
    cache = Path(args.cache) if args.cache else path.parent / "dem-cache"
    cfg = _bed_config(args)
    n, secs = estimate_seconds(cfg, args.duration)
    _say(args, f"bed: about {n} particles, estimated {secs / 60:.0f} min on two cores "
               f"(settling is cached in {cache})")
    t_wall = time.perf_counter()
    with data_schema.open_campaign(path) as tree:
        sleeper = args.sleeper or default_sleeper(tree)
        passages = (args.passages.split(",") if args.passages
                    else loaded_passages(tree, sleeper, args.max_passages))
        hist = {p: passage_histories(tree, sleeper, p) for p in passages}
    results = []
    for pid, h in hist.items():
        t, p = h["load_time_s"], h["load_N"]
        wt = np.asarray(h["wheel_times_s"], float)
        up = np.nonzero(p > 0.1 * np.nanmax(p))[0]
        first = min(float(t[up[0]]) if len(up) else float(t[0]), float(wt[0]) if len(wt) else np.inf)
        start = max(float(t[0]), first - 0.05)
        m = (t >= start) & (t <= start + args.duration)
        if m.sum() < 2:
            raise InputError(f"passage {pid}: no rail-seat load in the window", key="--duration")
        depth = args.depth if args.depth is not None else (
            h["accelerometer_depth_m"] if math.isfinite(h["accelerometer_depth_m"]) else 0.12)
        meas = h["measured"]
        meas = meas.assign_coords(time=meas["time"].values - float(t[m][0]))
        meas = meas.sel(time=slice(0.0, args.duration))
        wheels = wt - float(t[m][0])
        wheels = wheels[(wheels >= 0) & (wheels <= args.duration)]
        if len(wheels) == 0:
            raise InputError(f"passage {pid}: no wheel within {args.duration} s", key="--duration")

        drive, band = prepared_load(h, m, band=args.band, keep_noise=args.keep_load_noise,
                                    sample_rate_hz=SAMPLE_RATE_HZ, key="--band")
        _say(args, f"passage {pid}: acceleration compared below {band['upper_hz']:.0f} Hz ({band['why']})")

        def load_on(c, preload=0):
            sim, sl, st = preloaded_bed(c, cache, t[m], drive, preload, progress=not args.quiet)
            return run_load(sim, sl, st, c, t[m], drive, depth_m=depth, sample_rate_hz=SAMPLE_RATE_HZ,
                            lowpass_hz=band["upper_hz"], progress=not args.quiet), st

        run0, state = load_on(cfg)

        def rerun(effect, accepted):
            # a rebuilt bed carries the traffic too once that was accepted
            preload = args.preload if effect == "traffic_compaction" or "traffic_compaction" in accepted else 0
            if effect == "traffic_compaction":
                _say(args, f"  {effect}: {preload} passes of the measured load before the passage")
                new, st = load_on(cfg, preload)
                return new, {"cycles": preload, "settlement_mm": 1e3 * st["preload_settlement_m"]}
            c = dataclasses.replace(cfg, deposit_mu=0.0) if "bed_compaction" in (*accepted, effect) else cfg
            if effect == "bed_compaction":
                params = {"deposit_mu": 0.0}
            else:
                c = dataclasses.replace(c, sand_content=0.0 if cfg.sand_content > 0 else args.sand_content)
                params = {"sand_content": c.sand_content, "sand_cg": c.sand_cg}
            _say(args, f"  {effect}: rebuilding the bed ({params})")
            return load_on(c, preload)[0], params

        loop = run_dem_loop(run0, meas, wheels, rerun=rerun,
                            candidates=cands,
                            say=lambda s: _say(args, s))
        results.append({"passage": pid, "loop": loop, "measured": meas, "state": state,
                        "wheels": wheels, "band": band})
    first = results[0]
    bed = {k: first["state"].get(k) for k in ("particles", "clumps", "sand", "balls_per_stone",
                                               "porosity", "coordination", "unbalanced_ratio",
                                               "sand_under_sleeper", "sand_bearing_share")}
    out = {"campaign": path.name, "sleeper": str(sleeper), "passages": list(hist),
           "bed_kind": args.bed, "bed": bed,
           "config": dataclasses.asdict(cfg),
           "before": first["loop"]["before"],
           **first["loop"]["final"],
           "steps": first["loop"]["steps"], "tried": first["loop"]["tried"],
           "acceleration_band_hz": first["band"]["upper_hz"],
           "per_passage": [{"passage": r["passage"], "acceleration_band": r["band"], **r["loop"]["final"]}
                           for r in results],
           "subgrade_k_N_m3": first["loop"]["k_s"], "subgrade_c_Ns_m3": first["loop"]["c_s"],
           "wall_time_s": time.perf_counter() - t_wall}
    print(format_result(out))
    if args.out:
        Path(args.out).mkdir(parents=True, exist_ok=True)
        fig = Path(args.out) / f"dem_validate_{args.bed}.png"
        overlay_figure([(f"{args.bed}, passage {r['passage']}", r["measured"], r["loop"]["simulated"],
                         r["wheels"]) for r in results], fig)
        print(f"wrote {fig}")
        for r in results:
            nc = Path(args.out) / f"dem_validate_{args.bed}_{r['passage']}.nc"
            write_histories(nc, r["measured"], r["loop"]["simulated"], r["wheels"],
                            title=f"loadshare dem validate: sleeper {sleeper}, passage {r['passage']}, "
                                  f"{args.bed} bed")
            print(f"wrote {nc}")
    if args.json:
        from loadshare.atomic import write_text

        write_text(Path(args.json), json.dumps(out, indent=2, default=_json_default))
        print(f"wrote {args.json}")
    return 0


def write_histories(path, measured, simulated, wheels, *, title: str) -> None:
    """The compared histories as one netCDF file (CF): the measured ones on
    ``time_measured``, the simulation's on ``time_simulated`` (s since the
    compared window's start), SI units, displacement downward, acceleration
    upward; ``wheel_time_s`` the wheels over the sleeper."""
    import xarray as xr

    from loadshare.atomic import atomic_path

    ds = xr.Dataset(attrs={"Conventions": "CF-1.10", "title": title, "source": "loadshare dem validate"})
    for prefix, src, dim in (("measured", measured, "time_measured"), ("simulated", simulated, "time_simulated")):
        ds.coords[dim] = (dim, np.asarray(src["time"].values, float),
                          {"units": "s", "standard_name": "time", "long_name": f"{prefix} time since the window's start"})
        for name, da in src.data_vars.items():
            if da.dims == ("time",):
                attrs = {k: v for k, v in da.attrs.items() if isinstance(v, (str, int, float))}
                ds[f"{prefix}_{name}"] = (dim, np.asarray(da.values, float), attrs)
    ds["wheel_time_s"] = ("wheel", np.asarray(wheels, float), {"units": "s", "long_name": "wheel over the sleeper"})
    with atomic_path(path, suffix=".nc") as tmp:
        ds.to_netcdf(tmp, engine="netcdf4")


def _candidates(text):
    names = [c.strip() for c in text.split(",") if c.strip()]
    bad = [c for c in names if c not in CANDIDATES]
    if bad:
        raise InputError(f"unknown candidate {bad[0]!r} (known: {', '.join(CANDIDATES)})",
                         key="--candidates")
    return tuple(names)


def _json_default(v):
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, tuple):
        return list(v)
    return str(v)


def format_result(out: dict) -> str:
    b = out["bed"]
    lines = [f"sleeper {out['sleeper']}, passages {', '.join(out['passages'])}, {out['bed_kind']} bed: "
             f"{b['particles']} particles ({b['clumps']} stones of {b['balls_per_stone']} balls, "
             f"{b['sand']} sand), porosity {b['porosity']:.3f}, coordination {b['coordination']:.2f}, "
             f"unbalanced ratio {b['unbalanced_ratio']:.1e}"
             + (f"; sand carries {100 * b['sand_bearing_share']:.1f} % of the sleeper's bearing"
                if b.get("sand") and b.get("sand_bearing_share") is not None else ""),
             f"{'step':<22}{'displacement %':>15}{'accel. mean %':>15}{'RMSE mm':>10}"]

    def row(name, e):
        return (f"{name:<22}{e['displacement_peak_error_pct']:>+15.1f}"
                f"{e['acceleration_peak_error_pct']['mean']:>15.1f}{e['rmse_displacement_mm']:>10.3f}")

    lines.append(row("DEM, rigid base", out["before"]))
    for s in out["steps"]:
        lines.append(row("+ " + s["effect"], s))
    rejected = [t["effect"] for t in out["tried"] if not t["accepted"]]
    if rejected:
        lines.append("not accepted: " + ", ".join(rejected))
    acc = out["acceleration_peak_error_pct"]["per_wheel"]
    lines.append("per-wheel acceleration difference %: " + " ".join(f"{v:+.1f}" for v in acc)
                 + (f" (below {out['acceleration_band_hz']:.0f} Hz)" if out.get("acceleration_band_hz") else ""))
    return "\n".join(lines)
