"""The load step: a settled bed's sleeper driven by a rail-seat load history, with the subgrade.

Sleeper (a rigid :class:`dem_core.BoxSleeper`, guided vertically)::

    M dv/dt = -f max(P(t), 0) + R_s(t) - M g                 (N)

``P`` the measured rail-seat load (N), ``f`` = :attr:`BedConfig.load_fraction`,
``M`` the modelled share of the sleeper's mass, ``R_s`` the ballast's force
on it.  A rail seat only pushes, hence ``max(P, 0)``.

Subgrade: the DEM base is rigid; the subgrade under it is a Kelvin-Voigt
layer in series (per unit base area ``A_b``), the bed's mass ``M_bed``
riding on it::

    M_bed d^2u_b/dt^2 + k_s A_b u_b + c_s A_b du_b/dt = R_b(t) - R_b(0)   (N)

``k_s`` modulus of subgrade reaction (N/m^3), ``c_s`` (N s/m^3), ``R_b`` the
stones' force on the base, ``u_b`` its settlement (m, downward positive).
The bed rides on the base, so the sleeper's displacement is
``u = u_DEM + u_b`` and the grains' vertical acceleration is
``a = a_DEM - d^2 u_b/dt^2`` (upward positive).  Neglected: the subgrade's
own participating mass, and the change the moving base makes to the
stones' forces on it (the rigid-base ``R_b`` drives the layer; the wheel
passage loads at a few hertz to tens of hertz, below the bed's own modes).

Ballast acceleration at the accelerometer's depth ``h`` below the sleeper
bottom: the mass-weighted vertical velocity of the stones whose centre
lies within one stone size of that depth under the sleeper, differenced
over each sampling interval (a boxcar mean that does not alias the
contact rattle) and low-passed at ``lowpass_hz``.
"""
from __future__ import annotations

import dataclasses
import math
import time as _time

import numpy as np
import xarray as xr

from loadshare.dem.bed import G, BedConfig, bed_dt, check_bed
from loadshare.dem.load_history import check_history
from loadshare.dem.validation import lowpass


#: sampling rate (Hz) of the load step's histories
SAMPLE_RATE_HZ = 2000.0
#: part of the preloaded bed's cache key; raised when a change of the
#: simulation makes earlier cached traffic passes wrong
TRAFFIC_CACHE_VERSION = 2


def _drive(sim, sleeper, cfg: BedConfig, load_time_s, load_N, hold_last: bool):
    """Set the sleeper's force to ``-f max(P, 0)`` of the history from now on
    (held at its last value after it with ``hold_last``, else 0); returns
    the history's time (s, from its start) and load (N, clipped at 0)."""
    t_in, p_in = check_history(load_time_s, load_N)
    t_load = t_in - t_in[0]
    p_load = np.maximum(p_in, 0.0)
    frac = cfg.load_fraction
    t0 = float(sim.time)
    after = float(p_load[-1]) if hold_last else 0.0
    sleeper.load["fn"] = lambda t: -frac * np.interp(np.asarray(t, float) - t0, t_load, p_load,
                                                    left=0.0, right=after)
    return t_load, p_load


