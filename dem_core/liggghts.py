"""The same scenario as a LIGGGHTS input deck, and its dumps read back.

:func:`write_deck` turns a :class:`~dem_core.Simulation` of spheres (its
particles as they are now, its walls, its contact laws and, where there is
one, a force-driven :class:`~dem_core.BoxSleeper`) into a LIGGGHTS-PUBLIC 3.x
deck; :func:`read_run` reads what the deck wrote into arrays on dem_core's
conventions.  SI units on both sides (LIGGGHTS ``units si``).

How each piece maps
-------------------
* **Spheres**: ``atom_style granular``, ``read_data`` with diameter, density,
  position and velocity.  An atom type is a (material, radius) class, so that
  a law given by a modulus (Eqs. 13-14, ``k_n = pi r^2 E_c / (R_A + R_B)``)
  is exact per type pair; more radius classes than ``max_types`` are binned
  (the radius of a bin is its mean; the deck says so).
* **Contact law** (Eqs. 8-12, the linear sub-models only; any other law is
  refused with the pair named): ``pair_style gran model hooke/stiffness
  tangential history`` with per-type-pair ``kn``, ``kt``,
  ``coefficientFriction``.  hooke/stiffness damps with ``F = gamma m_eff v``
  (``gamma`` in 1/s); dem_core's dashpots are ``2 beta sqrt(m_c k) v``
  (Eqs. 11-12), so ``gamma_n = 2 beta_n sqrt(k_n / m_c)`` and ``gamma_t =
  2 beta_s sqrt(k_s / m_c)`` per type pair, exact because a type has one
  radius and density (``m_c = m_A m_B / (m_A + m_B)``, ``m_A`` against a
  wall, in both codes).  Rolling resistance
  (``mu_r > 0``): ``rolling_friction epsd2``, whose spring ``k_r = k_t
  R_eff^2`` and limit ``mu_r R_eff F_n`` are dem_core's elastic-plastic
  rolling spring with factor 1.
* **Walls**: axis-aligned :class:`~dem_core.PlaneWall` ->
  ``fix wall/gran ... primitive`` planes (LIGGGHTS planes act on both sides;
  dem_core's on one).  Other wall shapes are refused with the shape named.
* **Sleeper**: the box as an STL mesh (``fix mesh/surface/stress``,
  which measures the particles' force on it) moved by ``fix move/mesh
  linear/variable`` at the vertical velocity of a stand-in atom of the
  sleeper's mass that sits far from the bed and carries the sleeper's
  equation of motion, ``M dv/dt = F(t) + F_c,z (+ M g_z)``:
  ``fix addforce`` gives it ``F(t) + F_c,z`` (the weight through gravity),
  ``fix nve/sphere`` integrates it.  The mesh force lags by one step.
  ``F(t)`` is written per chunk of ``chunk_steps`` steps (a file-style
  variable advanced between runs), the value at the chunk's middle.
* **Local damping** (PFC) has no LIGGGHTS counterpart: a simulation with
  ``local_damping > 0`` is refused unless ``allow_local_damping``.
* **Clumps**: refused.  LIGGGHTS-PUBLIC's ``fix multisphere`` builds its
  bodies from particle templates at insertion and cannot read a settled
  clump bed; LAMMPS's ``fix rigid/small`` over molecule ids with
  ``pair_style granular`` (``hooke`` normal, ``linear_history`` tangential)
  is the target that can.

Output of the deck: ``sleeper.txt`` (time s, sleeper centre z m, its
vertical velocity m/s, the particles' vertical force on it N) every
``sample_steps`` steps, and ``particles_*.dump`` (``id type x y z vx vy vz
omegax omegay omegaz radius``) every ``dump_steps`` steps.

Contacts (``contact_steps``): ``compute pair/gran/local`` and ``compute
wall/gran/local`` with ``dump local`` write ``contacts_*.dump`` (particle
pairs) and ``sleeper_contacts_*.dump`` (particles on the sleeper mesh) at
the particle dumps' steps: the two ids, the normal and tangential force on
the first, the tangential spring's elongation (``history``, m) and the
overlap.  LIGGGHTS 3.8 reports mesh walls only, so contacts with the plane
walls (base, sides) are not in the dumps.  :func:`read_run` gives each
frame its contact list on dem_core's conventions (sphere indices from 0, the
sleeper as boundary ``-1 - b``) and :func:`frame_energies` the stored
energies of a frame (Eqs. 17-19 and the gravitational term), from which the
same energy balance as dem_core's (``dem_core.energy``) is drawn; the
dissipated part (dashpots and friction, Eqs. 20-23) has no dump and is left
as what the balance does not hold.
"""
from __future__ import annotations

