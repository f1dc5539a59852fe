"""Angle of repose of sand: the funnel pour of the paper's Section 4.2.1.

The laboratory test (Table 3): sand of 0.2-0.8 mm runs out of a funnel whose
outlet is ``H`` above a disc of diameter ``D = 80 mm`` (``H3 = 35 mm`` is the
one the paper calibrates on) and piles up on the disc until the surplus
runs off its edge.  The heap height ``h`` gives the angle, Eq. 4,

    theta = (1/5) sum_i arctan(2 h_i / D)                           (Eq. 4)

(five repeats; the laboratory value is 33.0 deg).  The simulation enlarges
the grains 5x (1-4 mm diameter, uniform in diameter by number, mean
2.5 mm) and uses Table 4's sand: density 2650 kg/m^3 and the linear
spring-dashpot-slider contact of Eqs. 5-12 with the stiffness of Eqs. 13-14,

    k_n = pi r^2 E_c / (R_A + R_B),  k_s = k_n / k*                  (Eqs. 13-14)

evaluated, as the paper does, with ``r = R_A = R_B = 1.25 mm`` (half the
mean enlarged size), ``E_c = 1e8 Pa`` and ``k* = 4/3``: ``k_n = 1.96e5 N/m``,
``k_s = 1.47e5 N/m`` for every pair (Table 4 rounds them to 2.0e5/1.5e5).
The funnel has friction 0.1 with the sand (paper).  The disc takes the
sand's own friction by default (``disc_mu``): on a smooth base the first
layer slides off and no heap stands, where the laboratory disc holds its
bottom layer of grains.  The paper's
funnel stiffness of 1e8 N/m would shorten the stable time step ~20x
(``dt ~ sqrt(m/k)``) while changing overlaps that are already ~1e-7 m, so
the boundaries take the sand's stiffness by default (an option).

The angle is measured twice on the settled heap:

* ``angle_eq4_deg``: Eq. 4 with ``h`` the heap's apex height above the disc
  (the top of the highest grain within ``apex_radius`` of the axis);
* ``angle_slope_deg``: the free-surface slope, a straight line fitted
  (least squares) to the outer envelope of the heap - the highest grain top
  in rings of width ``d_max`` - over ``slope_range`` of the disc radius, so
  that neither the rounded apex nor the toe at the rim bias it.

Smooth spheres roll: without rolling resistance they cannot stand at the
angle of angular sand (a peer run in LIGGGHTS 3.8, 3500 spheres of 1-4 mm,
mu = 0.65: about 9 deg; with elastic-plastic rolling resistance mu_r = 0.1:
23 deg, mu_r = 0.2: 31 deg).  :func:`calibrate` therefore sweeps ``mu`` at
``mu_r = 0`` first and, when that misses the laboratory angle, ``mu_r`` at
the best ``mu``, interpolating both to 33.0 deg; the rolling resistance is
dem_core's elastic-plastic spring, ``k_r = k_s R_eff^2``, ``|M_r| <= mu_r
R_eff F_n``.

Units: SI (m, s, kg, N, Pa); angles in degrees where the name says ``_deg``.
"""
from __future__ import annotations

import dataclasses
import math
import time as _time
from dataclasses import dataclass
from typing import Callable

import numpy as np

#: the laboratory angle of repose the paper calibrates on (Table 3, H3 = 35 mm), deg
LAB_ANGLE_DEG = 33.0
#: the paper's friction sweep (Section 4.2.1)
PAPER_FRICTIONS = (0.40, 0.45, 0.50, 0.55, 0.60, 0.65, 0.70)
#: rolling friction coefficients tried when sliding friction alone misses the angle
#: (with dem_core's rolling spring 33 deg lies near mu_r = 0.13 at mu = 0.65)
DEFAULT_ROLLING = (0.1, 0.15, 0.2)
#: sphere-steps per second per thread of a pour on the development machine
#: (a busy 2-core host); only used to announce the expected run time
REFERENCE_SPHERE_STEPS_PER_S = 2.0e6