def run_load(sim, sleeper, state: dict, cfg: BedConfig, load_time_s, load_N, *,
             depth_m: float = 0.12, sample_rate_hz: float = SAMPLE_RATE_HZ,
             lowpass_hz: float | None = 200.0, progress: bool = False) -> xr.Dataset:
    """Drive the sleeper of a settled bed by ``load_N`` (N) at ``load_time_s`` (s).

    Refuses (:func:`check_bed`) a bed that is not at the stated state.
    Returns a Dataset on ``time`` (s since the first load sample) with the
    DEM's own (rigid-base) histories: ``rail_seat_load_N``,
    ``sleeper_displacement_dem_m`` (downward positive), ``base_force_N``
    (change since the load start, downward on the base positive),
    ``ballast_acceleration_dem_m_s2`` (upward positive, low-passed); attrs:
    the bed state, ``dt_s``, ``wall_time_load_s``.
    """
    check_bed(state, cfg)
    t0 = float(sim.time)
    t_load, p_load = _drive(sim, sleeper, cfg, load_time_s, load_N, hold_last=True)
    frac = cfg.load_fraction
    sim.local_damping = 0.0
    dt = bed_dt(sim, state)
    z0 = float(sleeper.position[2])
    bottom = z0 - float(sleeper.half_extents[2])
    cx = sim.clump_positions
    x0, x1 = cfg.sleeper_x_range
    size = 2.0 * float(np.median(np.linalg.norm(sim.positions - cx[np.maximum(sim.clump_ids, 0)],
                                                axis=1)[sim.clump_ids >= 0])) + 1e-3
    zc = bottom - depth_m
    near = np.abs(cx[:, 2] - zc) <= max(0.5 * size, 0.02)
    under = (cx[:, 0] >= x0) & (cx[:, 0] <= x1) & (cx[:, 1] <= 0.5 * cfg.sleeper_width_m + size)
    sel = np.nonzero(near & under)[0]
    if sel.size == 0:
        sel = np.argsort(np.abs(cx[:, 2] - zc))[:3]
    msel = sim.clump_masses[sel]
    rec = {k: [] for k in ("t", "disp", "vz", "base")}

    def sample(s):
        rec["t"].append(float(s.time) - t0)
        rec["disp"].append(z0 - float(sleeper.position[2]))
        rec["vz"].append(float(np.sum(msel * s.clump_velocities[sel, 2]) / np.sum(msel)))
        rec["base"].append(float(s.wall_forces()[0, 2]))

    sample(sim)
    every = max(1, int(round(1.0 / (sample_rate_hz * dt))))
    sim.add_fix(sample, every=every)
    wall = _time.perf_counter()
    sim.run(steps=int(math.ceil(float(t_load[-1]) / dt)), dt=dt, progress=progress)
    wall = _time.perf_counter() - wall
    t = np.asarray(rec["t"])
    vz = np.asarray(rec["vz"])
    acc = np.zeros_like(vz)
    if len(t) > 1:
        acc[1:] = np.diff(vz) / np.diff(t)
        acc[0] = acc[1]
    base = -np.asarray(rec["base"])
    ds = xr.Dataset(coords={"time": ("time", t, {"units": "s"})})
    ds["rail_seat_load_N"] = ("time", np.interp(t, t_load, p_load), {"units": "N"})
    ds["sleeper_displacement_dem_m"] = ("time", np.asarray(rec["disp"]), {
        "units": "m", "long_name": "sleeper displacement on a rigid base, downward"})
    ds["base_force_N"] = ("time", base - base[0], {
        "units": "N", "long_name": "change of the stones' force on the base, downward"})
    ds["ballast_acceleration_dem_m_s2"] = ("time", lowpass(t, acc, lowpass_hz), {
        "units": "m s-2", "long_name": "ballast acceleration at the depth, rigid base, upward",
        "lowpass_hz": np.nan if lowpass_hz is None else float(lowpass_hz)})
    ds.attrs.update({k: v for k, v in state.items() if isinstance(v, (int, float, bool))})
    ds.attrs.update({"dt_s": dt, "wall_time_load_s": wall, "load_fraction": frac,
                     "accelerometer_depth_m": depth_m, "n_accelerometer_stones": int(sel.size),
                     "base_area_m2": cfg.plan_area_at(0.0),
                     "bed_mass_kg": float(np.sum(sim.masses[sim.clump_ids < 0]) + np.sum(sim.clump_masses))})
    return ds