import json
import math
import os
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np

from ._files import write_bytes
from .errors import DemInputError
from .contact import contact_stiffness
from .laws import registry
from .walls import BoxSleeper, PlaneWall

DECK = "in.dem"
PAIR_DUMP = "contacts_*.dump"
WALL_DUMP = "sleeper_contacts_*.dump"
# compute pair/gran/local writes its columns in this order whatever the order of the
# keywords: id (3: two ids and a periodic flag, or mesh, triangle and particle for a wall),
# force_normal (3), force_tangential (3), history (3, the tangential spring), delta (1)
_CONTACT_KEYWORDS = "id force_normal force_tangential history delta"
_CONTACT_COLUMNS = 13
DATA = "bed.data"
FORCE = "force.txt"
MESH = "sleeper.stl"
SLEEPER_LOG = "sleeper.txt"
META = "deck.json"

_AXES = "xyz"


def _mass(sim, cls) -> float:
    """Mass (kg) of a sphere of a (material id, radius) class."""
    return sim.materials[cls[0]].density * 4.0 / 3.0 * math.pi * cls[1] ** 3


def _types(sim, max_types: int):
    """Atom type (1-based) of each sphere, and per type (material id, radius m).

    One type per (material, radius) while they number at most ``max_types``;
    beyond that each material's radii are binned by quantile into an equal
    share of the types (the bin's radius is its members' mean)."""
    r, mat = sim.radii, sim.material_ids
    types = np.zeros(len(r), dtype=int)
    mats = np.unique(mat)
    exact = sum(len(np.unique(r[mat == m])) for m in mats) <= max_types
    nbins = max(1, max_types // max(1, len(mats)))
    classes = []
    for m in mats:
        sel = np.nonzero(mat == m)[0]
        if exact:
            groups = [(float(rad), sel[r[sel] == rad]) for rad in np.unique(r[sel])]
        else:
            edges = np.quantile(r[sel], np.linspace(0.0, 1.0, nbins + 1))
            k = np.clip(np.searchsorted(edges, r[sel], side="right") - 1, 0, nbins - 1)
            groups = [(float(np.mean(r[sel[k == b]])) if np.any(k == b) else 0.0, sel[k == b])
                      for b in range(nbins)]
        for rad, members in groups:
            if len(members):
                classes.append((int(m), rad))
                types[members] = len(classes)
    return types, classes, not exact


# the sub-models hooke/stiffness with tangential history and epsd2 reproduce
_DECK_MODELS = {"normal": ("linear", "linear_modulus"), "tangential": ("linear", "linear_ratio"),
                "damping": ("critical_ratio",), "rolling": ("none", "elastic_plastic")}


def _law(sim, ma, mb) -> dict:
    """The law between materials ``ma`` and ``mb`` by sub-model
    (:func:`dem_core.laws.registry.describe`); laws the deck cannot write
    are refused with the pair named."""
    law = registry.describe(sim.table[ma, mb])
    for kind, models in _DECK_MODELS.items():
        if law[kind]["model"] not in models:
            raise DemInputError(
                f"{kind} sub-model {law[kind]['model']!r} between {sim.materials[ma].name!r} and "
                f"{sim.materials[mb].name!r}: the deck writes the linear law only", key="contact law")
    return law


def _pair(sim, ma, mb, ra, rb):
    """(kn, ks) of the law between materials ma, mb for radii ra and rb (rb = 0:
    a wall), Eqs. 13-14 for laws given by a modulus."""
    kn, ks = contact_stiffness(sim.table, ma, mb, np.array([float(ra)]), np.array([float(rb)]), 0.0)
    return float(kn[0]), float(ks[0])


def _box_stl(center, half) -> str:
    c, h = np.asarray(center, float), np.asarray(half, float)
    corners = np.array([[c[0] + sx * h[0], c[1] + sy * h[1], c[2] + sz * h[2]]
                        for sz in (-1, 1) for sy in (-1, 1) for sx in (-1, 1)])
    quads = [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)]
    out = ["solid sleeper"]
    for q in quads:
        for tri in ((q[0], q[1], q[2]), (q[0], q[2], q[3])):
            p = corners[list(tri)]
            n = np.cross(p[1] - p[0], p[2] - p[0])
            n /= np.linalg.norm(n)
            out.append(f"  facet normal {n[0]:.9g} {n[1]:.9g} {n[2]:.9g}")
            out.append("    outer loop")
            out += [f"      vertex {v[0]:.17g} {v[1]:.17g} {v[2]:.17g}" for v in p]
            out.append("    endloop")
            out.append("  endfacet")
    out.append("endsolid sleeper")
    return "\n".join(out) + "\n"


