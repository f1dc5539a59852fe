"""The ballast bed of Section 4.1: clumps of stone shapes, deposited and settled, state and guard.

Region (the paper's Fig. 12, SI units)
--------------------------------------
Ballast depth ``depth_m`` = 0.35 m under a type II sleeper (2.5 m long,
``sleeper_width_m`` = 0.27 m at the bottom), sleepers every
``spacing_m`` = 0.6 m, top width 3.5 m, shoulder slope 1:1.75 (vertical :
horizontal).  Coordinates: ``x`` across the track from the track centre,
``y`` along it from the sleeper's mid-plane, ``z`` up from the subgrade.

* Along the track the bed is a slice one sleeper spacing long; by the
  symmetry of equally loaded neighbours, the sleeper's mid-plane ``y = 0``
  and the mid-crib plane ``y = spacing/2`` are mirror planes: frictionless
  walls (a mirror plane carries no shear).  The model is half a spacing
  long and holds half the sleeper's width.  (The neighbours' reactions are
  carried by this mirror, i.e. they are taken equal to this sleeper's.)
* Across the track, ``region="half-section"`` models the half
  cross-section (mirror plane at the track centre, shoulder held by a
  plane of slope 1:1.75 through the top edge at ``x = 1.75 m``).
  ``region="rail-seat"`` (the default) models the part of it under the rail
  seat: ``part_width_m`` around the rail seat at ``x = 0.75 m``, between
  two mirror planes (the neighbouring parts of the sleeper press alike).
* Subgrade: a rigid base in the DEM; its compliance ``K_sub`` (N/m per m^2
  of sleeper bearing area, a modulus of subgrade reaction) and damping
  ``C_sub`` act in series under it (see :mod:`loadshare.dem.loading`).

Stones and contacts
-------------------
Each stone is a rigid clump of ``balls`` overlapping spheres (34 as in the
paper, Fig. 11) filling a flattened irregular stone
(:func:`dem_core.ballast_stone_template`; intermediate dimension = sieve
size), of ``shapes`` shapes, sized to ``grading``
(:mod:`loadshare.dem.grading`, EN 13450 31.5/50 by default) times the
coarse-graining ``grading_scale``.  Table 4: density 2600 kg/m^3,
``k_n = k_s = 5e7 N/m`` per ball contact, ``mu = 0.55``; linear
spring-dashpot-slider (Eqs. 5-12), ``beta_n``, ``beta_s``.

Deposition and compaction (the stated state)
--------------------------------------------
Stones start on a loose lattice (random orientation), fall under gravity
with PFC local damping 0.7 and friction ``deposit_mu`` (a low friction
while depositing packs the bed denser, as tamping does), then friction is
set to ``mu`` and the bed settles until the unbalanced-force ratio is below
``settle_ratio`` = 1e-4 (the paper's criterion).  The sleeper is laid on
the bed and the bed settles again under it.  The state reports porosity
``n = 1 - V_solid / V`` in an interior window (one stone away from every
boundary, below the bed top), the mechanical coordination number (distinct
stones touching a stone, mean over stones away from the walls) and the
ratio.  :func:`check_bed` refuses a bed with ratio > ``max_ratio`` (1e-4)
or porosity outside ``porosity_range`` (0.30-0.50).

Sand (Section 4.1, ``sand_content > 0``)
----------------------------------------
The void volume ``V_v = n V`` below the bed top gives the sand count
``N = sand_content (1 - n_sand) V_v / v_grain``, grains of 0.2-0.8 mm
times ``sand_cg`` (coarse-graining factor).  The track is there before the
sand: it blows in over a tamped bed with its sleepers laid, so the sleeper
is laid and settled first and the sand is poured over the crib (from the
sleeper's side face to the slice's end), in 10 equal batches each settled
to ``settle_ratio``, then a top layer ``sand_top_m`` thick over the crib.
It reaches the stones under the sleeper only through the voids
(``sand_under_sleeper`` in the state counts the grains that did).  Sand
poured over the whole footprint before the sleeper was laid left the
sleeper on a layer of sand, the softest element of the bed: on the sandy
campaign the bed swung 0.47 mm between wheel and mid-bogie against the
measured 0.15 mm, where the paper's sand stiffens the bed.  Sand: density 2650 kg/m^3,
``mu = 0.65`` (Table 4) and the Eq. 13-14 stiffness at the grains' own size,
``k_n = pi r^2 E_c / (R_A + R_B) = pi r E_c / 2`` with ``r = R_A = R_B``
half the mean enlarged diameter, ``k_s = k_n / k*``, ``E_c = 1e8 Pa``,
``k* = 4/3`` (the paper's 2.0e5 / 1.5e5 N/m are these at r = 1.25 mm,
its sand enlarged 5x).  A linear spring that grows with the grain keeps a
coarse-grained layer as stiff as the fine one (a layer of grains of size
``d`` is ``k_n / d`` stiff per unit area over its thickness); a fixed
2e5 N/m at 30x left the sand 6x too soft.  Ballast-sand
contacts inherit both (PFC's linear-model rule): springs in series
``k = k_1 k_2 / (k_1 + k_2)``, friction ``min(mu_1, mu_2)``.

A sphere is not a sand grain: at ``mu = 0.65`` alone spheres pour a heap
of 7.5 deg (Eq. 4), not the laboratory's 33 deg (:mod:`sand_calibration`;
LIGGGHTS 3.8 finds the same), so a bed of them fills the voids with a
near-fluid.  The sand's contacts therefore carry the rolling resistance
that calibration finds (``sand_mu_r``, dem_core's elastic-plastic rolling
spring ``k_r = k_s R_eff^2``, ``|M_r| <= mu_r R_eff F_n``), the
ballast-sand ones too: it stands for the grain's angularity, whatever the
grain rolls on.  The mirror planes have none (they are symmetry planes).
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import sys
import time as _time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from loadshare.dem.grading import DEFAULT_GRADING, grading_curve, sample_sizes
from loadshare.errors import InputError

G = 9.81  # m/s^2
SAND_D_M = (0.2e-3, 0.8e-3)     # paper's sand, diameters (m)
#: PFC local damping while the bed deposits, settles and rests (none while loaded)
LOCAL_DAMPING = 0.7
RAIL_SEAT_X_M = 0.75            # rail seat from the track centre (1435 mm gauge + head)


@dataclass
class BedConfig:
    """Bed parameters (SI; see the module doc)."""

    region: str = "rail-seat"             # or "half-section"
    depth_m: float = 0.35
    top_half_width_m: float = 1.75
    slope: float = 1.75                   # horizontal per vertical
    sleeper_length_m: float = 2.5
    sleeper_width_m: float = 0.27
    spacing_m: float = 0.6
    part_width_m: float = 0.30            # rail-seat part, across the track
    sleeper_mass_kg: float = 250.0        # whole type II sleeper
    sleeper_thickness_m: float = 0.20
    grading: str = DEFAULT_GRADING
    grading_scale: float = 1.0
    balls: int = 34
    shapes: int = 4
    density_kg_m3: float = 2600.0
    kn_N_m: float = 5.0e7
    ks_N_m: float = 5.0e7
    mu: float = 0.55
    beta_n: float = 0.2
    beta_s: float = 0.05
    deposit_mu: float = 0.1
    fill_porosity: float = 0.42           # sizes the stone count
    settle_ratio: float = 1e-4
    settle_max_s: float = 4.0
    max_ratio: float = 1e-4
    porosity_range: tuple = (0.30, 0.50)
    sand_content: float = 0.0             # fraction of the voids filled (0: clean)
    sand_cg: float = 10.0
    sand_porosity: float = 0.40
    sand_top_m: float = 0.02
    sand_batches: int = 10
    sand_modulus_Pa: float = 1.0e8        # E_c of Eq. 13
    sand_stiffness_ratio: float = 4.0 / 3.0   # k* of Eq. 14
    sand_kn_N_m: float | None = None      # None: Eq. 13 at the enlarged grains' mean radius
    sand_ks_N_m: float | None = None      # None: Eq. 14
    sand_mu: float = 0.65
    #: rolling friction of the sand's spheres: what ``dem calibrate-sand`` finds
    #: for the laboratory 33.0 deg at mu 0.65 (0.128-0.132 on the reduced rig)
    sand_mu_r: float = 0.13
    sand_density_kg_m3: float = 2650.0
    seed: int = 1

    def validate(self) -> None:
        if self.region not in ("rail-seat", "half-section"):
            raise InputError(f"unknown region {self.region!r} (rail-seat, half-section)", key="region")
        grading_curve(self.grading)
        for name in ("depth_m", "top_half_width_m", "slope", "sleeper_length_m", "sleeper_width_m",
                     "spacing_m", "part_width_m", "sleeper_mass_kg", "grading_scale", "kn_N_m",
                     "ks_N_m", "density_kg_m3", "settle_ratio", "settle_max_s", "max_ratio",
                     "sand_cg", "sand_modulus_Pa", "sand_stiffness_ratio", "sand_kn_N_m", "sand_ks_N_m"):
            v = getattr(self, name)
            if v is None and name in ("sand_kn_N_m", "sand_ks_N_m"):
                continue
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise InputError(f"must be a positive number, got {v!r}", key=name)
        if not (isinstance(self.balls, int) and 1 <= self.balls <= 200):
            raise InputError(f"balls per stone must be a whole number 1-200, got {self.balls!r}",
                             key="balls")
        if not 0 <= self.sand_content <= 1:
            raise InputError(f"must be in [0, 1], got {self.sand_content!r}", key="sand_content")
        if not (isinstance(self.sand_mu_r, (int, float)) and 0 <= self.sand_mu_r < 1):
            raise InputError(f"must be in [0, 1), got {self.sand_mu_r!r}", key="sand_mu_r")
        if self.sleeper_width_m >= self.spacing_m:
            raise InputError("sleeper wider than the spacing", key="sleeper_width_m")

    # ---------------------------------------------------------------- region
    @property
    def x_range(self) -> tuple[float, float]:
        if self.region == "half-section":
            return 0.0, self.top_half_width_m + self.slope * self.depth_m
        h = 0.5 * self.part_width_m
        return RAIL_SEAT_X_M - h, RAIL_SEAT_X_M + h

    @property
    def length_y_m(self) -> float:
        return 0.5 * self.spacing_m

    @property
    def sleeper_x_range(self) -> tuple[float, float]:
        if self.region == "half-section":
            return 0.0, 0.5 * self.sleeper_length_m
        return self.x_range

    @property
    def bearing_area_m2(self) -> float:
        """Sleeper bottom in the model (m^2): its x extent times half its width."""
        x0, x1 = self.sleeper_x_range
        return (x1 - x0) * 0.5 * self.sleeper_width_m

    @property
    def load_fraction(self) -> float:
        """Share of one rail seat's load on the modelled sleeper bottom: the
        half sleeper (one rail seat) bears on ``L/2 x b``, uniformly."""
        return self.bearing_area_m2 / (0.5 * self.sleeper_length_m * self.sleeper_width_m)

    @property
    def sleeper_mass_share_kg(self) -> float:
        return self.sleeper_mass_kg * self.load_fraction / 2.0

    def plan_area_at(self, z: float) -> float:
        """Plan area of the modelled bed at height ``z`` (m^2)."""
        x0, x1 = self.x_range
        if self.region == "half-section":
            x1 = min(x1, self.top_half_width_m + self.slope * (self.depth_m - z))
        return max(0.0, x1 - x0) * self.length_y_m

    @property
    def volume_m3(self) -> float:
        z = np.linspace(0.0, self.depth_m, 65)
        return float(np.trapezoid([self.plan_area_at(v) for v in z], z))

    def sand_stiffness(self) -> tuple[float, float]:
        """Sand-sand ``(k_n, k_s)`` in N/m: the given values, else Eqs. 13-14
        at ``r = R_A = R_B`` half the mean enlarged grain diameter."""
        from dem_core import stiffness_from_modulus

        d_mean = self.sand_cg * 0.5 * (SAND_D_M[0] + SAND_D_M[1])
        kn, ks = stiffness_from_modulus(self.sand_modulus_Pa, 0.5 * d_mean, 0.5 * d_mean,
                                        self.sand_stiffness_ratio)
        kn = kn if self.sand_kn_N_m is None else float(self.sand_kn_N_m)
        ks = (kn / self.sand_stiffness_ratio if self.sand_kn_N_m is not None else ks) \
            if self.sand_ks_N_m is None else float(self.sand_ks_N_m)
        return kn, ks

    def key(self) -> str:
        """Digest of everything that shapes the settled bed (the cache key);
        the sand's settings do not shape a bed without sand."""
        d = dataclasses.asdict(self)
        for k in ("max_ratio", "porosity_range"):
            d.pop(k)
        if self.sand_content == 0:
            for k in [k for k in d if k.startswith("sand_") and k != "sand_content"]:
                d.pop(k)
        else:
            # sand poured over the crib after the sleeper is laid (was: under it)
            d["sand_fill"] = "crib"
        return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()[:16]