def traffic_preload(sim, sleeper, state: dict, cfg: BedConfig, load_time_s, load_N, cycles: int, *,
                    progress: bool = False, after_pass=None) -> dict:
    """The traffic a bed has carried before the campaign: ``cycles`` passes of
    the same rail-seat load history (N, at ``load_time_s``) on the sleeper,
    each followed by a rest with local damping, as the bed rests between
    trains.  A deposited bed is looser than one that has carried traffic:
    its first loads rearrange the stones for good (plastic settlement),
    which the measured passage, on a bed that has carried years of traffic,
    does not show.

    The rests between passes end at ten times ``cfg.settle_ratio`` (the
    stones at rest again; sand still percolating through the voids may keep
    the ratio above the guard's for seconds, and the next pass shakes it
    anyway), at most 5 % of ``cfg.settle_max_s`` each; the last rest
    settles to ``cfg.settle_ratio``, at most a quarter of it (the load step's
    guard, :func:`bed.check_bed`, then decides).  Returns the new state
    (:func:`bed.bed_state`, with the unbalanced ratio after the last rest
    and ``preload_cycles``, ``preload_settlement_m``: the sleeper's lasting
    settlement over the cycles, downward positive).

    Resumable: a ``state`` with ``preload_done`` passes (and the sleeper's
    level before the first, ``preload_z_start_m``) goes on with the next
    pass; ``after_pass(partial_state)`` is called after each pass's rest
    but the last (to checkpoint it)."""
    from loadshare.dem.bed import LOCAL_DAMPING, bed_state

    done = int(state.get("preload_done", 0))
    if not done:
        check_bed(state, cfg)
    dt = bed_dt(sim, state)
    z_start = float(state.get("preload_z_start_m", sleeper.position[2]))
    damping = sim.local_damping
    ratio = math.inf
    for k in range(done, int(cycles)):
        wall = _time.perf_counter()
        t_load, _ = _drive(sim, sleeper, cfg, load_time_s, load_N, hold_last=False)
        sim.local_damping = 0.0
        sim.run(steps=int(math.ceil(float(t_load[-1]) / dt)), dt=dt)
        sleeper.load["fn"] = lambda t: np.zeros(np.shape(t))
        sim.local_damping = damping if damping > 0 else LOCAL_DAMPING
        last = k == int(cycles) - 1
        target, limit = (cfg.settle_ratio, 0.25) if last else (10.0 * cfg.settle_ratio, 0.05)
        ratio = sim.run_to_equilibrium(ratio=target, max_steps=int(limit * cfg.settle_max_s / dt),
                                       check_every=500, dt=dt)
        if progress:
            print(f"  preload {k + 1}/{cycles}: settlement {1e3 * (z_start - float(sleeper.position[2])):.3f} mm, "
                  f"unbalanced ratio {ratio:.1e} ({_time.perf_counter() - wall:.0f} s)", flush=True)
        if after_pass is not None and not last:
            after_pass(dict(state, preload_done=k + 1, preload_z_start_m=z_start, unbalanced_ratio=float(ratio)))
    sim.local_damping = damping
    new = {k: v for k, v in state.items() if k not in ("preload_done", "preload_z_start_m")}
    new.update({k: v for k, v in bed_state(sim, cfg).items() if k != "unbalanced_ratio"})
    new["unbalanced_ratio"] = float(ratio)
    new["preload_cycles"] = int(cycles)
    new["preload_settlement_m"] = z_start - float(sleeper.position[2])
    return new


def _traffic_path(cfg: BedConfig, cache_dir, load_time_s, load_N, cycles: int, what: str):
    """The cache file of a bed after ``cycles`` passes of a load history,
    keyed by the bed, the history and ``cycles`` (``None`` without a cache)."""
    import hashlib
    from pathlib import Path

    if cache_dir is None:
        return None
    # the version: passes cached before dem_core cleared a switched-off
    # local damping force carried that force through the traffic
    h = hashlib.sha256(f"{cfg.key()} {int(cycles)} {TRAFFIC_CACHE_VERSION}".encode())
    h.update(np.ascontiguousarray(load_time_s, float).tobytes())
    h.update(np.ascontiguousarray(load_N, float).tobytes())
    return Path(cache_dir) / f"bed-{cfg.key()}-{what}-{h.hexdigest()[:16]}.npz"