def write_deck(sim, directory, *, time_s: float, dt: float | None = None, chunk_steps: int = 50,
               sample_steps: int = 50, dump_steps: int | None = None, max_types: int = 12,
               allow_local_damping: bool = False, skin: float | None = None,
               probe_ids=None, presettle_s: float = 0.0, contact_steps: int | None = None) -> Path:
    """Write ``sim`` as a LIGGGHTS deck into ``directory`` (created).

    ``time_s`` simulated seconds after the current state, at time step ``dt``
    (s; default ``sim.dt`` or 0.3 x the critical step).  The particles are
    dumped every ``dump_steps`` steps (default: at the start and the end).
    ``probe_ids`` (0-based sphere indices, e.g. the grains at an
    accelerometer's depth) adds their mass-weighted mean vertical velocity
    (m/s) as a last column of ``sleeper.txt``.  ``presettle_s`` (s) first
    holds the sleeper's present force that long: a data file carries no
    contact history (the shear springs start at zero), so the bed settles
    again under the present load before the history starts; the run's clock
    and the sleeper's reference position then start after it.
    ``contact_steps`` dumps the contacts and the particles every that many
    steps (rounded up to whole chunks; the presettling is lengthened to a
    whole number of them, so that a frame falls on the load start).  Returns the deck
    path.  Run it with ``liggghts -in in.dem`` (or under ``mpirun -np N``) in
    that folder.  Refuses (:class:`DemInputError`) what it cannot map.
    """
    if sim.n_clumps:
        raise DemInputError(
            "clumps cannot go to LIGGGHTS-PUBLIC (fix multisphere cannot read a settled clump "
            "bed); export spheres, or target LAMMPS fix rigid/small", key="clumps")
    if sim.local_damping > 0 and not allow_local_damping:
        raise DemInputError(
            f"local damping {sim.local_damping} has no LIGGGHTS counterpart; set it to 0 "
            "for the exported run", key="local_damping")
    if not (time_s > 0 and math.isfinite(time_s)):
        raise DemInputError("must be a positive number of seconds", key="time_s")
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    for pattern in ("particles_*.dump", PAIR_DUMP, WALL_DUMP, SLEEPER_LOG, "log.liggghts"):
        for stale in out.glob(pattern):  # a previous run's output would be read as this one's
            stale.unlink()
    dt = float(dt or sim.dt or 0.3 * sim.critical_timestep())
    nsteps = int(math.ceil(time_s / dt))
    chunk_steps = max(1, int(chunk_steps))
    nchunks = int(math.ceil(nsteps / chunk_steps))
    npre = int(math.ceil(max(0.0, float(presettle_s)) / (chunk_steps * dt)))
    if contact_steps:
        per = max(1, int(math.ceil(int(contact_steps) / chunk_steps)))
        contact_steps = per * chunk_steps
        npre = int(math.ceil(npre / per)) * per
        nchunks = int(math.ceil(nchunks / per)) * per  # a last frame at the run's end
    notes = []

    types, classes, binned = _types(sim, max_types)
    if binned:
        notes.append(f"radii binned into {len(classes)} atom types (Eq. 13 stiffness per bin mean)")
    planes, sleeper = [], None
    for w in sim.walls:
        if isinstance(w, BoxSleeper):
            if sleeper is not None:
                raise DemInputError("more than one sleeper", key="sleeper")
            if not w.force_driven:
                raise DemInputError("only a force-driven sleeper is exported", key="sleeper")
            sleeper = w
        elif isinstance(w, PlaneWall):
            n = np.asarray(w.normal, float)
            n = n / np.linalg.norm(n)
            axis = int(np.argmax(np.abs(n)))
            if abs(abs(n[axis]) - 1.0) > 1e-12:
                raise DemInputError(f"plane wall with normal {tuple(n)} is not axis-aligned; "
                                    "only axis-aligned planes map to LIGGGHTS primitives", key="wall")
            planes.append((axis, float(np.asarray(w.point, float)[axis]), w.material.id, np.any(
                np.asarray(w.velocity, float) != 0)))
        else:
            raise DemInputError(f"wall shape {type(w).__name__} has no LIGGGHTS export", key="wall")
    if any(p[3] for p in planes):
        raise DemInputError("moving plane walls are not exported", key="wall")

    # wall types after the particle types: one per wall material
    wall_mats = sorted({p[2] for p in planes} | ({sleeper.material.id} if sleeper else set()))
    wall_type = {m: len(classes) + 1 + k for k, m in enumerate(wall_mats)}
    ntypes = len(classes) + len(wall_mats)
    kn = np.zeros((ntypes, ntypes))
    ks = np.zeros_like(kn)
    mu = np.zeros_like(kn)
    mur = np.zeros_like(kn)
    gn = np.zeros_like(kn)
    gt = np.zeros_like(kn)
    for a in range(ntypes):
        for b in range(ntypes):
            pa = classes[a] if a < len(classes) else None
            pb = classes[b] if b < len(classes) else None
            if pa is None and pb is None:
                continue  # wall-wall: never in contact, any valid number
            if pa is None:
                pa, pb = pb, None
                ma, mb = pa[0], wall_mats[a - len(classes)]
            else:
                ma = pa[0]
                mb = pb[0] if pb is not None else wall_mats[b - len(classes)]
            law = _law(sim, ma, mb)
            k_n, k_s = _pair(sim, ma, mb, pa[1], pb[1] if pb is not None else 0.0)
            kn[a, b], ks[a, b] = k_n, k_s
            rolling_law = law["rolling"]
            mu[a, b], mur[a, b] = law["tangential"]["mu"], rolling_law.get("mu_r", 0.0)
            m_a = _mass(sim, pa)
            m_c = m_a if pb is None else m_a * _mass(sim, pb) / (m_a + _mass(sim, pb))
            gn[a, b] = 2.0 * law["damping"]["beta_n"] * math.sqrt(k_n / m_c)
            gt[a, b] = 2.0 * law["damping"]["beta_s"] * math.sqrt(k_s / m_c)
            factor = rolling_law.get("stiffness_factor", 1.0)
            if mur[a, b] > 0 and abs(factor - 1.0) > 1e-12:
                notes.append(f"types {a + 1}-{b + 1}: rolling stiffness factor "
                             f"{factor:g} becomes 1 (epsd2)")
    for a in range(len(classes), ntypes):
        for b in range(len(classes), ntypes):
            kn[a, b], ks[a, b], mu[a, b] = 1.0, 1.0, 0.0
    rolling = bool(np.any(mur > 0))

    # domain: the simulation box, with room above for the sleeper's stand-in atom
    lo, hi = sim.lo.copy(), sim.hi.copy()
    x, v, r = sim.positions, sim.velocities, sim.radii
    lo = np.minimum(lo, (x - r[:, None]).min(axis=0)) if len(r) else lo
    hi = np.maximum(hi, (x + r[:, None]).max(axis=0)) if len(r) else hi
    span = hi - lo
    dens = np.array([sim.materials[m].density for m in sim.material_ids])
    atoms = [f"{k + 1} {types[k]} {2 * r[k]:.17g} {dens[k]:.17g} {x[k, 0]:.17g} {x[k, 1]:.17g} "
             f"{x[k, 2]:.17g}" for k in range(len(r))]
    vels = [f"{k + 1} {v[k, 0]:.17g} {v[k, 1]:.17g} {v[k, 2]:.17g} 0 0 0" for k in range(len(r))]
    ghost_id = len(r) + 1
    meta = {"format": "dem_core-liggghts-deck", "version": 1, "dt_s": dt, "steps": (nchunks + npre) * chunk_steps,
            "presettle_steps": npre * chunk_steps,
            "chunk_steps": chunk_steps, "sample_steps": int(sample_steps),
            "n_spheres": int(len(r)), "types": [{"type": k + 1, "material": sim.materials[m].name, "radius_m": rad,
                       "density_kg_m3": float(sim.materials[m].density)}
                      for k, (m, rad) in enumerate(classes)],
            "kn_N_m": kn.tolist(), "kt_N_m": ks.tolist(), "gravity_m_s2": [float(g) for g in sim.gravity],
            "boundaries": [type(w).__name__ for w in sim.walls],
            "contact_steps": int(contact_steps or 0),
            "wall_types": {sim.materials[m].name: t for m, t in wall_type.items()},
            "start_time_s": float(sim.time), "notes": notes}
    if sleeper is not None:
        z_top = hi[2] + 2.0 * float(np.max(sleeper.half_extents))
        hi[2] = z_top + 0.5 * span[2]
        ghost_r = 0.25 * float(np.min(span[:2]))
        ghost_x = np.array([lo[0] + 0.5 * span[0], lo[1] + 0.5 * span[1], hi[2] - 1.5 * ghost_r])
        hi[2] = max(hi[2], ghost_x[2] + 2 * ghost_r)
        ghost_rho = sleeper.mass / (4.0 / 3.0 * math.pi * ghost_r ** 3)
        ntypes_all = ntypes + 1
        atoms.append(f"{ghost_id} {ntypes_all} {2 * ghost_r:.17g} {ghost_rho:.17g} "
                     f"{ghost_x[0]:.17g} {ghost_x[1]:.17g} {ghost_x[2]:.17g}")
        v0 = float(sleeper.velocity_now[2])
        vels.append(f"{ghost_id} 0 0 {v0:.17g} 0 0 0")
        centre = sleeper.position
        write_bytes(out / MESH, _box_stl(centre, sleeper.half_extents).encode())
        # the force of chunk c acts over steps [c, c+1) * chunk_steps: its middle value
        tm = sim.time + (np.arange(nchunks) + 0.5) * chunk_steps * dt
        force = np.r_[np.full(npre, sleeper.drive(np.array([sim.time]))[0, 2]), sleeper.drive(tm)[:, 2]]
        write_bytes(out / FORCE, ("\n".join(f"{f:.17g}" for f in force) + "\n").encode())
        meta.update({"sleeper": {"mass_kg": float(sleeper.mass), "z0_m": float(centre[2]),
                                 "centre_m": [float(c) for c in centre],
                                 "half_extents_m": [float(h) for h in sleeper.half_extents],
                                 "boundary": sim.walls.index(sleeper),
                                 "material": sleeper.material.name,
                                 "include_weight": bool(sleeper.include_weight),
                                 "ghost_id": ghost_id, "ghost_z0_m": float(ghost_x[2])}})
    else:
        ntypes_all = ntypes
    lo -= 1e-3 * span
    hi += 1e-3 * span
    data = ["dem_core bed exported for LIGGGHTS", "", f"{len(atoms)} atoms",
            f"{ntypes_all} atom types", ""]
    data += [f"{lo[d]:.17g} {hi[d]:.17g} {a}lo {a}hi" for d, a in enumerate(_AXES)]
    data += ["", "Atoms", ""] + atoms + ["", "Velocities", ""] + vels
    write_bytes(out / DATA, ("\n".join(data) + "\n").encode())

    def per_pair(name, arr, ghost_val):
        full = np.full((ntypes_all, ntypes_all), ghost_val)
        full[:ntypes, :ntypes] = arr
        vals = " ".join(f"{val:.17g}" for val in full.ravel())
        return f"fix m_{name} all property/global {name} peratomtypepair {ntypes_all} {vals}"

    skin = float(skin if skin is not None else 0.3 * (np.mean(r) if len(r) else 1e-3))
    grav = np.asarray(sim.gravity, float)
    gnorm = float(np.linalg.norm(grav))
    model = "pair_style gran model hooke/stiffness tangential history"
    wall_model = "model hooke/stiffness tangential history"
    if rolling:
        model += " rolling_friction epsd2"
        wall_model += " rolling_friction epsd2"
    L = ["# written by dem_core: see deck.json for the mapping and its notes",
         "atom_style granular", "atom_modify map array", "boundary f f f", "newton off",
         "communicate single vel yes", "units si", "processors * * 1",
         f"read_data {DATA}", f"neighbor {skin:.17g} bin", "neigh_modify delay 0",
         per_pair("kn", kn, 1.0), per_pair("kt", ks, 1.0),
         per_pair("gamman", gn, 0.0), per_pair("gammat", gt, 0.0),
         per_pair("coefficientFriction", mu, 0.0)]
    if rolling:
        L.append(per_pair("coefficientRollingFriction", mur, 0.0))
    L += [model, "pair_coeff * *", f"timestep {dt:.17g}",
          f"group bed id 1:{len(r)}" if len(r) else "group bed empty"]
    if gnorm > 0:
        L.append(f"fix grav bed gravity {gnorm:.17g} vector {grav[0] / gnorm:.17g} "
                 f"{grav[1] / gnorm:.17g} {grav[2] / gnorm:.17g}")
    for k, (axis, val, m, _) in enumerate(planes):
        L.append(f"fix wall{k} bed wall/gran {wall_model} primitive type {wall_type[m]} "
                 f"{_AXES[axis]}plane {val:.17g}")
    if sleeper is not None:
        st = wall_type[sleeper.material.id]
        L += [f"group ghost id {ghost_id}",
              f"neigh_modify exclude type {ntypes_all} {ntypes_all}",
              f"fix sleeper bed mesh/surface/stress file {MESH} type {st}",
              f"fix wsleeper bed wall/gran {wall_model} mesh n_meshes 1 meshes sleeper",
              f"variable F file {FORCE}",
              "variable fc equal f_sleeper[3]",
              "variable fpush equal v_F+v_fc",
              "fix push ghost addforce 0.0 0.0 v_fpush",
              f"variable vg equal vz[{ghost_id}]",
              "variable zero equal 0.0",
              "fix drive all move/mesh mesh sleeper linear/variable v_zero v_zero v_vg"]
        if sleeper.include_weight and gnorm > 0:
            L.append(f"fix gghost ghost gravity {gnorm:.17g} vector {grav[0] / gnorm:.17g} "
                     f"{grav[1] / gnorm:.17g} {grav[2] / gnorm:.17g}")
        L += [f"variable zs equal {meta['sleeper']['z0_m']:.17g}+z[{ghost_id}]-"
              f"{meta['sleeper']['ghost_z0_m']:.17g}",
              f"variable ts equal {sim.time:.17g}+(step-{npre * chunk_steps})*{dt:.17g}",
              ]
        cols, title = "${ts} ${zs} ${vg} ${fc}", "# t_s z_m vz_m_s fz_N"
        if probe_ids is not None and len(probe_ids):
            ids = " ".join(str(int(k) + 1) for k in np.asarray(probe_ids).ravel())
            L += [f"group probe id {ids}", "variable vp equal vcm(probe,z)"]
            cols, title = cols + " ${vp}", title + " vz_probe_m_s"
            meta["sleeper"]["probe_ids"] = [int(k) for k in np.asarray(probe_ids).ravel()]
        L.append(f"fix log all print {int(sample_steps)} \"{cols}\" file {SLEEPER_LOG} "
                 f"screen no title \"{title}\"")
    L.append("fix integr all nve/sphere")
    every = int(contact_steps or dump_steps or (nchunks + npre) * chunk_steps)
    if every > 0:
        # 12 digits, not the default 6: overlaps (~1e-7 m) are differences of positions
        L += [f"dump parts bed custom {every} particles_*.dump id type x y z vx vy vz "
              "omegax omegay omegaz radius",
              "dump_modify parts sort id format \"%d %d" + " %.12g" * 10 + "\""]
    if contact_steps:
        cols = " ".join(f"c_{{c}}[{k}]" for k in range(1, _CONTACT_COLUMNS + 1))
        fmt = "format \"" + " ".join(["%.12g"] * _CONTACT_COLUMNS) + "\""
        L += [f"compute pairs bed pair/gran/local {_CONTACT_KEYWORDS}",
              f"dump pairs bed local {every} {PAIR_DUMP} " + cols.format(c="pairs"),
              f"dump_modify pairs {fmt}"]
        if sleeper is not None:
            L += [f"compute onsleeper bed wall/gran/local {_CONTACT_KEYWORDS}",
                  f"dump onsleeper bed local {every} {WALL_DUMP} " + cols.format(c="onsleeper"),
                  f"dump_modify onsleeper {fmt}"]
    L += ["thermo_style custom step atoms ke", f"thermo {max(1, (nchunks + npre) * chunk_steps // 20)}"]
    if sleeper is not None:
        L += ["label chunk", f"run {chunk_steps} pre no post no", "next F", "jump SELF chunk"]
        L.insert(L.index("label chunk"), "run 0")
    else:
        L.append(f"run {nchunks * chunk_steps}")
    write_bytes(out / DECK, ("\n".join(L) + "\n").encode())
    write_bytes(out / META, json.dumps(meta, indent=2).encode())
    return out / DECK