@dataclass(frozen=True)
class PourConfig:
    """One funnel pour (all lengths in m, SI throughout).

    The funnel is a cone frustum on the disc's axis, outlet of diameter
    ``outlet_diameter_m`` at ``drop_height_m`` above the disc, opening to
    ``funnel_top_diameter_m`` over ``funnel_height_m``.  Grains enter it in
    layers at its top, at most ``pour_rate_kg_s``, moving down at
    ``insert_speed_m_s``; a slot still occupied by an earlier grain is skipped
    (the funnel is backing up).  After the last grain the heap settles for
    at least ``settle_s`` and until 99 % of its grains are slower than
    ``rest_speed_m_s`` (at most ``settle_max_s``; a lone rattler does not
    hold it up).  Grains that run off the
    disc fall onto a catch floor ``catch_depth_m`` below it.
    """

    n_particles: int = 3000
    d_min_m: float = 1.0e-3
    d_max_m: float = 4.0e-3
    density_kg_m3: float = 2650.0
    disc_diameter_m: float = 0.080
    drop_height_m: float = 0.035
    outlet_diameter_m: float = 0.020
    funnel_top_diameter_m: float = 0.060
    funnel_height_m: float = 0.040
    mu: float = 0.65
    mu_r: float = 0.0
    modulus_pa: float = 1.0e8
    stiffness_ratio: float = 4.0 / 3.0
    eq13_radius_m: float = 1.25e-3
    beta_n: float = 0.2
    beta_s: float = 0.05
    wall_mu: float = 0.1
    disc_mu: float | None = None
    wall_kn_n_m: float | None = None
    pour_rate_kg_s: float = 0.15
    insert_speed_m_s: float = 0.5
    settle_s: float = 0.15
    settle_max_s: float = 0.4
    rest_speed_m_s: float = 0.01
    catch_depth_m: float = 0.015
    safety: float = 0.3
    apex_radius_m: float | None = None
    slope_range: tuple = (0.2, 0.85)
    seed: int = 1
    threads: int | None = None

    def __post_init__(self):
        from loadshare.errors import InputError

        checks = [
            (self.n_particles >= 10, "n_particles", "must be at least 10"),
            (0 < self.d_min_m <= self.d_max_m, "d_min_m", "need 0 < d_min <= d_max"),
            (self.mu >= 0, "mu", "must be >= 0"),
            (self.mu_r >= 0, "mu_r", "must be >= 0"),
            (self.outlet_diameter_m > 2 * self.d_max_m, "outlet_diameter_m",
             "must exceed two of the largest grains or the funnel jams"),
            (self.funnel_top_diameter_m > self.outlet_diameter_m, "funnel_top_diameter_m",
             "must exceed the outlet"),
            (self.disc_diameter_m > 4 * self.d_max_m, "disc_diameter_m",
             "must hold several of the largest grains"),
            (self.drop_height_m > 0 and self.pour_rate_kg_s > 0, "drop_height_m",
             "drop height and pour rate must be positive"),
            (0 <= self.slope_range[0] < self.slope_range[1] <= 1, "slope_range",
             "must be two fractions of the disc radius, low < high"),
        ]
        for ok, key, what in checks:
            if not ok:
                raise InputError(what, key=key)

    @property
    def disc_radius_m(self) -> float:
        return 0.5 * self.disc_diameter_m


@dataclass
class PourResult:
    """A settled heap: grain centres ``positions`` (n, 3), ``radii`` (n,)
    in m and ``velocities`` (n, 3) in m/s, the disc at z = 0 with its axis along z; the angles (deg), the apex
    height (m), run statistics."""

    config: PourConfig
    positions: np.ndarray
    radii: np.ndarray
    velocities: np.ndarray
    heap_height_m: float
    angle_eq4_deg: float
    angle_slope_deg: float
    n_on_disc: int
    reached_outlet: bool
    simulated_s: float
    steps: int
    wall_s: float
    max_speed_m_s: float


# --------------------------------------------------------------- contact law
def sand_stiffness(cfg: PourConfig) -> tuple[float, float]:
    """(k_n, k_s) in N/m of Eqs. 13-14 at ``r = R_A = R_B = eq13_radius_m``."""
    from dem_core import stiffness_from_modulus

    r = cfg.eq13_radius_m
    return stiffness_from_modulus(cfg.modulus_pa, r, r, cfg.stiffness_ratio)