# ------------------------------------------------------------------- stones

def _scaled(template, s):
    """The template scaled by ``s`` (lengths s, volume s^3, inertia s^5)."""
    return dataclasses.replace(template, local_centers=template.local_centers * s,
                               radii=template.radii * s, volume=template.volume * s ** 3,
                               principal_inertia=template.principal_inertia * s ** 5,
                               com_input=template.com_input * s,
                               inertia_input=template.inertia_input * s ** 5)


def stone_shapes(cfg: BedConfig):
    """``cfg.shapes`` stone shapes of unit sieve size (intermediate dimension 1 m)."""
    from dem_core import ballast_stone_template

    out = []
    for k in range(cfg.shapes):
        t = ballast_stone_template(size=1.0, n_spheres=cfg.balls, seed=cfg.seed * 100 + k,
                                   resolution=60)
        # the union's extents along its principal axes; a sieve passes the
        # intermediate one
        c, r = t.local_centers, t.radii[:, None]
        ext = np.sort(np.max(c + r, axis=0) - np.min(c - r, axis=0))
        out.append(_scaled(t, 1.0 / ext[1]))
    return out


def stone_count(cfg: BedConfig, shapes) -> tuple[int, float]:
    """Stones to fill the region at ``fill_porosity``, and their mean volume (m^3)."""
    rng = np.random.default_rng(cfg.seed)
    s = sample_sizes(cfg.grading, 4000, rng, scale=cfg.grading_scale)
    v_mean = float(np.mean(s ** 3)) * float(np.mean([t.volume for t in shapes]))
    return max(1, int(round(cfg.volume_m3 * (1 - cfg.fill_porosity) / v_mean))), v_mean


