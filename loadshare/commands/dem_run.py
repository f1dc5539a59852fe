"""``loadshare dem run CAMPAIGN.nc --sleeper 4 --passage ID -o OUTDIR``

Drives the DEM ballast-bed slice (:mod:`loadshare.dem.sphere_slice`) by the
measured rail-seat load of one sleeper during one passage and compares the
simulated sleeper displacement and ballast acceleration with the measured
ones.  Writes ``OUTDIR/dem_result.nc`` (simulated histories),
``OUTDIR/dem_measured.nc``, ``OUTDIR/dem_scenario.npz`` (the bed at the load
start with its set-up), ``OUTDIR/dem_contacts.nc`` (contacts and
positions at the load start, the peak load and the end), ``OUTDIR/vtk/*.pvd`` (ParaView series),
``OUTDIR/dem_comparison.png`` and ``OUTDIR/dem_comparison.json``, and
prints the comparison.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from loadshare.commands.dem_validate import add_load_arguments
from loadshare.errors import InputError


def add_arguments(parser) -> None:
    parser.add_argument("campaign", help="canonical campaign netCDF file (from loadshare ingest)")
    parser.add_argument("--sleeper", required=True, help="label of the sleeper whose measured rail-seat load drives the bed, e.g. 4")
    parser.add_argument("--passage", required=True, help="identifier of the passage whose load history is used (as in loadshare info)")
    parser.add_argument("-o", "--out", required=True, help="folder to write the simulated and measured histories, VTK series, figure and JSON into")
    parser.add_argument("--side", default=None, help="rail seat side L or R whose load drives the bed (default: the first instrumented)")
    parser.add_argument("--duration", type=float, default=1.0,
                        help="simulated seconds of the load history (default 1.0)")
    parser.add_argument("--start", type=float, default=None,
                        help="start, s after the passage window start (default: 0.1 s "
                             "before the load first rises)")
    parser.add_argument("--depth", type=float, default=None,
                        help="accelerometer depth below the sleeper (m; default: sensors.csv)")
    add_load_arguments(parser)
    parser.add_argument("--bed-depth", type=float, default=0.35, help="depth of the ballast bed under the sleeper in m (default 0.35)")
    parser.add_argument("--grain", type=float, default=0.045, help="mean ballast grain diameter in m (default 0.045)")
    parser.add_argument("--box", type=float, default=0.30, help="plan size (length and width) of the simulated slice of bed in m (default 0.30)")
    parser.add_argument("--rolling", type=float, default=0.4,
                        help="rolling friction coefficient standing in for grain angularity "
                             "(default 0.4)")
    parser.add_argument("--settle-max", type=float, default=3.0,
                        help="simulated seconds of settling at most (default 3)")
    parser.add_argument("--threads", type=int, default=None, help="numba threads of the DEM kernels (default: 1 below 4000 grains, else all)")
    parser.add_argument("--seed", type=int, default=1,
                        help="seed of the grain sizes and packing, for a reproducible bed (default 1)")
    parser.add_argument("--no-vtk", action="store_true", help="do not write the ParaView (VTK) series of the grains")
    parser.add_argument("--quiet", action="store_true", help="no progress bar (by default one is drawn when standard error is a terminal)")


def run(args) -> int:
    import data_schema

    from loadshare.commands._output import StepProgress
    from loadshare.dem.load_history import passage_histories, prepared_load
    from loadshare.dem.sphere_slice import BallastBedConfig, simulate_ballast_bed
    from loadshare.dem.validation import compare, format_comparison

    path = Path(args.campaign)
    if not path.is_file():
        raise InputError("no such campaign file", file=path)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    tree = data_schema.open_campaign(path)
    h = passage_histories(tree, args.sleeper, args.passage, side=args.side)
    t, p = h["load_time_s"], h["load_N"]
    wt = np.asarray(h["wheel_times_s"], dtype=float)
    start = args.start
    if start is None:
        # 0.1 s before the load first rises (bogie axles are too close for
        # every wheel to stand out as a peak, so do not rely on wt[0])
        up = np.nonzero(p > 0.1 * np.nanmax(p))[0]
        first = float(t[up[0]]) if len(up) else float(t[0])
        if len(wt):
            first = min(first, float(wt[0]))
        start = max(float(t[0]), first - 0.1)
    m = (t >= start) & (t <= start + args.duration)
    if m.sum() < 2:
        raise InputError(f"no rail-seat load samples between {start:.3f} s and "
                         f"{start + args.duration:.3f} s of the passage", key="--start")
    depth = args.depth
    if depth is None:
        depth = h["accelerometer_depth_m"] if math.isfinite(h["accelerometer_depth_m"]) else 0.15
    drive, band = prepared_load(h, m, band=args.band, keep_noise=args.keep_load_noise,
                                sample_rate_hz=BallastBedConfig.sample_rate_hz, key="--band")
    cfg = BallastBedConfig(box_x_m=args.box, box_y_m=args.box, bed_depth_m=args.bed_depth,
                           grain_diameter_m=args.grain, accelerometer_depth_m=depth,
                           max_duration_s=args.duration, seed=args.seed, threads=args.threads,
                           settle_max_s=args.settle_max, mu_rolling=args.rolling,
                           accel_lowpass_hz=band["upper_hz"],
                           vtk_dir=None if args.no_vtk else str(out / "vtk"),
                           progress=False if args.quiet else StepProgress("DEM"))
    from dem_core.output import ContactSnapshots

    # the contact network at the peak load and at the end, for the Section 4.3 analyses
    snaps = ContactSnapshots({"peak": float(t[m][np.argmax(p[m])] - t[m][0])})
    from dem_core.scenario import Hooks, ScenarioRecorder

    # the bed at the load start with its set-up, for another engine (dem export-liggghts)
    scenario = ScenarioRecorder(out / "dem_scenario.npz", float(t[m][-1] - t[m][0]))
    try:
        sim = simulate_ballast_bed(t[m], drive, cfg, snapshots=Hooks(snaps, scenario))
    finally:
        if cfg.progress:
            cfg.progress.close()
    # measured histories on the simulation's clock (origin at the first load sample)
    meas = h["measured"]
    t0 = float(t[m][0])
    meas = meas.assign_coords(time=meas["time"].values - t0)
    meas = meas.sel(time=slice(0.0, float(sim["time"].values[-1])))
    c = compare(meas, sim, wheel_times_s=wt - t0)
    c["channels"] = h["channels"]
    c["acceleration_band"] = band
    c["passage"] = str(args.passage)
    c["sleeper"] = str(args.sleeper)
    c["energy_closure"] = float(sim.attrs["energy_closure"])
    c["n_particles"] = int(sim.attrs["n_particles"])

    from dem_core.output import write_dataset

    sim.attrs["campaign"] = str(path.name)
    sim.attrs["passage"] = str(args.passage)
    sim.attrs["sleeper"] = str(args.sleeper)
    sim.attrs["start_in_passage_s"] = t0
    write_dataset(sim, out / "dem_result.nc")
    write_dataset(meas, out / "dem_measured.nc")
    snaps.save(out / "dem_contacts.nc", attrs={"passage": str(args.passage),
                                                 "sleeper": str(args.sleeper)})
    from loadshare.atomic import write_text

    write_text(out / "dem_comparison.json", json.dumps(c, indent=2, default=float))
    _figure(meas, sim, c, out / "dem_comparison.png")
    print(format_comparison(c))
    print(f"energy closure of the particles: {100 * c['energy_closure']:.2f} % "
          f"({c['n_particles']} grains)")
    print(f"wrote {out}")
    return 0


def _figure(meas, sim, c, path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from loadshare.atomic import atomic_path

    fig, ax = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    if "sleeper_displacement_m" in meas:
        ax[0].plot(meas["time"], 1e3 * meas["sleeper_displacement_m"], label="test", color="k")
    ax[0].plot(sim["time"], 1e3 * sim["sleeper_displacement_m"], label="simulation", color="C3")
    ax[0].set_ylabel("sleeper displacement (mm)")
    ax[0].invert_yaxis()
    ax[0].legend()
    if "ballast_acceleration_m_s2" in meas:
        a = meas["ballast_acceleration_m_s2"].values
        ax[1].plot(meas["time"], (a - np.nanmedian(a)) / 9.80665, label="test", color="k", lw=0.6)
    ax[1].plot(sim["time"], sim["ballast_acceleration_m_s2"] / 9.80665, label="simulation",
               color="C3", lw=0.8)
    for tw in c.get("wheel_times_s", []):
        ax[1].axvline(tw, color="0.8", lw=0.5)
    ax[1].set_ylabel("ballast acceleration (g)")
    ax[1].set_xlabel("time (s)")
    ax[1].legend()
    fig.tight_layout()
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=120, format="png")
    plt.close(fig)