# ------------------------------------------------------------------ angles
def angle_eq4_deg(heights_m, disc_diameter_m: float) -> float:
    """Eq. 4: the mean of ``arctan(2 h_i / D)`` over the repeats (deg)."""
    h = np.atleast_1d(np.asarray(heights_m, dtype=float))
    return float(np.degrees(np.mean(np.arctan(2.0 * h / disc_diameter_m))))


def heap_grains(positions, radii, disc_radius_m: float) -> np.ndarray:
    """Mask of the grains that rest on the disc (centre above its plane z = 0,
    within its rim)."""
    x = np.asarray(positions, dtype=float)
    rho = np.hypot(x[:, 0], x[:, 1])
    return (x[:, 2] > 0.0) & (rho <= disc_radius_m + np.asarray(radii))


def heap_height(positions, radii, disc_radius_m: float, apex_radius_m: float) -> float:
    """Apex height above the disc (m): the highest grain top ``z + R`` among
    the heap grains whose centre is within ``apex_radius_m`` of the axis
    (0 when there is none)."""
    x = np.asarray(positions, dtype=float)
    r = np.asarray(radii, dtype=float)
    on = heap_grains(x, r, disc_radius_m) & (np.hypot(x[:, 0], x[:, 1]) <= apex_radius_m)
    return float(np.max(x[on, 2] + r[on])) if np.any(on) else 0.0


def surface_envelope(positions, radii, disc_radius_m: float, ring_m: float):
    """Outer envelope of the heap: (ring centre radius, highest grain top) in
    m for rings of width ``ring_m`` from the axis to the rim (rings without a
    grain are left out)."""
    x = np.asarray(positions, dtype=float)
    r = np.asarray(radii, dtype=float)
    on = heap_grains(x, r, disc_radius_m)
    rho = np.hypot(x[on, 0], x[on, 1])
    top = x[on, 2] + r[on]
    nring = max(1, int(math.ceil(disc_radius_m / ring_m)))
    k = np.minimum((rho / ring_m).astype(int), nring - 1)
    centres, heights = [], []
    for i in range(nring):
        sel = k == i
        if np.any(sel):
            centres.append((i + 0.5) * ring_m)
            heights.append(float(np.max(top[sel])))
    return np.array(centres), np.array(heights)


def slope_angle_deg(positions, radii, disc_radius_m: float, ring_m: float,
                    slope_range=(0.2, 0.85)) -> float:
    """Free-surface angle (deg): ``arctan(-b)`` of the least-squares line
    ``z = a + b rho`` through the envelope (:func:`surface_envelope`) over
    ``slope_range`` (fractions of the disc radius).  NaN with fewer than
    two rings there."""
    rc, zt = surface_envelope(positions, radii, disc_radius_m, ring_m)
    lo, hi = slope_range[0] * disc_radius_m, slope_range[1] * disc_radius_m
    sel = (rc >= lo) & (rc <= hi)
    if sel.sum() < 2:
        return math.nan
    b = np.polyfit(rc[sel], zt[sel], 1)[0]
    return float(np.degrees(np.arctan(max(-b, 0.0))))


def measure_heap(positions, radii, cfg: PourConfig) -> dict:
    """Both angles of a settled heap (deg), the apex height (m), the number
    of grains on the disc and whether the heap reached the funnel outlet.

    Grains still in the funnel (centre above the outlet) are not heap: a
    heap that grows up to the outlet chokes the flow, its angle is then
    only a lower bound (``reached_outlet``)."""
    apex_r = cfg.apex_radius_m if cfg.apex_radius_m is not None else cfg.d_max_m
    keep = np.asarray(positions)[:, 2] < cfg.drop_height_m
    positions, radii = np.asarray(positions)[keep], np.asarray(radii)[keep]
    h = heap_height(positions, radii, cfg.disc_radius_m, apex_r)
    return {
        "heap_height_m": h,
        "angle_eq4_deg": angle_eq4_deg(h, cfg.disc_diameter_m),
        "angle_slope_deg": slope_angle_deg(positions, radii, cfg.disc_radius_m, cfg.d_max_m,
                                           cfg.slope_range),
        "n_on_disc": int(heap_grains(positions, radii, cfg.disc_radius_m).sum()),
        "reached_outlet": bool(h >= cfg.drop_height_m - cfg.d_max_m),
    }