def _read_dump_frames(path: Path):
    lines = path.read_text().splitlines()
    step = int(lines[1])
    n = int(lines[3])
    header = lines[8].split()[2:]
    rows = np.array([[float(v) for v in s.split()] for s in lines[9:9 + n]])
    return step, dict(zip(header, rows.T)) if n else {h: np.zeros(0) for h in header}


def _dumps_by_step(directory: Path, pattern: str) -> dict:
    return {int(re.findall(r"\d+", p.stem)[-1]): p for p in directory.glob(pattern)}


def _local_rows(path: Path) -> np.ndarray:
    """The entries of one ``dump local`` file as an (n, columns) array."""
    lines = path.read_text().splitlines()
    n = int(lines[3])
    if n == 0:
        return np.zeros((0, _CONTACT_COLUMNS))
    return np.array([[float(v) for v in s.split()] for s in lines[9:9 + n]]).reshape(n, -1)


def _box_closest_point(x, centre, half):
    return np.clip(x, np.asarray(centre) - half, np.asarray(centre) + half)


def _frame_contacts(pairs, walls, frame, meta, sleeper_centre):
    """One frame's contacts on dem_core's conventions (:func:`dem_core.output.contact_snapshot`):
    ``i``, ``j`` (0-based; the sleeper ``-1 - b``), ``point`` (m), ``normal_force``,
    ``shear_force`` (N, on ``i``), ``shear_displacement`` (m, the tangential
    spring) and ``overlap`` (m); the pair's point sits in the overlap's middle on
    the line of centres, the sleeper's is the closest point of the box."""
    index = {int(k): n for n, k in enumerate(frame["id"])}
    x, r = frame["positions"], frame["radii"]

    def rows(a):
        return (a[:, 3:6], a[:, 6:9], a[:, 9:12], a[:, 12])

    i = np.array([index[int(k)] for k in pairs[:, 0]], dtype=np.int64)
    j = np.array([index[int(k)] for k in pairs[:, 1]], dtype=np.int64)
    fn, fs, xi, delta = rows(pairs)
    d = x[j] - x[i]
    n = d / np.maximum(np.linalg.norm(d, axis=1), 1e-300)[:, None]
    point = x[i] + (r[i] - 0.5 * delta)[:, None] * n
    if len(walls):
        b = int(meta["sleeper"]["boundary"])
        iw = np.array([index[int(k)] for k in walls[:, 2]], dtype=np.int64)
        wfn, wfs, wxi, wdelta = rows(walls)
        half = np.asarray(meta["sleeper"]["half_extents_m"])
        wpoint = _box_closest_point(x[iw], sleeper_centre, half)
        i, j = np.r_[i, iw], np.r_[j, np.full(len(iw), -1 - b, dtype=np.int64)]
        fn, fs, xi = np.vstack([fn, wfn]), np.vstack([fs, wfs]), np.vstack([xi, wxi])
        delta, point = np.r_[delta, wdelta], np.vstack([point, wpoint])
    return {"i": i, "j": j, "point": point.reshape(-1, 3), "normal_force": fn.reshape(-1, 3),
            "shear_force": fs.reshape(-1, 3), "shear_displacement": xi.reshape(-1, 3),
            "overlap": np.asarray(delta, float)}


