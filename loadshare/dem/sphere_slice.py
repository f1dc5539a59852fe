"""A sphere slice of the ballast bed under a sleeper, driven by a measured rail-seat load.

The paper's Section 4.2.2 validates a PFC3D ballast bed by applying the
field's sleeper (rail-seat) pressure history and comparing the computed
sleeper displacement and ballast acceleration with the measured ones
(test 0.73-0.79 g, simulation 0.69-0.76 g, differences 2.7-8.0 %, mean
4.65 %).  This module runs the same experiment on a slice of the bed small
enough for two CPU cores, with :mod:`dem_core`.

Model
-----
* A box of plane walls (bottom and four sides, frictional, the ballast law)
  ``box_x_m x box_y_m`` in plan, filled to ``bed_depth_m`` (paper: 350 mm)
  with ballast spheres of mean diameter ``grain_diameter_m`` (radii uniform
  in ``r (1 +- grain_size_spread)``).  Rolling resistance
  (``mu_r``, elastic-plastic rolling spring, ``|M_r| <= mu_r R_eff F_n``)
  stands in for the interlocking of angular stones that the paper models
  with 34-ball clumps.
* Contact law, Table 4 (ballast): density 2600 kg/m^3,
  ``k_n = k_s = 5e7 N/m``, ``mu = 0.55``; linear spring-dashpot-slider,
  Eqs. 8-12, with critical damping ratios ``beta_n = beta_s``.
* Time step ``dt = 0.3 dt_crit`` (the paper's 30 % reduction) unless given.
* Settling: lattice fill with small random offsets, PFC local damping
  ``alpha = 0.7`` until the unbalanced-force ratio is below
  ``settle_ratio`` (the paper's 1e-4 criterion, relaxed by default to 1e-3
  for speed), then the sleeper is lowered onto the bed and settled again
  under its own weight plus the first sample of the load history (so the
  load phase starts from equilibrium, without a step).  A freshly poured
  bed compacts plastically on its first loading far more than a
  trafficked one, so ``precondition_cycles`` load cycles
  ``P = P_0 + (P_max - P_0) sin^2(pi t / T)`` (``T`` =
  ``precondition_period_s``) are applied and the bed re-settled before the
  measured history; their settlement is reported, not included in the
  output displacement.
* Sleeper: a rigid :class:`dem_core.BoxSleeper` covering the box (minus a
  clearance smaller than any grain radius), mass ``sleeper_mass_kg`` (the
  slice's share of a sleeper), guided vertically and driven by the force
  ``F(t) = -load_fraction * P(t)`` (N, downward), ``P`` the rail-seat load,
  so ``M dv/dt = F(t) + F_contacts - M g``; negative (tensile) readings
  of ``P`` are taken as zero (``clip_tension``): the slice is not held
  down by a rail, and a pull larger than its weight would lift it off.
* ``load_fraction``: the slice carries the share of the rail-seat load
  that falls on its footprint, ``A_slice / A_half_sleeper``, with the half
  sleeper's bearing area ``half_sleeper_bearing_area_m2`` (type II
  concrete sleeper, 2.5 m x 0.27 m / 2 = 0.34 m^2): uniform pressure
  under the half sleeper.
* Outputs (SI; displacement positive *downward* as in the field format):
  ``sleeper_displacement_m`` = -(z_sleeper - z_settled);
  ``ballast_acceleration_m_s2``: vertical acceleration of the grains whose
  centres lie within ``accelerometer_band_m`` of ``accelerometer_depth_m``
  below the sleeper bottom, mass weighted (the acceleration of the layer's
  centre of mass), taken as the difference of the layer's mean velocity
  over each sampling interval (a boxcar average, which does not alias the
  kHz contact rattle), then low-passed at ``accel_lowpass_hz``;
  energy components of the particles (Eq. 16,
  ``W = dE_k + dE_g + dE_s + E_d + E_f``) and their closure residual.

What is scaled, and why
-----------------------
* *Geometry*: one rail-seat region (default 0.3 m x 0.3 m) instead of the
  paper's half-track model; the load is scaled by ``load_fraction``.
* *Grains*: spheres with rolling resistance instead of 34-ball clumps
  (about 30x fewer contact spheres); no sand.
* *Time*: the load history is cut to ``max_duration_s`` (default 1 s, the
  first wheels of a passage) because the time step is ~1e-5 s; time itself
  is not scaled and masses are physical, so accelerations are not distorted.
Nothing else is scaled.

Public API
----------
``BallastBedConfig`` (dataclass), ``simulate_ballast_bed(load_time_s, load_N,
config) -> xarray.Dataset``, ``compare(measured, simulated) -> dict``,
``passage_histories(tree, sleeper, passage) -> dict`` (campaign side).
"""
from __future__ import annotations