# -------------------------------------------------------------------- pour
def _slots(cfg: PourConfig) -> np.ndarray:
    """(m, 2) hexagonal insertion slots (x, y) inside the funnel's top, one
    grain of the largest size apart."""
    s = 1.1 * cfg.d_max_m
    r0, r1 = 0.5 * cfg.outlet_diameter_m, 0.5 * cfg.funnel_top_diameter_m
    cos_a = cfg.funnel_height_m / math.hypot(cfg.funnel_height_m, r1 - r0)
    # funnel radius at the insertion height, less a grain's clearance measured
    # normal to the sloping wall
    r_in = r0 + (r1 - r0) * (cfg.funnel_height_m - 0.6 * cfg.d_max_m) / cfg.funnel_height_m
    rmax = r_in - 0.6 * cfg.d_max_m / cos_a
    n = int(rmax / s) + 1
    pts = [(s * (i + 0.5 * (j % 2)), s * math.sqrt(3) / 2 * j)
           for i in range(-n - 1, n + 2) for j in range(-n - 1, n + 2)]
    pts = np.array([p for p in pts if math.hypot(*p) <= rmax])
    return pts


def build_pour(cfg: PourConfig):
    """The empty test rig as a :class:`dem_core.Simulation`: disc at z = 0
    (normal +z, radius D/2), funnel cone above it, catch floor and a
    containing cylinder below; sand-sand, sand-funnel and sand-disc contact
    laws.
    Returns ``(sim, sand_material)``."""
    from dem_core import ConeWall, CylinderWall, DiscWall, PlaneWall, Simulation

    R = cfg.disc_radius_m
    top = cfg.drop_height_m + cfg.funnel_height_m
    box = max(2.0 * R, cfg.funnel_top_diameter_m)
    sim = Simulation((-box, -box, -cfg.catch_depth_m - cfg.d_max_m),
                     (box, box, top + 3 * cfg.d_max_m), gravity=(0.0, 0.0, -9.81),
                     seed=cfg.seed, threads=cfg.threads)
    sand = sim.add_material("sand", density=cfg.density_kg_m3)
    steel = sim.add_material("steel", density=7800.0)
    base = sim.add_material("disc", density=7800.0)
    kn, ks = sand_stiffness(cfg)
    sim.set_contact(sand, sand, kn=kn, ks=ks, mu=cfg.mu, beta_n=cfg.beta_n, beta_s=cfg.beta_s,
                    mu_r=cfg.mu_r)
    wkn = kn if cfg.wall_kn_n_m is None else cfg.wall_kn_n_m
    sim.set_contact(sand, steel, kn=wkn, ks=wkn * ks / kn, mu=cfg.wall_mu, beta_n=cfg.beta_n,
                    beta_s=cfg.beta_s, mu_r=cfg.mu_r)
    sim.set_contact(sand, base, kn=wkn, ks=wkn * ks / kn,
                    mu=cfg.mu if cfg.disc_mu is None else cfg.disc_mu, beta_n=cfg.beta_n,
                    beta_s=cfg.beta_s, mu_r=cfg.mu_r)
    sim.add_wall(DiscWall((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), R, base))
    sim.add_wall(ConeWall((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), 0.5 * cfg.outlet_diameter_m,
                          cfg.drop_height_m, 0.5 * cfg.funnel_top_diameter_m, top, steel))
    sim.add_wall(PlaneWall((0.0, 0.0, -cfg.catch_depth_m), (0.0, 0.0, 1.0), base))
    sim.add_wall(CylinderWall((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), box - cfg.d_max_m,
                              -cfg.catch_depth_m - cfg.d_max_m, -cfg.d_max_m, base))
    return sim, sand


def grain_radii(cfg: PourConfig) -> np.ndarray:
    """The grains' radii (m): diameters uniform in [d_min, d_max], seeded."""
    rng = np.random.default_rng(cfg.seed)
    return 0.5 * rng.uniform(cfg.d_min_m, cfg.d_max_m, cfg.n_particles)