def frame_energies(frame: dict, meta: dict) -> dict:
    """Stored energies (J) of one frame of :func:`read_run`, on dem_core's
    definitions (:mod:`dem_core.energy`): ``kinetic`` (Eqs. 18-19, ``m v^2/2 +
    I w^2/2`` with ``I = 2 m r^2 / 5``), ``gravitational`` (``-sum m g . x``)
    and, where the frame has its contacts, ``strain`` (Eq. 17 for the linear
    law: ``k_n delta^2 / 2 + k_t |xi|^2 / 2`` per contact, ``xi`` the
    tangential spring's elongation, ``k`` of the contact's type pair; the
    plane walls' contacts are not dumped and not counted)."""
    ptype = frame["type"].astype(int) - 1
    rho = np.array([t["density_kg_m3"] for t in meta["types"]])[ptype]
    r = frame["radii"]
    m = rho * 4.0 / 3.0 * math.pi * r ** 3
    v, w = frame["velocities"], frame.get("omega", np.zeros_like(frame["velocities"]))
    out = {"kinetic": float(0.5 * np.sum(m * np.sum(v * v, axis=1))
                            + 0.5 * np.sum(0.4 * m * r ** 2 * np.sum(w * w, axis=1))),
           "gravitational": float(-np.sum(m * (frame["positions"] @ np.asarray(meta["gravity_m_s2"]))))}
    c = frame.get("contacts")
    if c is not None:
        kn, kt = np.asarray(meta["kn_N_m"]), np.asarray(meta["kt_N_m"])
        a = ptype[c["i"]]
        wall_type = meta["wall_types"].get(meta.get("sleeper", {}).get("material", ""), 0) - 1
        b = np.where(c["j"] >= 0, ptype[np.maximum(c["j"], 0)], wall_type)
        out["strain"] = float(0.5 * np.sum(kn[a, b] * c["overlap"] ** 2)
                              + 0.5 * np.sum(kt[a, b] * np.sum(c["shear_displacement"] ** 2, axis=1)))
    return out


