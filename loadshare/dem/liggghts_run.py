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
the measurement (:func:`loadshare.dem.validation.compare`).  Where the deck
dumped its contacts, the import also gives the contact snapshots ``dem run``
writes (``initial`` at the load start, ``peak`` at the dumped frame nearest
the peak load, ``end``; :func:`dem_core.output.write_contact_snapshots`) and
the energy terms of the balance (``energy_boundary_work_J`` from the
sleeper's force and motion at every sample; ``energy_strain_J``,
``energy_kinetic_J``, ``energy_gravitational_J`` at the dumped frames,
interpolated linearly between them; ``energy_dissipated_J`` what the balance
leaves, the dashpots' and friction's work together, which LIGGGHTS does not
dump), so that ``loadshare dem report`` reads an imported deck as a run.
The contacts with the plane walls are not in LIGGGHTS's dumps.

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


def export_run(run, out, *, sample_steps: int | None = None, presettle_s: float = 0.0,
               contact_frames: int = 100) -> dict:
    """Write the LIGGGHTS deck of the ``dem run`` folder ``run`` into ``out``.
    Returns the export's description (also written to ``out/export.json``).

    A data file cannot carry the shear springs of the contacts, so the
    exported bed starts with none: it re-settles under the load of the load
    start, and that settlement is part of LIGGGHTS's displacement.  With
    ``presettle_s`` (s) it settles that long under that load first and
    displacements are taken from there instead.  ``contact_frames``
    contact lists (and particle frames) are dumped over the load history,
    evenly (0: none), for the Section 4.3 analyses and the energies."""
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
    time_s = setup["until_s"] - sim.time
    contact_steps = int(np.ceil(time_s / dt / contact_frames)) if contact_frames > 0 else None
    try:
        write_deck(sim, out, time_s=time_s, dt=dt, probe_ids=probes, contact_steps=contact_steps,
                   sample_steps=sample_steps, chunk_steps=sample_steps, presettle_s=presettle_s)
    except DemInputError as exc:
        raise InputError(str(exc), file=run) from None
    for name in ("dem_measured.nc", "dem_comparison.json", "dem_result.nc"):
        if (run / name).is_file():
            shutil.copyfile(run / name, out / ("dem_core_" + name if name == "dem_result.nc" else name))
    info = {"run": run.name, "t_load_start_s": float(sim.time), "n_spheres": int(sim.n_spheres),
            "n_probe_grains": int(probes.size), "dt_s": dt, "sample_steps": int(sample_steps),
            "accel_lowpass_hz": cfg.get("accel_lowpass_hz"), "presettle_s": float(presettle_s),
            "contact_frames": int(contact_frames),
            "simulated_s": float(t_sim[-1]) if len(t_sim) else 0.0}
    (out / EXPORT).write_text(json.dumps(info, indent=2))
    return info


def _snapshots(res: dict, t_load_start: float, t_peak: float | None) -> dict:
    """``initial``, ``peak`` and ``end`` frames of the contact network, as
    :func:`dem_core.output.contact_snapshot` gives them (times since the load start)."""
    meta = res["meta"]
    frames = [f for f in res["frames"] if "contacts" in f]
    if not frames:
        return {}
    times = np.array([f["time_s"] for f in frames]) - t_load_start
    picks = {"initial": 0}
    if t_peak is not None:
        picks["peak"] = int(np.argmin(np.abs(times - t_peak)))
    picks["end"] = len(frames) - 1
    materials = sorted({t["material"] for t in meta["types"]} | set(meta["wall_types"]))
    mat_index = np.array([materials.index(t["material"]) for t in meta["types"]])
    kinds = np.array(meta["boundaries"], dtype=str)
    out = {}
    for name, k in picks.items():
        f = frames[k]
        centre = np.full((len(kinds), 3), np.nan)
        half = np.full((len(kinds), 3), np.nan)
        if "sleeper" in meta:
            b = int(meta["sleeper"]["boundary"])
            centre[b], half[b] = f["sleeper_centre_m"], meta["sleeper"]["half_extents_m"]
        c = f["contacts"]
        out[name] = {"time": float(times[k]), "position": f["positions"], "radius": f["radii"],
                     "body": np.full(len(f["radii"]), -1, dtype=np.int64),
                     "material": mat_index[f["type"] - 1], "material_names": np.array(materials, dtype=str),
                     "i": c["i"], "j": c["j"], "point": c["point"], "normal_force": c["normal_force"],
                     "shear_force": c["shear_force"], "overlap": c["overlap"],
                     "boundary_kind": kinds, "boundary_centre": centre, "boundary_half_extents": half}
    return out