def estimate(cfg: BedConfig) -> dict:
    """Particle counts and the time step of the bed, before building it:
    ``dt = 0.3 min(sqrt(m/k_n), sqrt(I_min/(k_s R_b^2)))`` for the smallest
    stone (dem_core's critical step, mass ``m``, least principal moment
    ``I_min``, bounding radius ``R_b``)."""
    shapes = stone_shapes(cfg)
    n, v_mean = stone_count(cfg, shapes)
    sand = _sand_count(cfg, cfg.volume_m3 * cfg.fill_porosity) if cfg.sand_content > 0 else 0
    d_min = grading_curve(cfg.grading)[0][0] * cfg.grading_scale
    dt = math.inf
    for t in shapes:
        u = _scaled(t, d_min)
        m = cfg.density_kg_m3 * u.volume
        i_min = cfg.density_kg_m3 * float(np.min(u.principal_inertia))
        dt = min(dt, 0.3 * math.sqrt(m / cfg.kn_N_m),
                 0.3 * math.sqrt(i_min / (cfg.ks_N_m * u.bounding_radius ** 2)))
    if sand:
        # the smallest grain on the sand's own spring (a sphere: I = 0.4 m r^2)
        r = 0.5 * cfg.sand_cg * SAND_D_M[0]
        m = cfg.sand_density_kg_m3 * 4.0 / 3.0 * math.pi * r ** 3
        kn, ks = cfg.sand_stiffness()
        dt = min(dt, 0.3 * math.sqrt(m / kn), 0.3 * math.sqrt(0.4 * m / ks))
    return {"stones": n, "spheres": n * cfg.balls + sand, "sand": sand,
            "volume_m3": cfg.volume_m3, "mean_stone_m3": v_mean, "dt_s": dt}