def _plan(cfg: PourConfig):
    """Time step (s), layer interval (s) and grains per layer of the pour."""
    # the stable step of the smallest grain on the sand spring (Eq. 13-14 law)
    kn, ks = sand_stiffness(cfg)
    r = 0.5 * cfg.d_min_m
    m = cfg.density_kg_m3 * 4.0 / 3.0 * math.pi * r ** 3
    wk = kn if cfg.wall_kn_n_m is None else max(kn, cfg.wall_kn_n_m)
    dt = cfg.safety * min(math.sqrt(m / wk), math.sqrt(0.4 * m / (ks * wk / kn)))
    nslot = len(_slots(cfg))
    mean_mass = cfg.density_kg_m3 * math.pi / 6.0 * mean_cube_diameter(cfg)
    interval = max(1.1 * cfg.d_max_m / cfg.insert_speed_m_s, nslot * mean_mass / cfg.pour_rate_kg_s)
    return dt, interval, nslot


def mean_cube_diameter(cfg: PourConfig) -> float:
    """Mean of d^3 (m^3) for diameters uniform in [d_min, d_max]:
    ``(b^4 - a^4) / (4 (b - a))``."""
    a, b = cfg.d_min_m, cfg.d_max_m
    return a ** 3 if b == a else (b ** 4 - a ** 4) / (4.0 * (b - a))


def estimate_seconds(cfg: PourConfig, rate=REFERENCE_SPHERE_STEPS_PER_S) -> float:
    """Expected wall time (s) of :func:`run_pour`: sphere-steps of a pour at
    the nominal rate (grains arrive linearly, then all settle for
    ``settle_s``) over ``rate`` sphere-steps/s."""
    dt, interval, nslot = _plan(cfg)
    pour_s = interval * math.ceil(cfg.n_particles / nslot)
    fall_s = math.sqrt(2 * (cfg.drop_height_m + cfg.funnel_height_m) / 9.81)
    sphere_steps = cfg.n_particles * (0.5 * pour_s + fall_s + cfg.settle_s) / dt
    return sphere_steps / rate


def run_pour(cfg: PourConfig, progress: Callable[[str], None] | None = None) -> PourResult:
    """Pour ``cfg.n_particles`` grains through the funnel, let the heap
    settle and measure it (:func:`measure_heap`).  ``progress(text)`` is
    called every few layers."""
    sim, sand = build_pour(cfg)
    radii = grain_radii(cfg)
    rng = np.random.default_rng(cfg.seed + 1)
    dt, interval, nslot = _plan(cfg)
    slots = _slots(cfg)
    z_in = cfg.drop_height_m + cfg.funnel_height_m - 0.6 * cfg.d_max_m
    clear = 1.1 * cfg.d_max_m
    t0 = _time.perf_counter()
    placed = 0
    layer = 0
    while placed < cfg.n_particles:
        pts = np.column_stack([slots, np.full(len(slots), z_in)])
        if sim.n_spheres:
            x = sim.positions
            near = x[x[:, 2] > z_in - clear]
            if len(near):
                d2 = np.sum((pts[:, None, :] - near[None, :, :]) ** 2, axis=2)
                pts = pts[np.all(d2 >= clear ** 2, axis=1)]
        pts = pts[: cfg.n_particles - placed]
        if len(pts):
            # a small lateral jitter so that the layers do not stack in columns
            jit = rng.uniform(-0.04, 0.04, (len(pts), 2)) * cfg.d_max_m
            pts[:, :2] += jit
            sim.add_spheres(pts, radii[placed:placed + len(pts)], material=sand,
                            velocities=(0.0, 0.0, -cfg.insert_speed_m_s))
            placed += len(pts)
        sim.run(time=interval, dt=dt)
        layer += 1
        if progress and layer % 10 == 0:
            progress(f"poured {placed}/{cfg.n_particles} grains, t = {sim.time:.3f} s, "
                     f"{_time.perf_counter() - t0:.0f} s")
    t_end = sim.time
    chunk = 0.02
    vmax = math.inf
    while True:
        sim.run(time=chunk, dt=dt)
        # only the heap must be at rest; what ran off may roll on
        on = heap_grains(sim.positions, sim.radii, cfg.disc_radius_m)
        vmax = float(np.quantile(np.linalg.norm(sim.velocities[on], axis=1), 0.99)) \
            if np.any(on) else 0.0
        settled = sim.time - t_end >= cfg.settle_s and vmax < cfg.rest_speed_m_s
        if settled or sim.time - t_end >= cfg.settle_max_s:
            break
        if progress:
            progress(f"settling, t = {sim.time:.3f} s, 99 % of the heap below {vmax:.3f} m/s, "
                     f"{_time.perf_counter() - t0:.0f} s")
    x = np.array(sim.positions)
    r = np.array(sim.radii)
    m = measure_heap(x, r, cfg)
    return PourResult(config=cfg, positions=x, radii=r, velocities=np.array(sim.velocities),
                      heap_height_m=m["heap_height_m"],
                      angle_eq4_deg=m["angle_eq4_deg"], angle_slope_deg=m["angle_slope_deg"],
                      n_on_disc=m["n_on_disc"], reached_outlet=m["reached_outlet"],
                      simulated_s=sim.time, steps=sim.step_count,
                      wall_s=_time.perf_counter() - t0, max_speed_m_s=vmax)