def read_run(directory) -> dict:
    """What a deck written by :func:`write_deck` left in ``directory``.

    Returns ``sleeper``: arrays ``time_s``, ``z_m`` (centre), ``vz_m_s``,
    ``contact_force_N`` (particles on the sleeper, +z up),
    ``displacement_m`` (centre minus its start, or minus its place after
    the presettling, +z up) and, with probes,
    ``probe_vz_m_s``; ``frames``: per
    particle dump (sorted by step) ``step``, ``time_s``, ``id``,
    ``positions`` (n, 3), ``velocities`` (n, 3), ``radii``; ``meta``.
    """
    d = Path(directory)
    meta_path = d / META
    if not meta_path.is_file():
        raise DemInputError(f"{d}: no deck.json, not a deck written by dem_core", key="deck")
    meta = json.loads(meta_path.read_text())
    res = {"meta": meta, "frames": []}
    log = d / SLEEPER_LOG
    if "sleeper" in meta:
        if not log.is_file():
            raise DemInputError(f"{d}: no sleeper.txt, the deck has not been run", key="deck")
        vals = np.loadtxt(log, comments="#", ndmin=2)
        if vals.size == 0:
            raise DemInputError(f"{log}: empty, the run stopped before its first sample",
                                key="deck")
        vals = vals[vals[:, 0] >= meta["start_time_s"] - 0.5 * meta["dt_s"]]  # after the presettling
        if not len(vals):
            raise DemInputError(f"{log}: the run stopped before the load history", key="deck")
        z_ref = vals[0, 1] if meta.get("presettle_steps") else meta["sleeper"]["z0_m"]
        res["sleeper"] = {"time_s": vals[:, 0], "z_m": vals[:, 1], "vz_m_s": vals[:, 2],
                          "contact_force_N": vals[:, 3], "displacement_m": vals[:, 1] - z_ref}
        if vals.shape[1] > 4:
            res["sleeper"]["probe_vz_m_s"] = vals[:, 4]
    pair_dumps, wall_dumps = _dumps_by_step(d, PAIR_DUMP), _dumps_by_step(d, WALL_DUMP)
    t_shift = meta.get("presettle_steps", 0) * meta["dt_s"]
    for step, p in sorted(_dumps_by_step(d, "particles_*.dump").items()):
        step, cols = _read_dump_frames(p)
        order = np.argsort(cols["id"])
        frame = {
            "step": step, "time_s": meta["start_time_s"] + step * meta["dt_s"] - t_shift,
            "id": cols["id"][order].astype(int), "type": cols["type"][order].astype(int),
            "positions": np.stack([cols["x"], cols["y"], cols["z"]], axis=1)[order],
            "velocities": np.stack([cols["vx"], cols["vy"], cols["vz"]], axis=1)[order],
            "radii": cols["radius"][order]}
        if "omegax" in cols:
            frame["omega"] = np.stack([cols["omegax"], cols["omegay"], cols["omegaz"]], axis=1)[order]
        if step in pair_dumps:
            centre = None
            if "sleeper" in meta:
                s = res["sleeper"]
                centre = np.array(meta["sleeper"]["centre_m"], float)
                centre[2] = np.interp(frame["time_s"], s["time_s"], s["z_m"])
            walls = _local_rows(wall_dumps[step]) if step in wall_dumps else np.zeros((0, _CONTACT_COLUMNS))
            frame["contacts"] = _frame_contacts(_local_rows(pair_dumps[step]), walls, frame, meta,
                                                centre)
            frame["sleeper_centre_m"] = centre
        res["frames"].append(frame)
    return res