# ----------------------------------------------------------------- building

def _new_sim(cfg: BedConfig, top: float):
    """The empty box, materials, laws and walls (same order on every build,
    so a saved state restores into it)."""
    import dem_core as dc

    x0, x1 = cfg.x_range
    sim = dc.Simulation((x0, 0.0, 0.0), (x1, cfg.length_y_m, top), gravity=(0.0, 0.0, -G),
                        seed=cfg.seed, local_damping=LOCAL_DAMPING)
    ballast = sim.add_material("ballast", cfg.density_kg_m3)
    mirror = sim.add_material("mirror", cfg.density_kg_m3)
    sand = sim.add_material("sand", cfg.sand_density_kg_m3)
    law = dict(kn=cfg.kn_N_m, ks=cfg.ks_N_m, beta_n=cfg.beta_n, beta_s=cfg.beta_s)
    sim.set_contact(ballast, ballast, dc.ContactLaw(mu=cfg.deposit_mu, **law))
    sim.set_contact(ballast, mirror, dc.ContactLaw(mu=0.0, **law))
    mats = {"ballast": ballast, "mirror": mirror, "sand": sand}
    set_sand_laws(sim, mats, cfg)
    walls = [dc.PlaneWall((0, 0, 0), (0, 0, 1), material=ballast),          # base (frictional)
             dc.PlaneWall((x0, 0, 0), (1, 0, 0), material=mirror),
             dc.PlaneWall((0, 0, 0), (0, 1, 0), material=mirror),
             dc.PlaneWall((0, cfg.length_y_m, 0), (0, -1, 0), material=mirror)]
    if cfg.region == "half-section":
        s = cfg.slope
        walls.append(dc.PlaneWall((cfg.top_half_width_m, 0, cfg.depth_m),
                                  np.array([-1.0, 0.0, -s]) / math.hypot(1.0, s), material=ballast))
    else:
        walls.append(dc.PlaneWall((x1, 0, 0), (-1, 0, 0), material=mirror))
    for w in walls:
        sim.add_wall(w)
    return sim, mats


def set_sand_laws(sim, mats, cfg: BedConfig) -> None:
    """The sand's contact laws (Eqs. 13-14 stiffness, calibrated rolling
    resistance) and, by attribute inheritance, the ballast-sand law: springs
    in series, the lower friction.  A clean bed restored from a cache keeps
    the laws of whatever sand settings built it; sand poured into it later
    sets its own."""
    import dem_core as dc

    kn_sand, ks_sand = cfg.sand_stiffness()
    sk = dict(kn=kn_sand, ks=ks_sand, beta_n=cfg.beta_n, beta_s=cfg.beta_s)
    sim.set_contact(mats["sand"], mats["sand"], dc.ContactLaw(mu=cfg.sand_mu, mu_r=cfg.sand_mu_r, **sk))
    sim.set_contact(mats["sand"], mats["mirror"], dc.ContactLaw(mu=0.0, **sk))
    ser = lambda a, b: a * b / (a + b)          # noqa: E731
    sim.set_contact(mats["ballast"], mats["sand"], dc.ContactLaw(
        kn=ser(cfg.kn_N_m, kn_sand), ks=ser(cfg.ks_N_m, ks_sand),
        mu=min(cfg.mu, cfg.sand_mu), mu_r=cfg.sand_mu_r, beta_n=cfg.beta_n, beta_s=cfg.beta_s))