import dataclasses
import json
import math
import time as _time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import xarray as xr

from loadshare.dem.load_history import check_history
from loadshare.dem.validation import lowpass
from loadshare.errors import InputError


@dataclass
class BallastBedConfig:
    """Parameters of the ballast-bed slice (SI units; see module doc)."""

    box_x_m: float = 0.30                 # plan size along the sleeper (m)
    box_y_m: float = 0.30                 # plan size along the track (m)
    bed_depth_m: float = 0.35             # settled ballast depth (m), paper 350 mm
    grain_diameter_m: float = 0.045       # mean ballast grain diameter (m)
    grain_size_spread: float = 0.15       # radii uniform in r (1 +- spread)
    density_kg_m3: float = 2600.0         # Table 4
    kn_N_m: float = 5.0e7                 # Table 4
    ks_N_m: float = 5.0e7                 # Table 4
    mu: float = 0.55                      # Table 4
    mu_rolling: float = 0.4               # stands in for grain angularity
    beta_n: float = 0.2                   # normal critical damping ratio (Eq. 11)
    beta_s: float = 0.2                   # shear critical damping ratio (Eq. 12)
    porosity: float = 0.42                # used to size the fill
    sleeper_mass_kg: float = 30.0         # slice's share of a ~250 kg sleeper
    sleeper_thickness_m: float = 0.20     # geometry only
    sleeper_clearance_m: float = 0.005    # gap to the side walls (< grain radius)
    half_sleeper_bearing_area_m2: float = 0.34
    load_fraction: float | None = None    # default: slice area / half-sleeper area
    accelerometer_depth_m: float = 0.15   # below the sleeper bottom
    accelerometer_band_m: float | None = None  # default: one grain diameter
    sample_rate_hz: float = 5000.0        # output sampling
    accel_lowpass_hz: float | None = 200.0
    max_duration_s: float = 1.0           # load history cut to this length
    dt_s: float | None = None             # default 0.3 x critical
    settle_ratio: float = 1e-3            # unbalanced-force ratio to stop settling
    settle_max_s: float = 3.0             # simulated seconds of settling at most
    settle_damping: float = 0.7           # PFC local damping while settling
    dynamic_damping: float = 0.0          # local damping under the load
    clip_tension: bool = True             # negative rail-seat loads taken as 0
    precondition_cycles: int = 3          # sin^2 load cycles to the peak before the history
    precondition_period_s: float = 0.1    # duration of one preconditioning cycle (s)
    seed: int = 1
    threads: int | None = None            # numba threads (default: 1 below 4000 grains)
    vtk_dir: str | None = None            # write a VTK series here
    vtk_rate_hz: float = 100.0            # VTK frames per simulated second
    progress: bool = False

    def validate(self) -> None:
        pos = ["box_x_m", "box_y_m", "bed_depth_m", "grain_diameter_m", "density_kg_m3",
               "kn_N_m", "ks_N_m", "sleeper_mass_kg", "sleeper_thickness_m",
               "half_sleeper_bearing_area_m2", "sample_rate_hz", "max_duration_s",
               "settle_max_s", "vtk_rate_hz", "porosity"]
        for name in pos:
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise InputError(f"must be a positive number, got {v!r}", key=name)
        for name in ("mu", "mu_rolling", "grain_size_spread", "accelerometer_depth_m",
                     "sleeper_clearance_m", "dynamic_damping"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise InputError(f"must be >= 0, got {v!r}", key=name)
        if self.grain_size_spread >= 0.5:
            raise InputError("must be < 0.5", key="grain_size_spread")
        if not self.porosity < 1:
            raise InputError("must be < 1", key="porosity")
        if not (isinstance(self.precondition_cycles, int) and self.precondition_cycles >= 0):
            raise InputError("must be a whole number >= 0", key="precondition_cycles")
        if not self.precondition_period_s > 0:
            raise InputError("must be positive", key="precondition_period_s")
        for name in ("beta_n", "beta_s", "settle_damping", "dynamic_damping"):
            v = getattr(self, name)
            if not 0 <= v < 1:
                raise InputError(f"must be in [0, 1), got {v!r}", key=name)
        rmin = 0.5 * self.grain_diameter_m * (1 - self.grain_size_spread)
        if self.sleeper_clearance_m >= rmin:
            raise InputError(f"must be smaller than the smallest grain radius ({rmin:g} m)",
                             key="sleeper_clearance_m")
        if min(self.box_x_m, self.box_y_m) < 2.2 * self.grain_diameter_m:
            raise InputError("box must be at least ~2 grains wide", key="box_x_m")
        if self.accelerometer_depth_m >= self.bed_depth_m:
            raise InputError(f"accelerometer depth {self.accelerometer_depth_m} m is not inside "
                             f"the {self.bed_depth_m} m bed", key="accelerometer_depth_m")
        if self.load_fraction is not None and not (0 < self.load_fraction <= 10):
            raise InputError("must be in (0, 10]", key="load_fraction")

    @property
    def sleeper_half_extents(self) -> np.ndarray:
        return np.array([0.5 * self.box_x_m - self.sleeper_clearance_m,
                         0.5 * self.box_y_m - self.sleeper_clearance_m,
                         0.5 * self.sleeper_thickness_m])

    @property
    def effective_load_fraction(self) -> float:
        if self.load_fraction is not None:
            return float(self.load_fraction)
        h = self.sleeper_half_extents
        return float(4 * h[0] * h[1] / self.half_sleeper_bearing_area_m2)



def _fill(cfg: BallastBedConfig, rng):
    """Lattice fill sized to give ``bed_depth_m`` after settling."""
    rmean = 0.5 * cfg.grain_diameter_m
    rmax = rmean * (1 + cfg.grain_size_spread)
    s = 2.1 * rmax
    nx = max(1, int((cfg.box_x_m - 0.2 * rmax) // s))
    ny = max(1, int((cfg.box_y_m - 0.2 * rmax) // s))
    v_mean = 4.0 / 3.0 * math.pi * rmean ** 3 * (1 + cfg.grain_size_spread ** 2)
    n = int(round(cfg.box_x_m * cfg.box_y_m * cfg.bed_depth_m * (1 - cfg.porosity) / v_mean))
    n = max(n, nx * ny)
    nz = int(math.ceil(n / (nx * ny)))
    k = np.arange(n)
    ix, iy, iz = k % nx, (k // nx) % ny, k // (nx * ny)
    gx = (cfg.box_x_m - nx * s) / 2
    gy = (cfg.box_y_m - ny * s) / 2
    # odd layers shifted by a quarter spacing and all grains jittered, so
    # that the fill does not settle as stable vertical columns
    shift = 0.25 * s * (iz % 2)
    pos = np.stack([gx + (ix + 0.5) * s + shift, gy + (iy + 0.5) * s + shift,
                    (iz + 0.5) * s], axis=1)
    pos[:, :2] += rng.uniform(-0.2 * s, 0.2 * s, (n, 2))
    pos[:, 0] = np.clip(pos[:, 0], 1.05 * rmax, cfg.box_x_m - 1.05 * rmax)
    pos[:, 1] = np.clip(pos[:, 1], 1.05 * rmax, cfg.box_y_m - 1.05 * rmax)
    radii = rmean * (1 + cfg.grain_size_spread * rng.uniform(-1, 1, n))
    return pos, radii, (nz + 1) * s



def simulate_ballast_bed(load_time_s, load_N, config: BallastBedConfig | None = None, *,
                         snapshots=None) -> xr.Dataset:
    """Settle a ballast bed, drive its sleeper by a rail-seat load history.

    Parameters
    ----------
    load_time_s : (n,) array
        Times of the load samples (s), strictly increasing; the run starts
        at the first one (output ``time`` is measured from it).
    load_N : (n,) array
        Rail-seat load (N, positive = compressive, pushing the sleeper
        down); the slice receives ``config.effective_load_fraction`` of it.
    config : BallastBedConfig, optional
    snapshots : object with ``start(sim)`` and ``finish(sim)``, optional
        Called at the load start and at the end of the load phase (e.g. a
        :class:`dem_core.output.ContactSnapshots`).

    Returns
    -------
    xarray.Dataset with dimension ``time`` (s since the first load sample):
    ``rail_seat_load_N``, ``sleeper_force_N`` (applied, downward positive),
    ``sleeper_displacement_m`` (downward positive, from the settled
    position), ``sleeper_velocity_m_s`` (downward positive),
    ``sleeper_reaction_N`` (ballast on sleeper, upward positive),
    ``ballast_acceleration_m_s2`` (upward positive, low-passed) and
    ``ballast_acceleration_raw_m_s2``, and the energy changes since the
    load start ``energy_<component>_J`` (boundary_work, kinetic,
    gravitational, strain, dashpot, friction, rolling, local_damping,
    residual).  Attributes: the configuration (JSON), particle count,
    ``dt_s``, ``load_fraction``, ``energy_closure`` (|residual| / max(|W|,
    |dE_g|) at the end), settling statistics.
    """
    import dem_core as dc
    from dem_core.energy import EnergyTracker
    from dem_core.vtk import SimulationVTKWriter

    cfg = config or BallastBedConfig()
    cfg.validate()
    t_in, f_in = check_history(load_time_s, load_N)
    keep = t_in <= t_in[0] + cfg.max_duration_s
    t_load = t_in[keep] - t_in[0]
    p_load = f_in[keep]
    if cfg.clip_tension:
        # a rail seat only pushes: negative readings (offsets, rail uplift
        # between bogies) would pull a free slice off the bed
        p_load = np.maximum(p_load, 0.0)
    if t_load.size < 2:
        raise InputError("load history is shorter than two samples after the cut",
                         key="max_duration_s")
    duration = float(t_load[-1])
    import numba

    rng = np.random.default_rng(cfg.seed)
    pos, radii, fill_h = _fill(cfg, rng)
    threads_before = numba.get_num_threads()
    # small beds lose more to thread synchronisation (several parallel
    # regions per step) than they gain
    numba.set_num_threads(int(cfg.threads) if cfg.threads else
                          (1 if len(radii) < 4000 else threads_before))
    try:
        return _simulate(cfg, t_load, p_load, duration, pos, radii, fill_h, snapshots)
    finally:
        numba.set_num_threads(threads_before)


def _simulate(cfg, t_load, p_load, duration, pos, radii, fill_h, snapshots=None):
    import dem_core as dc
    from dem_core.energy import EnergyTracker
    from dem_core.vtk import SimulationVTKWriter

    wall0 = _time.perf_counter()
    top = fill_h + cfg.sleeper_thickness_m + 4 * cfg.grain_diameter_m
    sim = dc.Simulation((0.0, 0.0, 0.0), (cfg.box_x_m, cfg.box_y_m, top),
                        gravity=(0.0, 0.0, -9.81), seed=cfg.seed,
                        local_damping=cfg.settle_damping)
    ballast = sim.add_material("ballast", cfg.density_kg_m3)
    sim.set_contact(ballast, ballast, dc.ContactLaw(
        kn=cfg.kn_N_m, ks=cfg.ks_N_m, mu=cfg.mu, beta_n=cfg.beta_n, beta_s=cfg.beta_s,
        mu_r=cfg.mu_rolling))
    sim.add_spheres(pos, radii, material=ballast)
    for point, normal in (((0, 0, 0), (0, 0, 1)), ((0, 0, 0), (1, 0, 0)),
                          ((cfg.box_x_m, 0, 0), (-1, 0, 0)), ((0, 0, 0), (0, 1, 0)),
                          ((0, cfg.box_y_m, 0), (0, -1, 0))):
        sim.add_wall(dc.PlaneWall(point, normal, material=ballast))
    dt = 0.3 * sim.critical_timestep() if cfg.dt_s is None else float(cfg.dt_s)
    max_steps = int(cfg.settle_max_s / dt)
    ratio1 = sim.run_to_equilibrium(ratio=cfg.settle_ratio, max_steps=max_steps // 2,
                                    check_every=500, dt=dt, progress=cfg.progress)

    # the sleeper, just above the settled bed, loaded from t0 on
    x = sim.positions
    bed_top = float(np.max(x[:, 2] + sim.radii))
    half = cfg.sleeper_half_extents
    frac = cfg.effective_load_fraction
    clock = {"t0": math.inf, "c0": math.inf}
    p_first = float(p_load[0])
    p_peak = float(np.max(p_load))
    period = cfg.precondition_period_s

    def force(t):
        t = np.asarray(t, dtype=float)
        rel = t - clock["t0"]
        val = -frac * np.interp(rel, t_load, p_load, left=0.0, right=float(p_load[-1]))
        # before the load phase the sleeper carries the first load sample
        # (so the history starts from equilibrium, not a jump), plus the
        # preconditioning cycles when they run
        c = t - clock["c0"]
        cyc = np.where((c >= 0) & (c < cfg.precondition_cycles * period),
                       np.sin(np.pi * np.clip(c, 0, None) / period) ** 2, 0.0)
        pre = -frac * (p_first + (p_peak - p_first) * cyc)
        return np.where(rel >= 0.0, val, pre)

    sleeper = dc.BoxSleeper((0.5 * cfg.box_x_m, 0.5 * cfg.box_y_m, bed_top + 1e-4 + half[2]),
                            half, ballast, mass=cfg.sleeper_mass_kg, force=force,
                            include_weight=True)
    sim.add_sleeper(sleeper)
    # the unbalanced-force ratio covers the grains only: also wait until the
    # sleeper rests on the bed (carries its weight and the preload, ~still)
    support = cfg.sleeper_mass_kg * 9.81 + frac * p_first

    def settle_sleeper(limit):
        done = 0
        while True:
            sim.run(steps=500, dt=dt)
            done += 500
            ratio = sim.unbalanced_force_ratio()
            rests = (abs(float(sleeper.velocity_now[2])) < 1e-4
                     and abs(float(sleeper.contact_force[2]) - support) < 0.05 * support)
            if (ratio <= cfg.settle_ratio and rests) or done >= limit:
                return ratio

    ratio2 = settle_sleeper(max_steps // 2)
    z_poured = float(sleeper.position[2])
    if cfg.precondition_cycles > 0:
        # a trafficked bed: a few load cycles to the history's peak take out
        # the first-loading compaction of the freshly poured grains
        clock["c0"] = float(sim.time)
        sim.run(steps=int(math.ceil(cfg.precondition_cycles * period / dt)), dt=dt)
        ratio2 = settle_sleeper(max_steps // 2)
    precondition_settlement = z_poured - float(sleeper.position[2])
    settle_s = float(sim.time)
    settle_wall = _time.perf_counter() - wall0

    # the load phase
    sim.local_damping = float(cfg.dynamic_damping)
    vel = sim.velocities
    vel[:] = 0.0
    sim.angular_velocities[:] = 0.0
    sim.energy.reset()
    clock["t0"] = float(sim.time)
    z0 = float(sleeper.position[2])
    bottom = z0 - half[2]
    band = cfg.accelerometer_band_m or cfg.grain_diameter_m
    zc = bottom - cfg.accelerometer_depth_m
    zs = sim.positions[:, 2]
    sel = np.nonzero(np.abs(zs - zc) <= 0.5 * band)[0]
    if sel.size == 0:
        sel = np.argsort(np.abs(zs - zc))[:max(1, int(0.5 * len(zs) ** (2 / 3)))]
    msel = sim.masses[sel]
    mtot = float(np.sum(msel))

    every = max(1, int(round(1.0 / (cfg.sample_rate_hz * dt))))
    nsteps = int(math.ceil(duration / dt))
    keys = EnergyTracker.KEYS
    rec = {k: [] for k in ("t", "disp", "vel", "react", "vz", "step")}
    erec = {k: [] for k in tuple(keys) + ("residual",)}

    def sample(s):
        rec["step"].append(int(s.step_count))
        rec["t"].append(float(s.time) - clock["t0"])
        rec["disp"].append(-(float(sleeper.position[2]) - z0))
        rec["vel"].append(-float(sleeper.velocity_now[2]))
        rec["react"].append(float(sleeper.contact_force[2]))
        rec["vz"].append(float(np.sum(msel * s.velocities[sel, 2])) / mtot)
        comp = s.energy.components()
        for k in erec:
            erec[k].append(float(comp[k]))

    sample(sim)
    sim.add_fix(sample, every=every)
    writer = None
    if cfg.vtk_dir:
        writer = SimulationVTKWriter(cfg.vtk_dir, "ballast_bed")
        writer.write(sim)
        sim.add_fix(writer, every=max(1, int(round(1.0 / (cfg.vtk_rate_hz * dt)))))
    if snapshots is not None:
        snapshots.start(sim)
    t_run = _time.perf_counter()
    sim.run(steps=nsteps, dt=dt, progress=cfg.progress)
    if snapshots is not None:
        snapshots.finish(sim)
    run_wall = _time.perf_counter() - t_run
    if rec["step"][-1] != sim.step_count:
        sample(sim)

    t = np.asarray(rec["t"])
    vz = np.asarray(rec["vz"])
    acc_raw = np.zeros_like(vz)
    if len(t) > 1:
        # boxcar-averaged acceleration over each sampling interval, centred
        a_mid = np.diff(vz) / np.diff(t)
        acc_raw[1:] = a_mid
        acc_raw[0] = a_mid[0]
    acc = lowpass(t, acc_raw, cfg.accel_lowpass_hz)
    p_out = np.interp(t, t_load, p_load)
    comp_end = sim.energy.components()
    scale = max(abs(comp_end["boundary_work"]), abs(comp_end["gravitational"]))
    closure = abs(comp_end["residual"]) / scale if scale > 0 else 0.0

    ds = xr.Dataset(coords={"time": ("time", t, {"units": "s", "long_name":
                                                 "time since the first load sample"})})
    ds["rail_seat_load_N"] = ("time", p_out, {"units": "N", "long_name": "rail-seat load (input)"})
    ds["sleeper_force_N"] = ("time", frac * p_out,
                             {"units": "N", "long_name": "load applied to the slice, downward"})
    ds["sleeper_displacement_m"] = ("time", np.asarray(rec["disp"]),
                                    {"units": "m", "long_name": "sleeper displacement, positive downward"})
    ds["sleeper_velocity_m_s"] = ("time", np.asarray(rec["vel"]),
                                  {"units": "m s-1", "long_name": "sleeper velocity, positive downward"})
    ds["sleeper_reaction_N"] = ("time", np.asarray(rec["react"]),
                                {"units": "N", "long_name": "ballast force on the sleeper, upward"})
    ds["ballast_acceleration_m_s2"] = ("time", acc, {
        "units": "m s-2", "long_name": "vertical ballast acceleration at the accelerometer depth",
        "lowpass_hz": np.nan if cfg.accel_lowpass_hz is None else float(cfg.accel_lowpass_hz)})
    ds["ballast_acceleration_raw_m_s2"] = ("time", acc_raw, {
        "units": "m s-2", "long_name": "vertical ballast acceleration, sampling-interval mean"})
    for k, vals in erec.items():
        ds[f"energy_{k}_J"] = ("time", np.asarray(vals), {
            "units": "J", "long_name": f"change of {k.replace('_', ' ')} since the load start"
            if k != "residual" else "energy balance residual W - (dEk + dEg + dEs + Ed + Ef)"})
    ds.attrs.update({
        "title": "DEM ballast bed under a sleeper slice, driven by a rail-seat load",
        "source": "loadshare.dem.sphere_slice with dem_core",
        "config_json": json.dumps(dataclasses.asdict(cfg)),
        "n_particles": int(sim.n_spheres),
        "n_accelerometer_particles": int(sel.size),
        "accelerometer_z_m": zc,
        "dt_s": dt,
        "load_fraction": frac,
        "settle_time_s": settle_s,
        "settle_unbalanced_ratio": float(ratio2),
        "precondition_cycles": int(cfg.precondition_cycles),
        "precondition_settlement_m": float(precondition_settlement),
        "settle_unbalanced_ratio_before_sleeper": float(ratio1),
        "energy_closure": float(closure),
        "wall_time_settle_s": settle_wall,
        "wall_time_load_s": run_wall,
        "sphere_steps_per_s": sim.n_spheres * nsteps / run_wall if run_wall > 0 else np.nan,
    })
    if writer is not None:
        ds.attrs["vtk_series"] = str(Path(cfg.vtk_dir) / "ballast_bed_particles.pvd")
    return ds