def _save_state(sim, path, state: dict) -> None:
    from dem_core.checkpoint import save_checkpoint

    if path is not None:
        save_checkpoint(sim, path, extra={"state": {k: v for k, v in state.items() if k != "cached"}})


def preloaded_bed(cfg: BedConfig, cache_dir, load_time_s, load_N, cycles: int, *, progress: bool = False):
    """A settled bed (:func:`bed.settled_bed`) after :func:`traffic_preload`,
    the preloaded state cached beside the bed, keyed by the bed, the load
    history and ``cycles``: a second validation of the same passage starts
    from it, a run stopped during the traffic goes on after the last pass
    it finished, and a preloaded bed whose last rest stopped above the guard
    settles on from where it stopped (:func:`bed.settle_on`), as a settled
    bed does.  ``cycles`` 0 gives the settled bed.  A sandy bed that has
    carried traffic is the clean bed after the traffic with the sand poured
    into its cribs (:func:`sand_after_traffic`).  Returns ``(sim, sleeper,
    state)``."""
    from dem_core.checkpoint import load_checkpoint, restore_checkpoint
    from loadshare.dem.bed import settle_on, settled_bed

    if cfg.sand_content > 0 and int(cycles):
        return sand_after_traffic(cfg, cache_dir, load_time_s, load_N, cycles, progress=progress)
    sim, sleeper, state = settled_bed(cfg, cache_dir, progress=progress)
    if not int(cycles):
        return sim, sleeper, state
    path = _traffic_path(cfg, cache_dir, load_time_s, load_N, cycles, "traffic")

    def save(st=None):
        _save_state(sim, path, state if st is None else st)

    saved = None
    if path is not None and path.is_file():
        restore_checkpoint(sim, path)
        saved = dict(load_checkpoint(path)[1]["extra"]["state"])
    if saved is not None and "preload_done" not in saved:
        state = dict(saved, cached=True)
        if progress:
            print(f"  preload: reusing {path.name} ({state['preload_cycles']} passes, "
                  f"settlement {1e3 * state['preload_settlement_m']:.3f} mm)", flush=True)
    else:
        if saved is not None and progress:
            print(f"  preload: going on from {path.name} after pass {saved['preload_done']}", flush=True)
        # each pass is checkpointed: a run stopped in the traffic goes on from the last pass done
        state = dict(traffic_preload(sim, sleeper, saved or state, cfg, load_time_s, load_N, cycles,
                                     progress=progress, after_pass=save), cached=False)
        save()
    if not state["unbalanced_ratio"] <= cfg.max_ratio:
        z = float(sleeper.position[2])
        state = settle_on(sim, cfg, state, progress=progress)
        state["preload_settlement_m"] += z - float(sleeper.position[2])
        save()
    return sim, sleeper, state