def _set_ballast_friction(sim, mats, cfg, mu):
    import dem_core as dc

    sim.set_contact(mats["ballast"], mats["ballast"], dc.ContactLaw(
        kn=cfg.kn_N_m, ks=cfg.ks_N_m, mu=mu, beta_n=cfg.beta_n, beta_s=cfg.beta_s))


def _inside(cfg, p, margin):
    """Points ``p`` (n,3) at least ``margin`` inside the region's side walls."""
    x0, x1 = cfg.x_range
    ok = (p[:, 0] > x0 + margin) & (p[:, 1] > margin) & (p[:, 1] < cfg.length_y_m - margin) \
        & (p[:, 2] > margin)
    if cfg.region == "half-section":
        s = cfg.slope
        d = (cfg.top_half_width_m + s * cfg.depth_m - p[:, 0] - s * p[:, 2]) / math.hypot(1.0, s)
        ok &= d > margin
    else:
        ok &= p[:, 0] < x1 - margin
    return ok


def _half_extents(tpl):
    """Half extents (m) about the centre of mass, along x, y, z, of a stone laid
    flat (template input frame: long axis x, flat axis z)."""
    from dem_core.quaternion import matrix_from_quat

    arm = tpl.local_centers @ matrix_from_quat(tpl.frame_quat).T
    return np.max(np.abs(arm) + tpl.radii[:, None], axis=0)


