"""A sphere-bed scenario as one file: the set-up and the state, rebuilt without the script.

A checkpoint (:mod:`dem_core.checkpoint`) holds the state but not the
set-up, so resuming needs the script that built the run.  A scenario file
is a checkpoint whose header also describes the set-up: the domain,
gravity, local damping, the materials, the walls (plane walls and a
force-driven box sleeper, whose force is stored as a table of ``(t, F)``
sampled over the time still to run) and the contact table (part of the
state).  :func:`load_scenario` rebuilds the same :class:`Simulation` from
the file alone, bit for bit in its state, which is what an exporter to
another engine needs (:mod:`dem_core.liggghts`).  Units SI.

Spheres only: clump templates are not described (a clump bed is resumed
from its checkpoint by the script that built it).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .checkpoint import load_checkpoint, save_checkpoint
from .errors import DemInputError
from .walls import BoxSleeper, PlaneWall

KIND = "dem_core-scenario"


def _wall_setup(w, t0: float, t1: float, n_samples: int) -> dict:
    if isinstance(w, BoxSleeper):
        if not w.force_driven:
            raise DemInputError("only a force-driven sleeper is described", key="sleeper")
        times = np.linspace(t0, t1, max(2, int(n_samples)))
        return {"kind": "sleeper", "center": [float(v) for v in w.center],
                "half_extents": [float(v) for v in w.half_extents], "material": w.material.name,
                "mass": float(w.mass), "include_weight": bool(w.include_weight),
                "force": [[float(t), float(f)] for t, f in zip(times, w.drive(times)[:, 2])]}
    if isinstance(w, PlaneWall):
        return {"kind": "plane", "point": [float(v) for v in np.asarray(w.point, float)],
                "normal": [float(v) for v in np.asarray(w.normal, float)], "material": w.material.name,
                "velocity": [float(v) for v in np.asarray(w.velocity, float)]}
    raise DemInputError(f"wall shape {type(w).__name__} is not described in scenario files", key="wall")


def save_scenario(sim, path, *, until_s: float, force_samples: int = 4001,
                  extra: dict | None = None) -> Path:
    """Write ``sim`` (spheres, plane walls, at most one force-driven sleeper)
    with its set-up to ``path`` (``.npz``, atomic).  The sleeper's force is
    sampled at ``force_samples`` times from now to ``until_s`` (s, the
    simulation clock); ``extra`` (JSON) is stored beside it."""
    if sim.n_clumps:
        raise DemInputError("scenario files hold sphere beds; this one has clumps", key="clumps")
    if not until_s > sim.time:
        raise DemInputError(f"must be after the current time {sim.time:.6g} s", key="until_s")
    setup = {"kind": KIND, "domain_min": [float(v) for v in sim.lo],
             "domain_max": [float(v) for v in sim.hi],
             "gravity": [float(v) for v in sim.gravity], "seed": int(sim.seed) if isinstance(
                 sim.seed, (int, np.integer)) else 0,
             "local_damping": float(sim.local_damping),
             "materials": [{"name": m.name, "density": float(m.density)} for m in sim.materials],
             "walls": [_wall_setup(w, float(sim.time), float(until_s), force_samples)
                       for w in sim.walls],
             "until_s": float(until_s), "extra": extra or {}}
    return save_checkpoint(sim, path, extra={"scenario": setup})


def load_scenario(path):
    """``(sim, setup)``: the :class:`Simulation` rebuilt from a scenario file
    and its set-up dictionary (``until_s``, ``extra``, ...)."""
    from .simulation import Simulation

    arrays, meta = load_checkpoint(path)
    setup = (meta.get("extra") or {}).get("scenario")
    if not setup or setup.get("kind") != KIND:
        raise DemInputError(f"{path}: a checkpoint without a scenario set-up", key="scenario")
    sim = Simulation(setup["domain_min"], setup["domain_max"], gravity=setup["gravity"],
                     seed=setup["seed"], local_damping=setup["local_damping"])
    mats = {m["name"]: sim.add_material(m["name"], m["density"]) for m in setup["materials"]}
    table = np.asarray(arrays["contact_table"], dtype=float)
    if table.shape != sim.table.shape:
        raise DemInputError(f"{path}: contact table of shape {table.shape}, this dem_core's is "
                            f"{sim.table.shape} (another layout or material count)", key="scenario")
    sim.table[...] = table
    mat_ids = np.asarray(arrays["sphere_mat"])
    x, r = np.asarray(arrays["sphere_x"]), np.asarray(arrays["sphere_r"])
    # in runs of one material, so that the spheres keep their order
    cuts = np.flatnonzero(np.diff(mat_ids)) + 1
    for lo, hi in zip(np.r_[0, cuts], np.r_[cuts, len(r)]):
        if hi > lo:
            sim.add_spheres(x[lo:hi], r[lo:hi], material=sim.materials[int(mat_ids[lo])])
    for w in setup["walls"]:
        if w["kind"] == "plane":
            sim.add_wall(PlaneWall(w["point"], w["normal"], mats[w["material"]], velocity=w["velocity"]))
        else:
            sim.add_sleeper(BoxSleeper(w["center"], w["half_extents"], mats[w["material"]],
                                       mass=w["mass"], force=w["force"],
                                       include_weight=w["include_weight"]))
    sim.load_state_arrays(arrays)
    return sim, setup


class ScenarioRecorder:
    """Writes the scenario at the start of a loading run (the ``start(sim)``
    / ``finish(sim)`` hook of :class:`dem_core.output.ContactSnapshots`):
    ``duration_s`` of the run still to come."""

    def __init__(self, path, duration_s: float, extra: dict | None = None):
        self.path, self.duration_s, self.extra = Path(path), float(duration_s), extra

    def start(self, sim) -> None:
        save_scenario(sim, self.path, until_s=float(sim.time) + self.duration_s, extra=self.extra)

    def finish(self, sim) -> None:
        pass


class Hooks:
    """Several start/finish hooks as one."""

    def __init__(self, *hooks):
        self.hooks = [h for h in hooks if h is not None]

    def start(self, sim) -> None:
        for h in self.hooks:
            h.start(sim)

    def finish(self, sim) -> None:
        for h in self.hooks:
            h.finish(sim)
