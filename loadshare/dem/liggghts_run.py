"""A ``dem run`` folder on LIGGGHTS: export its bed as a deck, read the deck's run back.

:func:`export_run` rebuilds the run's bed at the load start from its
scenario file (``dem_scenario.npz``, :mod:`dem_core.scenario`: spheres,
walls, laws, the sleeper and the load history still to come) and writes it
as a LIGGGHTS deck (:func:`dem_core.liggghts.write_deck`), with the grains
at the accelerometer's depth as a probe.  The measured histories and the
wheel times travel with it.  :func:`import_run` turns what LIGGGHTS wrote
into the same dataset ``dem run`` writes (``sleeper_displacement_m``
positive downward, m; ``sleeper_reaction_N`` upward, N;
``ballast_acceleration_m_s2`` the probe's mean vertical acceleration,
m/s^2, low-passed as the run's own) and into the same comparison against
the measurement (:func:`loadshare.dem.validation.compare`).

A clump bed (``dem validate``) is not exported: LIGGGHTS-PUBLIC's
``fix multisphere`` cannot read a settled clump bed; LAMMPS with ``fix
rigid/small`` over molecule ids is the engine for that.
"""
from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import xarray as xr

from loadshare.errors import InputError

SCENARIO = "dem_scenario.npz"
EXPORT = "export.json"


def _run_file(run: Path, name: str) -> Path:
    p = run / name
    if not p.is_file():
        raise InputError(f"no {name}: not a folder written by 'loadshare dem run' (or one "
                         "written before it kept its scenario)", file=run)
    return p


def export_run(run, out, *, sample_steps: int | None = None, presettle_s: float = 0.0) -> dict:
    """Write the LIGGGHTS deck of the ``dem run`` folder ``run`` into ``out``.
    Returns the export's description (also written to ``out/export.json``).

    A data file cannot carry the shear springs of the contacts, so the
    exported bed starts with none: it re-settles under the load of the load
    start, and that settlement is part of LIGGGHTS's displacement.  With
    ``presettle_s`` (s) it settles that long under that load first and
    displacements are taken from there instead."""
    from dem_core import DemInputError
    from dem_core.liggghts import write_deck
    from dem_core.scenario import load_scenario

    run, out = Path(run), Path(out)
    try:
        sim, setup = load_scenario(_run_file(run, SCENARIO))
    except DemInputError as exc:
        raise InputError(str(exc), file=run / SCENARIO) from None
    result = xr.open_dataset(_run_file(run, "dem_result.nc"))
    try:
        cfg = json.loads(result.attrs["config_json"])
        zc = float(result.attrs["accelerometer_z_m"])
        t_sim = result["time"].values
    finally:
        result.close()
    band = cfg.get("accelerometer_band_m") or cfg["grain_diameter_m"]
    z = sim.positions[:, 2]
    probes = np.nonzero(np.abs(z - zc) <= 0.5 * band)[0]
    if probes.size == 0:  # the run's own rule when no grain sits in the band
        probes = np.argsort(np.abs(z - zc))[:max(1, int(0.5 * len(z) ** (2 / 3)))]
    dt = float(sim.dt or 0.3 * sim.critical_timestep())
    if sample_steps is None:
        sample_steps = max(1, int(round(1.0 / (cfg["sample_rate_hz"] * dt))))
    try:
        write_deck(sim, out, time_s=setup["until_s"] - sim.time, dt=dt, probe_ids=probes,
                   sample_steps=sample_steps, chunk_steps=sample_steps, presettle_s=presettle_s)
    except DemInputError as exc:
        raise InputError(str(exc), file=run) from None
    for name in ("dem_measured.nc", "dem_comparison.json", "dem_result.nc"):
        if (run / name).is_file():
            shutil.copyfile(run / name, out / ("dem_core_" + name if name == "dem_result.nc" else name))
    info = {"run": run.name, "t_load_start_s": float(sim.time), "n_spheres": int(sim.n_spheres),
            "n_probe_grains": int(probes.size), "dt_s": dt, "sample_steps": int(sample_steps),
            "accel_lowpass_hz": cfg.get("accel_lowpass_hz"), "presettle_s": float(presettle_s),
            "simulated_s": float(t_sim[-1]) if len(t_sim) else 0.0}
    (out / EXPORT).write_text(json.dumps(info, indent=2))
    return info


def import_run(deck) -> tuple[xr.Dataset, dict]:
    """``(simulated, comparison)`` from a deck that LIGGGHTS has run: the
    dataset on ``dem run``'s conventions and, where the measured histories
    came along, the comparison with them (and with dem_core's own run)."""
    from dem_core import DemInputError
    from dem_core.liggghts import read_run

    from loadshare.dem.validation import compare, lowpass

    deck = Path(deck)
    info = json.loads(_run_file(deck, EXPORT).read_text())
    try:
        res = read_run(deck)
    except DemInputError as exc:
        raise InputError(str(exc), file=deck) from None
    s = res["sleeper"]
    t = s["time_s"] - info["t_load_start_s"]
    vz = s.get("probe_vz_m_s", np.zeros_like(t))
    acc = np.zeros_like(vz)
    if len(t) > 1:
        acc[1:] = np.diff(vz) / np.diff(t)
        acc[0] = acc[1]
    if info.get("accel_lowpass_hz"):
        acc = lowpass(t, acc, float(info["accel_lowpass_hz"]))
    ds = xr.Dataset(coords={"time": ("time", t, {"units": "s", "long_name": "time since the first load sample"})})
    ds["sleeper_displacement_m"] = ("time", -s["displacement_m"],
                                    {"units": "m", "long_name": "sleeper displacement, positive downward"})
    ds["sleeper_velocity_m_s"] = ("time", -s["vz_m_s"], {"units": "m s-1",
                                                         "long_name": "sleeper velocity, positive downward"})
    ds["sleeper_reaction_N"] = ("time", s["contact_force_N"],
                                {"units": "N", "long_name": "ballast force on the sleeper, upward"})
    ds["ballast_acceleration_m_s2"] = ("time", acc, {
        "units": "m s-2", "long_name": "vertical ballast acceleration at the accelerometer depth"})
    ds.attrs.update({"title": "DEM ballast bed under a sleeper slice, run by LIGGGHTS",
                     "source": "LIGGGHTS deck written by dem_core.liggghts", "run": info["run"],
                     "n_particles": info["n_spheres"]})
    out = {}
    meas_path = deck / "dem_measured.nc"
    if meas_path.is_file():
        with xr.open_dataset(meas_path) as meas:
            meas = meas.load()
        wt = None
        if (deck / "dem_comparison.json").is_file():
            wt = json.loads((deck / "dem_comparison.json").read_text()).get("wheel_times_s")
        out = compare(meas, ds, wheel_times_s=None if wt is None else np.asarray(wt, float))
    ours = deck / "dem_core_dem_result.nc"
    if ours.is_file():
        with xr.open_dataset(ours) as dc_ds:
            d_dc = dc_ds["sleeper_displacement_m"].values
            t_dc = dc_ds["time"].values
        d_lig = np.interp(t_dc, t, ds["sleeper_displacement_m"].values)
        peak = float(np.max(np.abs(d_dc)))
        out["engines"] = {
            "dem_core_peak_displacement_mm": 1e3 * peak,
            "liggghts_peak_displacement_mm": 1e3 * float(np.max(np.abs(d_lig))),
            "largest_history_difference_pct_of_peak": 100 * float(np.max(np.abs(d_lig - d_dc))) / peak
            if peak > 0 else float("nan")}
    return ds, out