def _stack(cfg, half, rng):
    """Stones laid flat in rows, each in its own cell (no overlaps), turned
    end for end or upside down at random: centres (n,3) m and orientations.
    Laying them flat packs the start near the bed's own density, so the
    deposit falls a short way (a random start would need a column several
    times the bed depth)."""
    x0, x1 = cfg.x_range
    cell = 2.02 * np.max(half, axis=0)
    nx = int((x1 - x0) // cell[0])
    ny = int(cfg.length_y_m // cell[1])
    if nx < 1 or ny < 1:
        raise InputError(f"the region ({x1 - x0:.3f} x {cfg.length_y_m:.3f} m) is narrower than "
                         f"one stone ({cell[0]:.3f} x {cell[1]:.3f} m); use a smaller grading scale "
                         f"or a wider part", key="part_width_m")
    gx = x0 + 0.5 * (x1 - x0 - nx * cell[0]) + cell[0] * (np.arange(nx) + 0.5)
    gy = 0.5 * (cfg.length_y_m - ny * cell[1]) + cell[1] * (np.arange(ny) + 0.5)
    pts = []
    k = 0
    n = len(half)
    while len(pts) < n:
        z = cell[2] * (k + 0.5)
        for x in gx:
            for y in gy:
                p = np.array([x, y, z])
                if cfg.region != "half-section" or _inside(cfg, p[None, :] * [1, 1, 0] +
                                                           [0, 0, min(z, cfg.depth_m)],
                                                           0.5 * cell[0])[0]:
                    pts.append(p)
        k += 1
    pos = np.array(pts[:n])
    rng.shuffle(pos)
    # a half turn about x, y or z keeps the cell; none keeps it too
    flips = np.array([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]], dtype=float)
    return pos, flips[rng.integers(0, 4, n)]


def _place(cfg, radii, z0, rng, fill=0.35, y_range=None):
    """Random non-overlapping centres for bounding spheres ``radii`` (m) inside
    the region from ``z0`` up (and within ``y_range``, m, when given), the
    column sized for a packing fraction ``fill``."""
    from dem_core.packing import random_nonoverlapping

    x0, x1 = cfg.x_range
    y0, y1 = (0.0, cfg.length_y_m) if y_range is None else y_range
    rmax = float(np.max(radii))
    if min(x1 - x0, y1 - y0) < 2.05 * rmax:
        raise InputError(f"the region ({x1 - x0:.3f} x {y1 - y0:.3f} m) is narrower than "
                         f"one stone ({2 * rmax:.3f} m); use a smaller grading scale or a wider part",
                         key="part_width_m")
    vol = float(np.sum(4.0 / 3.0 * math.pi * np.asarray(radii) ** 3))
    h = vol / (fill * cfg.plan_area_at(cfg.depth_m) * (y1 - y0) / cfg.length_y_m)
    for _ in range(6):
        lo = np.array([x0 + 1e-4, y0 + 1e-4, z0 + 1e-4])
        hi = np.array([x1 - 1e-4, y1 - 1e-4, z0 + h + 2 * rmax])
        try:
            pos = random_nonoverlapping(lo, hi, radii, seed=int(rng.integers(1 << 30)), max_tries=400)
        except Exception:
            h *= 1.5
            continue
        if cfg.region != "half-section" or np.all(_inside(cfg, pos, 0.0)):
            return pos
        h *= 1.5
    raise InputError("could not place the stones in the region", key="region")


def _say(progress, msg):
    if progress:
        print(msg, file=sys.stderr, flush=True)


def _settle(sim, cfg, dt, limit_s, progress, what):
    t0 = _time.perf_counter()
    r = sim.run_to_equilibrium(ratio=cfg.settle_ratio, max_steps=int(limit_s / dt),
                               check_every=500, dt=dt)
    _say(progress, f"  {what}: unbalanced ratio {r:.2e} after {sim.time:.2f} s simulated, dt {dt:.1e} s "
                   f"({_time.perf_counter() - t0:.0f} s)")
    return r


def build_bed(cfg: BedConfig, *, progress: bool = False):
    """Deposit, compact and settle a bed (with its sleeper resting on it).

    Returns ``(sim, sleeper, state)``; ``state`` as :func:`bed_state`, plus
    wall-clock times.  The sleeper is force-driven through
    ``sleeper.load`` (a dict whose ``fn`` maps time to the applied force,
    N, upward positive; zero until a load run sets it).
    """
    import dem_core as dc

    cfg.validate()
    wall0 = _time.perf_counter()
    rng = np.random.default_rng(cfg.seed)
    shapes = stone_shapes(cfg)
    n, _ = stone_count(cfg, shapes)
    sizes = sample_sizes(cfg.grading, n, rng, scale=cfg.grading_scale)
    # a few size classes per shape: one scaled template each
    edges = np.quantile(sizes, np.linspace(0, 1, 7))
    cls = np.clip(np.searchsorted(edges, sizes, side="right") - 1, 0, 5)
    shape = rng.integers(0, len(shapes), n)
    groups = {}
    for c in range(6):
        for k in range(len(shapes)):
            m = (cls == c) & (shape == k)
            if np.any(m):
                groups[(c, k)] = (m, _scaled(shapes[k], float(np.exp(np.mean(np.log(sizes[m]))))))
    half = np.zeros((n, 3))
    for m, tpl in groups.values():
        half[m] = _half_extents(tpl)
    pos, quats = _stack(cfg, half, rng)
    top = float(pos[:, 2].max()) + 2 * half.max() + cfg.sleeper_thickness_m + 0.1
    sim, mats = _new_sim(cfg, top)
    for m, tpl in groups.values():
        sim.add_clumps(tpl, pos[m], orientations=quats[m], material=mats["ballast"])
    _say(progress, f"bed: {n} stones x {cfg.balls} balls = {sim.n_spheres} spheres "
                   f"({cfg.grading} x {cfg.grading_scale:g}, region {cfg.region})")
    dt = 0.3 * sim.critical_timestep()
    # deposition at low friction (packs denser), then the working friction
    _settle(sim, cfg, dt, 0.5 * cfg.settle_max_s, progress, "deposited")
    _set_ballast_friction(sim, mats, cfg, cfg.mu)
    _settle(sim, cfg, dt, 0.25 * cfg.settle_max_s, progress, "compacted")
    sleeper = _lay_sleeper(sim, cfg, mats)
    ratio = _settle(sim, cfg, dt, 0.25 * cfg.settle_max_s, progress, "sleeper laid")
    if cfg.sand_content > 0:
        # the track is built before the sand blows in: it falls into the
        # cribs, not between the sleeper and the stones it was tamped on
        ratio = fill_sand(sim, cfg, mats, dt, progress)
        dt = min(dt, 0.3 * sim.critical_timestep())
    state = bed_state(sim, cfg)
    state["unbalanced_ratio"] = float(ratio)
    state["wall_time_build_s"] = _time.perf_counter() - wall0
    state["dt_s"] = float(dt)
    return sim, sleeper, state


def _lay_sleeper(sim, cfg, mats, bed_top=None):
    import dem_core as dc

    x0, x1 = cfg.sleeper_x_range
    yb = 0.5 * cfg.sleeper_width_m
    if bed_top is None:
        x = sim.positions
        under = (x[:, 1] < yb) & (x[:, 0] > x0) & (x[:, 0] < x1)
        bed_top = float(np.max((x[:, 2] + sim.radii)[under])) if np.any(under) else cfg.depth_m
    clear = 1e-3
    half = (0.5 * (x1 - x0) - clear, 0.5 * yb, 0.5 * cfg.sleeper_thickness_m)
    load = {"fn": lambda t: np.zeros(np.shape(t))}
    sleeper = dc.BoxSleeper((0.5 * (x0 + x1), 0.5 * yb, bed_top + 1e-4 + half[2]), half,
                            mats["ballast"], mass=cfg.sleeper_mass_share_kg,
                            force=lambda t: load["fn"](t), include_weight=True)
    sleeper.load = load
    sim.add_sleeper(sleeper)
    return sleeper


# --------------------------------------------------------------------- sand

def _sand_count(cfg, void_m3):
    d0, d1 = (cfg.sand_cg * d for d in SAND_D_M)
    v_grain = math.pi / 6 * (0.5 * (d0 + d1)) ** 3
    return int(round(cfg.sand_content * (1 - cfg.sand_porosity) * void_m3 / v_grain))


def fill_sand(sim, cfg, mats, dt, progress=False):
    """Fill the voids with sand as the paper does (10 batches, then a top
    layer), poured over the crib: the open ballast between the laid sleeper
    and the next (``y`` from the sleeper's side face to the slice's end).
    Grains reach the stones under the sleeper only through the voids.
    Returns the last unbalanced-force ratio."""
    st = bed_state(sim, cfg)
    void = st["porosity"] * cfg.volume_m3
    n = _sand_count(cfg, void)
    d0, d1 = (cfg.sand_cg * d for d in SAND_D_M)
    crib = (0.5 * cfg.sleeper_width_m + 0.5 * d1 + 1e-4, cfg.length_y_m)
    area = cfg.plan_area_at(cfg.depth_m) * (crib[1] - crib[0]) / cfg.length_y_m
    n_top = int(round(cfg.sand_top_m * area * (1 - cfg.sand_porosity) / (math.pi / 6 * (0.5 * (d0 + d1)) ** 3)))
    rng = np.random.default_rng(cfg.seed + 7)
    batches = [n // cfg.sand_batches + (k < n % cfg.sand_batches) for k in range(cfg.sand_batches)]
    ratio = float(sim.unbalanced_force_ratio())
    for k, m in enumerate(batches + [n_top]):
        if m == 0:
            continue
        top = float(np.max(sim.positions[:, 2] + sim.radii))
        r = rng.uniform(0.5 * d0, 0.5 * d1, m)
        sim.add_spheres(_place(cfg, r, top + d1, rng, y_range=crib), r, material=mats["sand"])
        what = f"sand batch {k + 1}/{len(batches)}" if k < len(batches) else "sand top layer"
        ratio = _settle(sim, cfg, min(dt, 0.3 * sim.critical_timestep()), cfg.settle_max_s / 8,
                        progress, what)
    return ratio


# -------------------------------------------------------------------- state

def bed_state(sim, cfg: BedConfig, samples: int = 40000) -> dict:
    """Porosity, coordination number, counts and unbalanced ratio of a bed.

    Porosity: Monte-Carlo fraction of ``samples`` points of the interior
    window that lie in no ballast ball, ``n = 1 - V_solid/V`` (sand counts
    as void: it fills the ballast's voids).  Coordination: distinct stones
    in contact with each stone, mean over the stones whose centre lies in
    the window.  Sand: ``sand_under_sleeper`` grains with their centre in
    the sleeper's footprint, ``sand_bearing_share`` the fraction of the
    normal force on the sleeper's base that sand grains carry (None without
    a bearing sleeper).
    """
    from scipy.spatial import cKDTree

    x = sim.positions
    r = sim.radii
    body = sim.clump_ids
    stone = body >= 0
    if not np.any(stone):
        raise InputError("the bed holds no stones", key="bed")
    cx = sim.clump_positions
    rb = float(np.max(np.linalg.norm(x[stone] - cx[body[stone]], axis=1) + r[stone]))
    x0, x1 = cfg.x_range
    lo = np.array([x0, 0.0, 0.0])
    top = float(np.max((x[:, 2] + r)[stone]))
    hi = np.array([x1, cfg.length_y_m, min(top, cfg.depth_m)])
    lo_w, hi_w = lo + rb, hi - rb
    if np.any(hi_w <= lo_w):
        lo_w, hi_w = lo + 0.25 * (hi - lo), hi - 0.25 * (hi - lo)
    rng = np.random.default_rng(0)
    p = lo_w + rng.uniform(0, 1, (samples, 3)) * (hi_w - lo_w)
    p = p[_inside(cfg, p, rb)] if cfg.region == "half-section" else p
    tree = cKDTree(x[stone])
    rs = r[stone]
    dist, idx = tree.query(p, k=min(8, int(stone.sum())))
    dist = np.atleast_2d(dist)
    idx = np.atleast_2d(idx)
    solid = np.any(dist < rs[np.minimum(idx, len(rs) - 1)], axis=1)
    porosity = 1.0 - float(np.mean(solid)) if len(p) else math.nan
    c = sim.contacts(include_walls=True)
    bi, bj = body[c["i"]], np.where(c["j"] >= 0, body[np.maximum(c["j"], 0)], -1)
    m = (bi >= 0) & (bj >= 0) & (bi != bj)
    pairs = np.unique(np.sort(np.stack([bi[m], bj[m]], axis=1), axis=1), axis=0)
    n_st = sim.n_clumps
    coord = np.bincount(pairs.ravel(), minlength=n_st) if len(pairs) else np.zeros(n_st, int)
    inner = np.all((cx > lo_w) & (cx < hi_w), axis=1)
    sel = coord[inner] if np.any(inner) else coord
    sx0, sx1 = cfg.sleeper_x_range
    sand = body < 0
    under = sand & (x[:, 1] < 0.5 * cfg.sleeper_width_m) & (x[:, 0] > sx0) & (x[:, 0] < sx1)
    # the share of the sleeper's bearing that sand grains carry: the normal
    # forces that push grains and stones down, i.e. on its base (the side
    # faces' normals are horizontal, and the friction of the crib's sand on
    # them is not bearing; sand spilled onto a settled sleeper's top loads it)
    bearing = None
    sleepers = [w.index for w in sim.walls if getattr(w, "sim", None) is sim]
    if sleepers:
        on = c["j"] == -1 - sleepers[0]
        down = np.maximum(-c["normal_force"][on, 2], 0.0)
        if np.sum(down) > 0:
            bearing = float(np.sum(down[sand[c["i"][on]]]) / np.sum(down))
    return {"particles": int(sim.n_spheres), "clumps": int(n_st),
            "sand": int(np.sum(sand)), "sand_under_sleeper": int(np.sum(under)),
            "sand_bearing_share": bearing,
            "balls_per_stone": int(cfg.balls),
            "porosity": porosity, "coordination": float(np.mean(sel)),
            "coordination_max": int(np.max(sel)) if len(sel) else 0,
            "bed_top_m": top, "unbalanced_ratio": float(sim.unbalanced_force_ratio())}


def check_bed(state: dict, cfg: BedConfig) -> None:
    """Refuse a bed that is not at the stated state (one-line InputError)."""
    r = state.get("unbalanced_ratio", math.inf)
    if not r <= cfg.max_ratio:
        raise InputError(f"bed is not settled: unbalanced-force ratio {r:.2e} > {cfg.max_ratio:.0e} "
                         f"(run again: a cached bed settles on from where it stopped; or --settle-max)",
                         key="bed")
    lo, hi = cfg.porosity_range
    n = state.get("porosity", math.nan)
    if not lo <= n <= hi:
        raise InputError(f"bed porosity {n:.3f} is outside the stated {lo:.2f}-{hi:.2f}", key="bed")


# -------------------------------------------------------------------- cache

def settled_bed(cfg: BedConfig, cache_dir=None, *, progress: bool = False):
    """A settled bed, from ``cache_dir`` when a bed of the same configuration
    was built before (a dem_core checkpoint keyed by :meth:`BedConfig.key`),
    else built and saved there.  Returns ``(sim, sleeper, state)``."""
    from dem_core.checkpoint import restore_checkpoint, save_checkpoint

    path = None if cache_dir is None else Path(cache_dir) / f"bed-{cfg.key()}.npz"

    def save(top_m):
        if path is not None:
            path.parent.mkdir(parents=True, exist_ok=True)
            save_checkpoint(sim, path, extra={"state": {k: v for k, v in state.items() if k != "cached"},
                                              "config": dataclasses.asdict(cfg), "top_m": top_m})

    if path is not None and path.is_file():
        from dem_core.checkpoint import load_checkpoint

        _, meta = load_checkpoint(path)
        top = float(meta["extra"]["top_m"])
        sim, mats = _new_sim(cfg, top)
        # its place and motion come from the checkpoint
        sleeper = _lay_sleeper(sim, cfg, mats, bed_top=cfg.depth_m)
        restore_checkpoint(sim, path)
        _set_ballast_friction(sim, mats, cfg, cfg.mu)
        state = dict(meta["extra"]["state"])
        # the measures may have changed since the bed was saved; its ratio has not
        state.update({k: v for k, v in bed_state(sim, cfg).items() if k != "unbalanced_ratio"})
        state["cached"] = True
        _say(progress, f"bed: reusing {path.name} ({state['particles']} particles)")
    else:
        sim, sleeper, state = build_bed(cfg, progress=progress)
        top = float(sim.hi[2])
        state["cached"] = False
        save(top)
    if not state.get("unbalanced_ratio", math.inf) <= cfg.max_ratio:
        state = settle_on(sim, cfg, state, progress=progress)
        save(top)
    return sim, sleeper, state


def bed_dt(sim, state: dict) -> float:
    """The bed's time step (s): the one it was settled with, at most 0.3 of
    the critical step of its lightest particle on its own spring (a sandy
    bed's grains; a bed cached before that was kept reads its stones')."""
    return min(float(state.get("dt_s") or math.inf), 0.3 * sim.critical_timestep())


def settle_on(sim, cfg: BedConfig, state: dict, *, progress: bool = False) -> dict:
    """Settling is resumable: a bed that stopped above the guard goes on from
    where it stopped (velocities and contacts kept, local damping on) for a
    quarter of ``cfg.settle_max_s``.  Returns the new state, with
    ``settle_resumed`` counting the resumptions; the caller saves it."""
    dt = bed_dt(sim, state)
    damping = sim.local_damping
    sim.local_damping = damping if damping > 0 else LOCAL_DAMPING
    ratio = _settle(sim, cfg, dt, 0.25 * cfg.settle_max_s, progress, "settling resumed")
    sim.local_damping = damping
    state = dict(state)
    state.update({k: v for k, v in bed_state(sim, cfg).items() if k != "unbalanced_ratio"})
    state["unbalanced_ratio"] = float(ratio)
    state["settle_resumed"] = int(state.get("settle_resumed", 0)) + 1
    return state