_LOOP = re.compile(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps")


def find_liggghts() -> str | None:
    """Path of the LIGGGHTS executable (Debian's ``liggghts``), or None."""
    return shutil.which("liggghts") or shutil.which("lmp_liggghts")


def run_deck(directory, *, ranks: int = 1, executable: str | None = None,
             timeout_s: float | None = None) -> dict:
    """Run the deck in ``directory`` with LIGGGHTS on ``ranks`` MPI ranks
    (``mpirun -np``); returns ``loop_s`` (summed loop time of every run, s),
    ``steps`` and ``ranks``.  A failed run raises :class:`DemInputError`
    with the last lines of the log."""
    d = Path(directory)
    exe = executable or find_liggghts()
    if exe is None:
        raise DemInputError("LIGGGHTS not found (Debian package liggghts)", key="liggghts")
    # (-screen none crashes LIGGGHTS 3.8 at exit, before fix print is flushed)
    cmd = [exe, "-in", DECK, "-log", "log.liggghts", "-nocite"]
    mpirun = shutil.which("mpirun")
    if ranks > 1 and mpirun is None:
        raise DemInputError("mpirun not found: cannot run on several ranks", key="ranks")
    if mpirun:
        cmd = [mpirun, "--allow-run-as-root", "--oversubscribe", "-np", str(int(ranks))] + cmd
    env = dict(os.environ, OMP_NUM_THREADS="1")
    proc = subprocess.run(cmd, cwd=d, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                          env=env, timeout=timeout_s)
    log = (d / "log.liggghts").read_text(errors="replace") if (d / "log.liggghts").is_file() else ""
    loops = _LOOP.findall(log)
    if proc.returncode != 0 or not loops:
        tail = " | ".join((log + proc.stderr).strip().splitlines()[-4:])
        raise DemInputError(f"LIGGGHTS failed in {d} (exit {proc.returncode}): {tail}", key="liggghts")
    return {"loop_s": sum(float(x[0]) for x in loops), "steps": sum(int(x[2]) for x in loops),
            "ranks": int(loops[-1][1])}