def _energies(res: dict, t_sample, t_load_start: float) -> dict:
    """Energy terms (J, changes since the load start) on the sample times ``t_sample`` (s since
    the load start): the sleeper's work on the bed ``W = int -F_c v dt`` from every sample, the
    stored terms from the dumped frames (:func:`dem_core.liggghts.frame_energies`)."""
    from dem_core.liggghts import frame_energies

    s = res["sleeper"]
    power = -s["contact_force_N"] * s["vz_m_s"]
    work = np.r_[0.0, np.cumsum(0.5 * (power[1:] + power[:-1]) * np.diff(s["time_s"]))]
    out = {"boundary_work": work}
    frames = [f for f in res["frames"] if "contacts" in f and f["time_s"] >= t_load_start - 1e-12]
    if len(frames) < 2:
        return out
    tf = np.array([f["time_s"] for f in frames]) - t_load_start
    per = [frame_energies(f, res["meta"]) for f in frames]
    for key in ("strain", "kinetic", "gravitational"):
        vals = np.array([e[key] for e in per])
        out[key] = np.interp(t_sample, tf, vals - vals[0])
    out["dissipated"] = out["boundary_work"] - out["strain"] - out["kinetic"] - out["gravitational"]
    return out


def import_run(deck) -> tuple[xr.Dataset, dict, dict]:
    """``(simulated, comparison, snapshots)`` from a deck that LIGGGHTS has run: the
    dataset on ``dem run``'s conventions and, where the measured histories
    came along, the comparison with them (and with dem_core's own run); the
    contact snapshots by name (empty where the deck dumped no contacts)."""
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
                     "n_particles": info["n_spheres"], "engine": "LIGGGHTS"})
    ours = deck / "dem_core_dem_result.nc"
    t_peak, dc_disp = None, None
    if ours.is_file():
        with xr.open_dataset(ours) as dc_ds:
            dc_disp = (dc_ds["time"].values, dc_ds["sleeper_displacement_m"].values)
            ds.attrs.update({k: dc_ds.attrs[k] for k in ("campaign", "passage", "sleeper")
                             if k in dc_ds.attrs})
            # its own label in a report beside dem_core's run of the same bed
            ds.attrs["bed"] = f"{dc_ds.attrs.get('bed', info['run'])} (LIGGGHTS)"
            if "rail_seat_load_N" in dc_ds:
                load = dc_ds["rail_seat_load_N"]
                ds["rail_seat_load_N"] = ("time", np.interp(t, dc_ds["time"].values, load.values),
                                          {"units": "N", "long_name": "rail-seat load (input)"})
                t_peak = float(dc_ds["time"].values[int(np.argmax(load.values))])
    for key, vals in _energies(res, t, info["t_load_start_s"]).items():
        ds[f"energy_{key}_J"] = ("time", vals, {"units": "J", "long_name": (
            f"change of {key.replace('_', ' ')} since the load start" if key != "dissipated" else
            "W - (dEk + dEg + dEs): dashpots and friction together")})
    snapshots = _snapshots(res, info["t_load_start_s"], t_peak)
    out = {}
    meas_path = deck / "dem_measured.nc"
    if meas_path.is_file():
        with xr.open_dataset(meas_path) as meas:
            meas = meas.load()
        wt = None
        if (deck / "dem_comparison.json").is_file():
            wt = json.loads((deck / "dem_comparison.json").read_text()).get("wheel_times_s")
        out = compare(meas, ds, wheel_times_s=None if wt is None else np.asarray(wt, float))
    if dc_disp is not None:
        t_dc, d_dc = dc_disp
        d_lig = np.interp(t_dc, t, ds["sleeper_displacement_m"].values)
        peak = float(np.max(np.abs(d_dc)))
        out["engines"] = {
            "dem_core_peak_displacement_mm": 1e3 * peak,
            "liggghts_peak_displacement_mm": 1e3 * float(np.max(np.abs(d_lig))),
            "largest_history_difference_pct_of_peak": 100 * float(np.max(np.abs(d_lig - d_dc))) / peak
            if peak > 0 else float("nan")}
    return ds, out, snapshots