# -------------------------------------------------------------- calibration
def interpolate_to(xs, ys, target: float) -> float | None:
    """``x`` where the piecewise-linear curve through ``(xs, ys)`` (sorted by
    x) first reaches ``target``; None when it never does."""
    order = np.argsort(xs)
    x = np.asarray(xs, dtype=float)[order]
    y = np.asarray(ys, dtype=float)[order]
    for k in range(len(x) - 1):
        a, b = y[k] - target, y[k + 1] - target
        if a == 0:
            return float(x[k])
        if a * b < 0:
            return float(x[k] + (x[k + 1] - x[k]) * a / (a - b))
    if len(y) and y[-1] == target:
        return float(x[-1])
    return None


def bracketed_root(points, target: float, lower: float = 0.0) -> float | None:
    """``x`` where the straight line through two points of ``points = [(x,
    y), ...]`` reaches ``target``: the nearest to ``target`` on either side
    of it (in ``y``) when there are such (regula falsi, robust to a curve
    that scatter makes locally non-monotone), otherwise the two nearest to
    it (a secant step, limited to twice the span of the tried ``x`` and to
    ``x >= lower``); points at one ``x`` count as their mean.  None with
    fewer than two distinct ``x`` or a flat pair."""
    by_x = {}
    for x, y in points:
        by_x.setdefault(float(x), []).append(float(y))
    # pours at one value (seeds) are one point, their mean
    pts = sorted((x, float(np.mean(ys))) for x, ys in by_x.items())
    if len(pts) < 2:
        return None
    below = [p for p in pts if p[1] < target]
    above = [p for p in pts if p[1] >= target]
    if below and above:
        (x0, y0), (x1, y1) = max(below, key=lambda p: p[1]), min(above, key=lambda p: p[1])
    else:
        near = sorted(pts, key=lambda p: abs(p[1] - target))
        (x0, y0) = near[0]
        (x1, y1) = next(p for p in near[1:] if p[0] != x0)
    if y1 == y0:
        return None
    x = x0 + (x1 - x0) * (target - y0) / (y1 - y0)
    xs = [p[0] for p in pts]
    span = max(xs) - min(xs)
    return float(min(max(x, lower, min(xs) - span), max(xs) + span))