def sand_after_traffic(cfg: BedConfig, cache_dir, load_time_s, load_N, cycles: int, *,
                       progress: bool = False):
    """A sandy bed that has carried traffic, in the order a track meets it:
    the clean bed (``cfg`` without sand) carries the ``cycles`` passes, then
    the sand blows into its cribs (:func:`bed.fill_sand`).  A deposited
    bed's first loads settle the sleeper for good (tens of millimetres in
    a loose part); poured before them, the crib's sand is left above the
    sinking sleeper and spills onto its top, and the grains under it are
    those that happened to reach it through the loose voids.  Cached beside
    the clean preloaded bed (which a clean validation of the same passage
    shares); a fill that stopped above the guard settles on.  Returns
    ``(sim, sleeper, state)``."""
    from dem_core.checkpoint import load_checkpoint, restore_checkpoint
    from loadshare.dem.bed import bed_state, fill_sand, set_sand_laws, settle_on

    clean = dataclasses.replace(cfg, sand_content=0.0)
    sim, sleeper, state = preloaded_bed(clean, cache_dir, load_time_s, load_N, cycles, progress=progress)
    path = _traffic_path(cfg, cache_dir, load_time_s, load_N, cycles, "traffic-sand")
    if path is not None and path.is_file():
        restore_checkpoint(sim, path)
        state = dict(load_checkpoint(path)[1]["extra"]["state"], cached=True)
        if progress:
            print(f"  sand after the traffic: reusing {path.name} ({state['sand']} grains)", flush=True)
    else:
        mats = {m.name: m for m in sim.materials}
        set_sand_laws(sim, mats, cfg)
        dt = bed_dt(sim, state)
        ratio = fill_sand(sim, cfg, mats, dt, progress)
        state = dict(state, **{k: v for k, v in bed_state(sim, cfg).items() if k != "unbalanced_ratio"},
                     unbalanced_ratio=float(ratio), dt_s=min(dt, 0.3 * sim.critical_timestep()),
                     sand_after_traffic=True, cached=False)
        _save_state(sim, path, state)
    if not state["unbalanced_ratio"] <= cfg.max_ratio:
        state = settle_on(sim, cfg, state, progress=progress)
        _save_state(sim, path, state)
    return sim, sleeper, state


def with_subgrade(ds: xr.Dataset, k_s: float, c_s: float = 0.0) -> xr.Dataset:
    """Add the subgrade's settlement to a load run (see the module doc).

    ``k_s`` (N/m^3; ``inf``: rigid), ``c_s`` (N s/m^3).  The bed rides on
    the base, so the base moves with the bed's mass ``M_bed`` on it (the
    run's ``bed_mass_kg``; 0 in runs made before it was recorded)::

        M_bed d^2u_b/dt^2 + c_s A_b du_b/dt + k_s A_b u_b = R_b(t) - R_b(0)

    Without that mass a compliant base would follow every rattle of the
    stones' force on it at once, which no ground does.  Adds
    ``subgrade_displacement_m``, ``sleeper_displacement_m`` and
    ``ballast_acceleration_m_s2`` (what the field measures).
    """
    t = ds["time"].values
    area = float(ds.attrs["base_area_m2"])
    mass = float(ds.attrs.get("bed_mass_kg", 0.0))
    r = ds["base_force_N"].values
    if not math.isfinite(k_s):
        u = np.zeros_like(r)
    elif c_s > 0 or mass > 0:
        from scipy.signal import lsim

        den = [mass, c_s * area, k_s * area] if mass > 0 else [c_s * area, k_s * area]
        # lsim wants equal steps; the run's first sample may stand apart
        tu = np.linspace(t[0], t[-1], len(t))
        _, uu, _ = lsim(([1.0], den), np.interp(tu, t, r), tu - tu[0])
        u = np.interp(t, tu, np.atleast_1d(uu))
    else:
        u = r / (k_s * area)
    out = ds.copy()
    out["subgrade_displacement_m"] = ("time", u, {"units": "m", "long_name": "subgrade settlement"})
    out["sleeper_displacement_m"] = ("time", ds["sleeper_displacement_dem_m"].values + u,
                                     {"units": "m", "long_name": "sleeper displacement, downward"})
    a_b = np.gradient(np.gradient(u, t), t) if len(t) > 2 else np.zeros_like(u)
    lp = ds["ballast_acceleration_dem_m_s2"].attrs.get("lowpass_hz", np.nan)
    a_b = lowpass(t, a_b, None if not np.isfinite(lp) else float(lp))
    out["ballast_acceleration_m_s2"] = ("time", ds["ballast_acceleration_dem_m_s2"].values - a_b, {
        "units": "m s-2", "long_name": "ballast acceleration at the depth, upward", "lowpass_hz": lp})
    out.attrs.update({"subgrade_k_N_m3": float(k_s), "subgrade_c_Ns_m3": float(c_s)})
    return out