def calibrate(base: PourConfig, frictions=PAPER_FRICTIONS, rolling=DEFAULT_ROLLING,
              lab_angle_deg: float = LAB_ANGLE_DEG, tolerance_deg: float = 0.5, check=True,
              progress: Callable[[str], None] | None = None, jobs: int = 1,
              repeats: int = 1, refine: int = 2) -> dict:
    """The calibration loop of Section 4.2.1, with rolling resistance as the
    added effect.

    1. Sweep ``mu`` over ``frictions`` at ``mu_r = 0``; the friction whose
       Eq. 4 angle is nearest to ``lab_angle_deg`` is the best; if the
       sweep brackets the laboratory angle, ``mu`` is interpolated to it.
    2. When sliding friction alone misses by more than ``tolerance_deg``,
       sweep ``mu_r`` over ``rolling`` at the best ``mu`` and interpolate
       ``mu_r`` to the laboratory angle (a secant step from the two nearest
       pours when the sweep does not bracket it).
    3. With ``check``, pour at the calibrated values ``repeats`` times (seeds
       ``base.seed``, ``base.seed + 1``, ...) and take the mean Eq. 4 angle,
       as Eq. 4 averages the laboratory's five repeats: that angle, not the
       interpolation, is the reported result.  While it misses by more than
       ``tolerance_deg``, up to ``refine`` more times, the confirming point
       joins the curve and the calibrated value is re-interpolated between
       the two points that bracket the laboratory angle most closely, or
       extrapolated from the two nearest (:func:`bracketed_root`), then
       confirmed again.

    The pours of one step are independent: ``jobs > 1`` runs them in that
    many processes (each pour on its own thread count, ``base.threads``).

    Returns ``lab_angle_deg``, ``sweep`` (one row per pour: ``mu``, ``mu_r``,
    ``seed``, ``angle_eq4_deg``, ``angle_slope_deg``, ``heap_height_mm``,
    ``n_on_disc``, ``wall_s``), ``calibrated`` (with ``checks``, each
    confirming step's value, mean angles and their scatter) and ``error_deg``
    before and after the rolling resistance (Eq. 4 angle minus the
    laboratory one).
    """
    from loadshare.errors import InputError

    if repeats < 1 or refine < 0:
        raise InputError("repeats must be >= 1 and refine >= 0", key="repeats")
    rows = []

    def stage_pours(triples, stage):
        cfgs = [dataclasses.replace(base, mu=float(mu), mu_r=float(mr), seed=int(seed))
                for mu, mr, seed in triples]
        if progress:
            for k, c in enumerate(cfgs):
                progress(f"pour {len(rows) + k + 1}: mu = {c.mu:.3f}, mu_r = {c.mu_r:.3f}, "
                         f"seed {c.seed} ({stage})")
        if jobs > 1 and len(cfgs) > 1:
            import multiprocessing
            from concurrent.futures import ProcessPoolExecutor

            # spawn, not fork: numba's OpenMP runtime refuses to live on in a fork
            with ProcessPoolExecutor(max_workers=min(jobs, len(cfgs)),
                                     mp_context=multiprocessing.get_context("spawn")) as pool:
                results = list(pool.map(run_pour, cfgs))
        else:
            results = [run_pour(c, progress=progress) for c in cfgs]
        out = []
        for c, res in zip(cfgs, results):
            row = {"mu": c.mu, "mu_r": c.mu_r, "seed": c.seed, "stage": stage,
                   "angle_eq4_deg": res.angle_eq4_deg, "angle_slope_deg": res.angle_slope_deg,
                   "heap_height_mm": 1e3 * res.heap_height_m, "n_on_disc": res.n_on_disc,
                   "reached_outlet": res.reached_outlet, "wall_s": res.wall_s, "steps": res.steps}
            rows.append(row)
            out.append(row)
            if progress:
                progress(f"  mu = {c.mu:.3f}, mu_r = {c.mu_r:.3f}: Eq. 4 {res.angle_eq4_deg:.1f} deg, "
                         f"slope {res.angle_slope_deg:.1f} deg, {res.wall_s:.0f} s")
        return out

    sliding = stage_pours([(mu, 0.0, base.seed) for mu in frictions], "friction")
    a0 = [r["angle_eq4_deg"] for r in sliding]
    best = min(sliding, key=lambda r: abs(r["angle_eq4_deg"] - lab_angle_deg))
    mu_cal = interpolate_to(frictions, a0, lab_angle_deg)
    before = best["angle_eq4_deg"] - lab_angle_deg
    out = {"lab_angle_deg": lab_angle_deg, "tolerance_deg": tolerance_deg}
    if mu_cal is not None and abs(before) <= tolerance_deg or not rolling:
        # friction alone is calibrated: the curve to refine is the angle over mu
        var = "mu"
        cal = {"mu": mu_cal if mu_cal is not None else best["mu"], "mu_r": 0.0}
        curve = [(r["mu"], r["angle_eq4_deg"]) for r in sliding]
    else:
        var = "mu_r"
        mu_best = best["mu"]
        roll = stage_pours([(mu_best, mr, base.seed) for mr in rolling], "rolling")
        curve = [(0.0, best["angle_eq4_deg"])] + [(r["mu_r"], r["angle_eq4_deg"]) for r in roll]
        mr = interpolate_to([p[0] for p in curve], [p[1] for p in curve], lab_angle_deg)
        if mr is None:
            # the sweep does not bracket the angle: a secant step from its two nearest pours
            mr = bracketed_root(curve, lab_angle_deg)
        if mr is None:
            mr = min(roll, key=lambda r: abs(r["angle_eq4_deg"] - lab_angle_deg))["mu_r"]
        cal = {"mu": mu_best, "mu_r": mr}
    checks = []
    if check:
        for step in range(1 + refine):
            got = stage_pours([(cal["mu"], cal["mu_r"], base.seed + k) for k in range(repeats)],
                              f"check {step + 1}")
            eq4 = [r["angle_eq4_deg"] for r in got]
            slope = [r["angle_slope_deg"] for r in got]
            checks.append({"mu": cal["mu"], "mu_r": cal["mu_r"], "angle_eq4_deg": float(np.mean(eq4)),
                           "angle_slope_deg": float(np.mean(slope)),
                           "angle_eq4_std_deg": float(np.std(eq4, ddof=1)) if len(eq4) > 1 else None,
                           "repeats": len(eq4)})
            miss = checks[-1]["angle_eq4_deg"] - lab_angle_deg
            if abs(miss) <= tolerance_deg or step == refine:
                break
            # the confirming mean replaces a single sweep pour at the same value
            curve = [pt for pt in curve if abs(pt[0] - cal[var]) > 1e-12]
            curve.append((cal[var], checks[-1]["angle_eq4_deg"]))
            nxt = bracketed_root(curve, lab_angle_deg)
            if nxt is None or any(abs(nxt - c[var]) < 1e-4 for c in checks):
                break
            cal[var] = nxt
        # the reported values are the confirmed pour nearest to the laboratory angle
        best_check = min(checks, key=lambda c: abs(c["angle_eq4_deg"] - lab_angle_deg))
        cal.update({k: best_check[k] for k in ("mu", "mu_r", "angle_eq4_deg", "angle_slope_deg",
                                               "angle_eq4_std_deg", "repeats")})
        cal["checks"] = checks
    after = cal.get("angle_eq4_deg", math.nan) - lab_angle_deg
    cal["within_tolerance"] = bool(abs(after) <= tolerance_deg) if check else None
    out.update({
        "sweep": rows,
        "calibrated": cal,
        "error_deg": {"sliding_friction_only": before, "with_rolling_resistance": after,
                      "sliding_friction_only_mu": best["mu"]},
        "n_particles": base.n_particles,
        "total_pour_s": float(sum(r["wall_s"] for r in rows)),
    })
    return out


def format_table(result: dict) -> str:
    """The sweep as a text table, with the calibrated values under it."""
    lines = [f"{'mu':>6} {'mu_r':>6} {'Eq.4 (deg)':>11} {'slope (deg)':>12} {'h (mm)':>7} "
             f"{'on disc':>8} {'run (s)':>8}  stage"]
    for r in result["sweep"]:
        lines.append(f"{r['mu']:6.3f} {r['mu_r']:6.3f} {r['angle_eq4_deg']:11.1f} "
                     f"{r['angle_slope_deg']:12.1f} {r['heap_height_mm']:7.1f} {r['n_on_disc']:8d} "
                     f"{r['wall_s']:8.0f}  {r['stage']}, seed {r.get('seed', '-')}"
                     + ("  (heap reached the outlet: a lower bound)" if r.get("reached_outlet") else ""))
    cal, err = result["calibrated"], result["error_deg"]
    lines.append(f"laboratory angle {result['lab_angle_deg']:.1f} deg (Table 3, H3 = 35 mm)")
    lines.append(f"sliding friction alone: best mu = {err['sliding_friction_only_mu']:.2f}, "
                 f"error {err['sliding_friction_only']:+.1f} deg")
    text = f"calibrated: mu = {cal['mu']:.3f}, mu_r = {cal['mu_r']:.3f}"
    if "angle_eq4_deg" in cal:
        spread = (f" +- {cal['angle_eq4_std_deg']:.1f} deg (sd of {cal['repeats']} seeds)"
                  if cal.get("angle_eq4_std_deg") is not None else "")
        text += (f" -> Eq. 4 {cal['angle_eq4_deg']:.2f} deg{spread} "
                 f"(slope {cal['angle_slope_deg']:.1f} deg), "
                 f"error {err['with_rolling_resistance']:+.2f} deg, "
                 f"{'within' if cal['within_tolerance'] else 'outside'} "
                 f"+-{result['tolerance_deg']:.1f} deg")
    lines.append(text)
    return "\n".join(lines)
