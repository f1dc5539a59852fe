"""The :class:`Simulation`: state in plain numpy arrays, physics in kernels.

See the package docstring (``help(dem_core)``) for the model and units.
"""
from __future__ import annotations

import math
import sys
import time as _time

import numba
import numpy as np

from .clumps import ClumpTemplate
from .contact import E_LOCAL, NHIST, TIMESTEP_OVERLAP, contact_stiffness
from .energy import EnergyTracker, strain_energy
from .errors import DemInputError
from .laws import registry
from .laws.base import SET_BY_MIXING, SET_BY_USER
from .materials import LAW_DEFINED, LAW_NCOL, Material
from .quaternion import quat_mul, random_quaternions
from .neighbors import wall_candidates
from .stepper import compute_forces, rebuild, run_steps
from .walls import BoxSleeper, Wall

_SPHERE_KEYS = ("x", "v", "w", "f", "t", "fd", "td", "r", "mat", "me", "inv_m", "inv_i",
                "body", "x_ref", "eacc")
_CLUMP_KEYS = ("cx", "cv", "cq", "cL", "cf", "ct", "cfd", "ctd", "cm", "inv_cm", "inv_ip",
               "c_start", "c_members", "local", "c_eloc")
_BND_KEYS = ("type", "par", "vel", "mat", "mode", "mass", "weight", "track", "force", "work",
             "ext", "whist", "wforce", "wfn")
#: neighbour arrays that are state (saved, restored); the kernels also get the
#: wall candidates, derived from ``x_ref`` and rebuilt on restore
_NB_STATE_KEYS = ("start", "j", "hist", "pf", "ptj", "pfn", "tr_start", "tr_k")
_NB_KEYS = _NB_STATE_KEYS + ("wc_start", "wc_b")

_INT = np.int64

#: below this many spheres the kernels run on one thread: launching parallel
#: regions costs more than it saves for small systems
PARALLEL_MIN_SPHERES = 4000


def _empty_spheres():
    z3 = np.zeros((0, 3))
    return {"x": z3, "v": z3.copy(), "w": z3.copy(), "f": z3.copy(), "t": z3.copy(),
            "fd": z3.copy(), "td": z3.copy(), "r": np.zeros(0), "mat": np.zeros(0, _INT),
            "me": np.zeros(0), "inv_m": np.zeros(0), "inv_i": np.zeros(0),
            "body": np.zeros(0, _INT), "x_ref": z3.copy(), "eacc": np.zeros((0, 4))}


def _empty_clumps():
    z3 = np.zeros((0, 3))
    return {"cx": z3, "cv": z3.copy(), "cq": np.zeros((0, 4)), "cL": z3.copy(), "cf": z3.copy(),
            "ct": z3.copy(), "cfd": z3.copy(), "ctd": z3.copy(), "cm": np.zeros(0),
            "inv_cm": np.zeros(0), "inv_ip": z3.copy(), "c_start": np.zeros(1, _INT),
            "c_members": np.zeros(0, _INT), "local": z3.copy(), "c_eloc": np.zeros(0)}


def _empty_boundaries(n):
    return {"type": np.zeros(0, _INT), "par": np.zeros((0, 16)), "vel": np.zeros((0, 3)),
            "mat": np.zeros(0, _INT), "mode": np.zeros(0, _INT), "mass": np.zeros(0),
            "weight": np.zeros(0), "track": np.zeros(0, _INT), "force": np.zeros((0, 3)),
            "work": np.zeros(0), "ext": np.zeros((0, 3)), "whist": np.zeros((n, 0, NHIST)),
            "wforce": np.zeros((n, 0, 3)), "wfn": np.zeros((n, 0))}


def _empty_nb(n):
    return {"start": np.zeros(n + 1, _INT), "j": np.zeros(0, _INT), "hist": np.zeros((0, NHIST)),
            "pf": np.zeros((0, 3)), "ptj": np.zeros((0, 3)),
            "pfn": np.zeros(0), "tr_start": np.zeros(n + 1, _INT), "tr_k": np.zeros(0, _INT),
            "wc_start": np.zeros(n + 1, _INT), "wc_b": np.zeros(0, _INT)}


def _as_points(a, key):
    arr = np.asarray(a, dtype=float)
    if arr.ndim == 1 and arr.shape[0] == 3:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != 3 or not np.all(np.isfinite(arr)):
        raise DemInputError("must be an (n, 3) array of finite numbers", key=key)
    return np.ascontiguousarray(arr)


class Simulation:
    """A DEM simulation of spheres and clumps between walls.

    Parameters
    ----------
    domain_min, domain_max : 3-vectors
        Box (m) used for the cell lists; particles outside still interact
        (they are binned in the border cells) but slowly.
    gravity : 3-vector
        Gravitational acceleration (m/s^2).
    seed : int
        Seed of :attr:`rng` (random orientations, packing helpers).
    skin : float, optional
        Verlet skin (m); default 0.3 x the mean sphere radius at the first
        build.
    local_damping : float
        PFC local damping coefficient ``alpha`` (0 = off, 0.7 typical for
        quasi-static settling): ``F_d = -alpha |F| sign(v)`` per component.
    threads : int, optional
        Threads for the kernels.  Default: ``numba.get_num_threads()`` when
        there are at least ``PARALLEL_MIN_SPHERES`` spheres, else 1.  Results
        do not depend on it beyond round-off (in practice they are identical).
    """

    def __init__(self, domain_min, domain_max, gravity=(0.0, 0.0, -9.81), seed=0,
                 skin=None, local_damping=0.0, threads=None):
        self.lo = np.asarray(domain_min, dtype=float).reshape(3).copy()
        self.hi = np.asarray(domain_max, dtype=float).reshape(3).copy()
        if not np.all(self.hi > self.lo):
            raise DemInputError("domain_max must exceed domain_min in x, y and z", key="domain")
        self.gravity = np.asarray(gravity, dtype=float).reshape(3).copy()
        self.seed = seed
        self.rng = np.random.default_rng(seed)
        if skin is not None and not skin > 0:
            raise DemInputError("must be positive", key="skin")
        self.skin = None if skin is None else float(skin)
        if not 0.0 <= local_damping < 1.0:
            raise DemInputError("must be in [0, 1)", key="local_damping")
        self.local_damping = float(local_damping)
        if threads is not None and not (1 <= int(threads) <= numba.config.NUMBA_NUM_THREADS):
            raise DemInputError(f"must be between 1 and {numba.config.NUMBA_NUM_THREADS}",
                                key="threads")
        self.threads = None if threads is None else int(threads)
        self.materials: list[Material] = []
        self.table = np.zeros((0, 0, LAW_NCOL))
        self._unmixed = {}              # (a, b) -> why no default law
        self.walls: list[Wall] = []
        self.templates: list[ClumpTemplate] = []
        self._s = _empty_spheres()
        self._c = _empty_clumps()
        self._b = _empty_boundaries(0)
        self._nb = _empty_nb(0)
        self.time = 0.0
        self.step_count = 0
        self.dt = None
        self.n_rebuilds = 0
        self._primed = False
        self._fixes = []
        self.energy = EnergyTracker(self)

    # ------------------------------------------------------------------ setup
    def add_material(self, name, density=None) -> Material:
        """Register a material (``name``, ``density`` in kg/m^3) and return it."""
        if isinstance(name, Material):
            name, density = name.name, name.density
        if density is None or not (math.isfinite(density) and density > 0):
            raise DemInputError(f"density must be positive, got {density!r}", key="density")
        if any(m.name == name for m in self.materials):
            raise DemInputError(f"material {name!r} already defined", key="name")
        mat = Material(name=str(name), density=float(density), id=len(self.materials))
        self.materials.append(mat)
        n = len(self.materials)
        table = np.zeros((n, n, LAW_NCOL))
        table[: n - 1, : n - 1] = self.table
        self.table = table
        return mat

    def _mat(self, m) -> Material:
        if isinstance(m, str):
            for mm in self.materials:
                if mm.name == m:
                    return mm
            raise DemInputError(f"unknown material {m!r}", key="material")
        if not isinstance(m, Material) or not (0 <= m.id < len(self.materials)) \
                or self.materials[m.id] != m:
            raise DemInputError("not a material of this simulation", key="material")
        return m

    def set_contact(self, mat_a, mat_b, law=None, *, model: str = "linear", **kwargs):
        """Contact law between two materials (symmetric): a law object (e.g.
        :class:`ContactLaw`), or the keyword arguments of the registered law
        ``model`` (``dem_core.laws.registry.LAWS``; the class of each law
        file documents its keywords).  ``"linear"``, the default, takes
        ``kn, ks, mu, beta_n, beta_s, modulus, stiffness_ratio, mu_r,
        rolling_stiffness_factor`` (:class:`ContactLaw`).  Returns the law.

        Pairs of different materials not set here follow the default mixing
        rule from the two like-pair laws (:mod:`dem_core.laws.registry`:
        stiffnesses in series, geometric means of friction and restitution)
        until they are set explicitly."""
        a, b = self._mat(mat_a), self._mat(mat_b)
        if law is None:
            if model not in registry.LAWS:
                raise DemInputError(f"unknown contact law {model!r}; known: "
                                    f"{', '.join(sorted(registry.LAWS))}", key="model")
            law = registry.LAWS[model](**kwargs)
        elif kwargs:
            raise DemInputError("give a law or keywords, not both", key="set_contact")
        row = np.asarray(law.row(), dtype=float)
        bad = registry.check_row(row) if row.shape == (LAW_NCOL,) else "wrong row length"
        if bad:
            raise DemInputError(bad, key="set_contact")
        self.table[a.id, b.id] = row
        self.table[b.id, a.id] = row
        self._mix_unset_pairs()
        return law

    def _mix_unset_pairs(self):
        """Default laws for the pairs not set by the user (module
        :mod:`dem_core.laws.registry`); the reason when none applies."""
        t = self.table
        self._unmixed = {}
        for a in range(len(self.materials)):
            for b in range(a + 1, len(self.materials)):
                if t[a, b, LAW_DEFINED] == SET_BY_USER:
                    continue
                t[a, b] = t[b, a] = 0.0
                if t[a, a, LAW_DEFINED] == 0.0 or t[b, b, LAW_DEFINED] == 0.0:
                    continue
                row, why = registry.mix_rows(t[a, a], t[b, b])
                if row is None:
                    self._unmixed[(a, b)] = why
                    continue
                row[LAW_DEFINED] = SET_BY_MIXING
                t[a, b] = t[b, a] = row

    def contact_law(self, mat_a, mat_b) -> dict:
        """The law between two materials: ``{kind: {"model": name,
        coefficient: value}}`` for the kinds normal, tangential, damping and
        rolling, and ``"set_by"``: ``"user"`` or ``"mixing"``."""
        a, b = self._mat(mat_a), self._mat(mat_b)
        self._check_law([a.id], [b.id])
        row = self.table[a.id, b.id]
        return {**registry.describe(row),
                "set_by": "user" if row[LAW_DEFINED] == SET_BY_USER else "mixing"}

    def _check_law(self, ids_a, ids_b):
        for a in np.unique(ids_a):
            for b in np.unique(ids_b):
                if self.table[a, b, LAW_DEFINED] == 0.0:
                    why = self._unmixed.get((min(a, b), max(a, b)))
                    raise DemInputError(
                        f"no contact law between {self.materials[a].name!r} and "
                        f"{self.materials[b].name!r}"
                        + (f" (no default: {why})" if why else "")
                        + ": call set_contact first", key="set_contact")

    def _append(self, store, new):
        for k, val in new.items():
            store[k] = np.ascontiguousarray(np.concatenate([store[k], val]))

    def add_spheres(self, positions, radii, material, velocities=None,
                    angular_velocities=None) -> np.ndarray:
        """Add free spheres; returns their indices.  ``positions`` (n,3) m,
        ``radii`` (n,) or scalar m, velocities m/s, angular velocities rad/s."""
        x = _as_points(positions, "positions")
        n = len(x)
        r = np.broadcast_to(np.asarray(radii, dtype=float), (n,)).copy()
        if not np.all(np.isfinite(r) & (r > 0)):
            raise DemInputError("radii must be positive", key="radii")
        mat = self._mat(material)
        m = mat.density * 4.0 / 3.0 * math.pi * r ** 3
        v = np.zeros((n, 3)) if velocities is None else _as_points(
            np.broadcast_to(np.asarray(velocities, float), (n, 3)), "velocities")
        w = np.zeros((n, 3)) if angular_velocities is None else _as_points(
            np.broadcast_to(np.asarray(angular_velocities, float), (n, 3)), "angular_velocities")
        first = len(self._s["r"])
        self._append(self._s, {
            "x": x, "v": v, "w": w, "f": np.zeros((n, 3)), "t": np.zeros((n, 3)),
            "fd": np.zeros((n, 3)), "td": np.zeros((n, 3)), "r": r,
            "mat": np.full(n, mat.id, _INT), "me": m, "inv_m": 1.0 / m,
            "inv_i": 1.0 / (0.4 * m * r * r), "body": np.full(n, -1, _INT), "x_ref": x.copy(),
            "eacc": np.zeros((n, 4))})
        self._grow_boundary_rows()
        self._primed = False
        return np.arange(first, first + n)

    def add_clumps(self, template: ClumpTemplate, positions, orientations=None, material=None,
                   velocities=None, angular_velocities=None) -> np.ndarray:
        """Add rigid clumps of a :class:`ClumpTemplate`; returns clump indices.

        ``positions`` are centres of mass (m); ``orientations`` (n,4) unit
        quaternions rotating the template's input frame to the lab
        (default identity; the string ``"random"`` draws them from
        :attr:`rng`); velocities (m/s) and angular velocities (rad/s).
        """
        if not isinstance(template, ClumpTemplate):
            raise DemInputError("must be a ClumpTemplate (see clump_template)", key="template")
        mat = self._mat(material)
        X = _as_points(positions, "positions")
        n = len(X)
        if orientations is None:
            q_user = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
        elif isinstance(orientations, str) and orientations == "random":
            q_user = random_quaternions(n, self.rng)
        else:
            q_user = np.asarray(orientations, dtype=float).reshape(n, 4)
            nq = np.linalg.norm(q_user, axis=1)
            if np.any(~np.isfinite(nq)) or np.any(nq == 0):
                raise DemInputError("quaternions must be finite and non-zero", key="orientations")
            q_user = q_user / nq[:, None]
        V = np.zeros((n, 3)) if velocities is None else np.broadcast_to(
            np.asarray(velocities, float), (n, 3)).copy()
        W = np.zeros((n, 3)) if angular_velocities is None else np.broadcast_to(
            np.asarray(angular_velocities, float), (n, 3)).copy()
        M = template.volume * mat.density
        ip = template.principal_inertia * mat.density
        ns = template.n_spheres
        first_sphere = len(self._s["r"])
        first_clump = len(self._c["cm"])
        q = np.array([quat_mul(qu, template.frame_quat) for qu in q_user])
        L = np.zeros((n, 3))
        from .quaternion import matrix_from_quat
        xs = np.zeros((n * ns, 3))
        vs = np.zeros((n * ns, 3))
        for c in range(n):
            R = matrix_from_quat(q[c])
            Iw = R @ np.diag(ip) @ R.T
            L[c] = Iw @ W[c]
            arm = template.local_centers @ R.T
            xs[c * ns:(c + 1) * ns] = X[c] + arm
            vs[c * ns:(c + 1) * ns] = V[c] + np.cross(W[c], arm)
        total = first_sphere + n * ns
        c_start = self._c["c_start"]
        new_start = c_start[-1] + ns * np.arange(1, n + 1)
        self._append(self._c, {
            "cx": X, "cv": V, "cq": q, "cL": L, "cf": np.zeros((n, 3)), "ct": np.zeros((n, 3)),
            "cfd": np.zeros((n, 3)), "ctd": np.zeros((n, 3)), "cm": np.full(n, M),
            "inv_cm": np.full(n, 1.0 / M), "inv_ip": np.tile(1.0 / ip, (n, 1)),
            "c_members": np.arange(first_sphere, total, dtype=_INT), "c_eloc": np.zeros(n)})
        self._c["c_start"] = np.concatenate([c_start, new_start]).astype(_INT)
        self._c["local"] = np.ascontiguousarray(np.concatenate(
            [self._c["local"], np.zeros((first_sphere - len(self._c["local"]), 3)),
             np.tile(template.local_centers, (n, 1))]))
        m = np.zeros(n * ns)
        self._append(self._s, {
            "x": xs, "v": vs, "w": np.repeat(W, ns, axis=0), "f": np.zeros((n * ns, 3)),
            "t": np.zeros((n * ns, 3)), "fd": np.zeros((n * ns, 3)), "td": np.zeros((n * ns, 3)),
            "r": np.tile(template.radii, n), "mat": np.full(n * ns, mat.id, _INT),
            "me": m + M, "inv_m": m, "inv_i": m.copy(),
            "body": np.repeat(np.arange(first_clump, first_clump + n), ns).astype(_INT),
            "x_ref": xs.copy(), "eacc": np.zeros((n * ns, 4))})
        # identity: the dataclass's __eq__ compares arrays, ambiguous for a second template
        if not any(t is template for t in self.templates):
            self.templates.append(template)
        self._grow_boundary_rows()
        self._primed = False
        return np.arange(first_clump, first_clump + n)

    def _grow_boundary_rows(self):
        n = len(self._s["r"])
        nw = len(self._b["type"])
        for k, shape in (("whist", (NHIST,)), ("wforce", (3,)), ("wfn", ())):
            old = self._b[k]
            if old.shape[0] != n:
                new = np.zeros((n, nw) + shape)
                new[: old.shape[0]] = old
                self._b[k] = new
        if len(self._c["local"]) < n:
            self._c["local"] = np.ascontiguousarray(np.concatenate(
                [self._c["local"], np.zeros((n - len(self._c["local"]), 3))]))

    def add_wall(self, wall: Wall) -> int:
        """Add a wall or a :class:`BoxSleeper`; returns its boundary index."""
        if not isinstance(wall, Wall):
            raise DemInputError("must be a Wall (PlaneWall, CylinderWall, ...)", key="wall")
        mat = self._mat(wall.material)
        par = wall.params()
        vel = np.asarray(wall.velocity, dtype=float).reshape(3)
        sleeper = isinstance(wall, BoxSleeper)
        mode = 1 if sleeper and wall.force_driven else 0
        track = 1 if (sleeper or np.any(vel != 0)) else 0
        n = len(self._s["r"])
        b = self._b
        b["type"] = np.append(b["type"], wall.code).astype(_INT)
        b["par"] = np.vstack([b["par"], par])
        b["vel"] = np.vstack([b["vel"], vel])
        b["mat"] = np.append(b["mat"], mat.id).astype(_INT)
        b["mode"] = np.append(b["mode"], mode).astype(_INT)
        b["mass"] = np.append(b["mass"], getattr(wall, "mass", 0.0))
        b["weight"] = np.append(b["weight"], 1.0 if getattr(wall, "include_weight", False) else 0.0)
        b["track"] = np.append(b["track"], track).astype(_INT)
        b["force"] = np.vstack([b["force"], np.zeros(3)])
        b["work"] = np.append(b["work"], 0.0)
        b["ext"] = np.vstack([b["ext"], np.zeros(3)])
        b["whist"] = np.ascontiguousarray(np.concatenate([b["whist"], np.zeros((n, 1, NHIST))], axis=1))
        b["wforce"] = np.ascontiguousarray(np.concatenate([b["wforce"], np.zeros((n, 1, 3))], axis=1))
        b["wfn"] = np.ascontiguousarray(np.concatenate([b["wfn"], np.zeros((n, 1))], axis=1))
        self.walls.append(wall)
        idx = len(self.walls) - 1
        if sleeper:
            wall.sim, wall.index = self, idx
        self._primed = False
        return idx

    def add_sleeper(self, sleeper: BoxSleeper) -> BoxSleeper:
        """Add a :class:`BoxSleeper` and return it (for its reports)."""
        if not isinstance(sleeper, BoxSleeper):
            raise DemInputError("must be a BoxSleeper", key="sleeper")
        self.add_wall(sleeper)
        return sleeper

    def add_fix(self, fn, every: int = 1):
        """Call ``fn(sim)`` whenever ``step_count`` reaches a multiple of
        ``every`` during :meth:`run` (output writers, controllers)."""
        if not callable(fn):
            raise DemInputError("must be callable", key="fix")
        if int(every) < 1:
            raise DemInputError("must be >= 1", key="every")
        self._fixes.append((fn, int(every)))

    # ------------------------------------------------------------- internals
    def _tuples(self):
        S = tuple(self._s[k] for k in _SPHERE_KEYS)
        C = tuple(self._c[k] for k in _CLUMP_KEYS)
        B = tuple(self._b[k] for k in _BND_KEYS)
        NB = tuple(self._nb[k] for k in _NB_KEYS)
        return S, C, B, NB

    def _set_nb(self, NB):
        for k, val in zip(_NB_KEYS, NB):
            self._nb[k] = val

    def _skin(self):
        if self.skin is None:
            r = self._s["r"]
            self.skin = 0.3 * float(np.mean(r)) if len(r) else 1e-3
        return self.skin

    def _drive(self, t0, dt, nsteps):
        nw = len(self.walls)
        drive = np.zeros((nsteps, max(nw, 1), 3))[:, :nw]
        for b, wall in enumerate(self.walls):
            if isinstance(wall, BoxSleeper):
                if wall.force_driven:
                    drive[:, b, :] = wall.drive(t0 + dt * np.arange(1, nsteps + 1))
                else:
                    drive[:, b, :] = wall.drive(t0 + dt * (np.arange(nsteps) + 0.5))
            else:
                drive[:, b, :] = self._b["vel"][b] if self._b["mode"][b] == 0 else 0.0
        return np.ascontiguousarray(drive)

    def _prime(self):
        """Neighbour list and forces for the current state (no history
        increment: dt = 0).  Needed after particles or walls are added."""
        prev = numba.get_num_threads()
        numba.set_num_threads(self._n_threads())
        try:
            self._prime_kernels()
        finally:
            numba.set_num_threads(prev)

    def _prime_kernels(self):
        if len(self._s["r"]) == 0:
            raise DemInputError("no particles: add spheres or clumps first", key="run")
        mats = np.unique(self._s["mat"])
        self._check_law(mats, mats)
        if len(self.walls):
            self._check_law(mats, np.unique(self._b["mat"]))
        n = len(self._s["r"])
        if len(self._nb["start"]) != n + 1:
            old = self._nb
            # pad the old list so that its histories can be carried over
            pad = np.full(n + 1 - len(old["start"]), old["start"][-1], _INT)
            old["start"] = np.concatenate([old["start"], pad])
        S, C, B, NB = self._tuples()
        self._set_nb(rebuild(S, B, NB, self._skin(), self.lo, self.hi))
        self.n_rebuilds += 1
        for b, wall in enumerate(self.walls):
            if isinstance(wall, BoxSleeper) and wall.force_driven:
                self._b["ext"][b] = wall.drive(np.array([self.time]))[0]
        S, C, B, NB = self._tuples()
        compute_forces(S, C, B, NB, self.table, self.gravity, self.local_damping, 0.0)
        from .stepper import boundary_reactions
        react = np.zeros_like(self._b["force"])
        boundary_reactions(self._b["wforce"], self._b["track"], react)
        self._b["force"][:] = react
        self._primed = True
        if self.energy._base is None:
            self.energy.reset()

    def _n_threads(self):
        if self.threads is not None:
            return self.threads
        return numba.get_num_threads() if self.n_spheres >= PARALLEL_MIN_SPHERES else 1

    def _advance(self, nsteps, dt):
        prev = numba.get_num_threads()
        numba.set_num_threads(self._n_threads())
        try:
            self._advance_kernels(nsteps, dt)
        finally:
            numba.set_num_threads(prev)

    def _advance_kernels(self, nsteps, dt):
        S, C, B, NB = self._tuples()
        drive = self._drive(self.time, dt, nsteps)
        NB, nreb = run_steps(nsteps, S, C, B, NB, self.table, self.gravity,
                             self.local_damping, dt, self._skin(), self.lo, self.hi, drive)
        self._set_nb(NB)
        self.n_rebuilds += nreb
        self.step_count += nsteps
        self.time += nsteps * dt

    # ------------------------------------------------------------------ run
    def critical_timestep(self) -> float:
        """``dt_crit = min_i min(sqrt(m_i/k_n), sqrt(I_i/(k_s R_i^2)))`` (s)

        over free spheres and clumps (clump mass, smallest principal moment,
        bounding radius), with ``k_n, k_s`` the largest stiffnesses of any
        law involving the body's material (Eqs. 13-14 evaluated at the
        body's own radius for modulus laws; overlap-dependent stiffnesses
        such as Hertz's ``2 E* sqrt(R_eff delta)`` at ``delta = 1 %`` of
        ``R_eff``, ``TIMESTEP_OVERLAP``).  This is the period scale of a
        body on one contact spring; :meth:`run` uses ``0.3 dt_crit`` by
        default as in the paper (Section 4.2.2)."""
        s = self._s
        if len(s["r"]) == 0:
            raise DemInputError("no particles", key="critical_timestep")
        nmat = len(self.materials)
        best = math.inf
        free = s["body"] < 0
        bodies = []
        if np.any(free):
            m = s["me"][free]
            bodies.append((m, 0.4 * m * s["r"][free] ** 2, s["r"][free], s["mat"][free]))
        if len(self._c["cm"]):
            cm = self._c["cm"]
            first = self._c["c_members"][self._c["c_start"][:-1]]
            ip_min = 1.0 / np.max(self._c["inv_ip"], axis=1)
            rb = np.array([float(np.max(np.linalg.norm(
                s["x"][self._c["c_members"][a:b]] - self._c["cx"][c], axis=1)
                + s["r"][self._c["c_members"][a:b]]))
                for c, (a, b) in enumerate(zip(self._c["c_start"][:-1], self._c["c_start"][1:]))])
            rmin = np.array([float(np.min(s["r"][self._c["c_members"][a:b]]))
                             for a, b in zip(self._c["c_start"][:-1], self._c["c_start"][1:])])
            bodies.append((cm, ip_min, rb, s["mat"][first], rmin))
        for entry in bodies:
            m, inertia, rad, mat = entry[:4]
            rk = entry[4] if len(entry) > 4 else rad
            for a in np.unique(mat):
                sel = mat == a
                kn = np.zeros(sel.sum())
                ks = np.zeros(sel.sum())
                rr = np.ascontiguousarray(rk[sel], dtype=float)
                for b in range(nmat):
                    if self.table[a, b, LAW_DEFINED] == 0.0:
                        continue
                    for rb_ in (rr, np.zeros_like(rr)):
                        k1, k2 = contact_stiffness(self.table, a, b, rr, rb_, TIMESTEP_OVERLAP)
                        kn = np.maximum(kn, k1)
                        ks = np.maximum(ks, k2)
                if np.any(kn <= 0):
                    continue
                best = min(best, float(np.min(np.sqrt(m[sel] / kn))),
                           float(np.min(np.sqrt(inertia[sel] / (ks * rad[sel] ** 2)))))
        if not math.isfinite(best):
            raise DemInputError("no contact law defined for the particles' materials",
                                key="critical_timestep")
        return best

    def _resolve_dt(self, dt, safety):
        if dt is None:
            dt = safety * self.critical_timestep()
        if not (math.isfinite(dt) and dt > 0):
            raise DemInputError(f"time step must be positive, got {dt!r}", key="dt")
        self.dt = float(dt)
        return self.dt

    def run(self, time=None, steps=None, dt=None, safety=0.3, progress=False,
            chunk=2000):
        """Advance by ``time`` (s) or ``steps`` steps of ``dt`` (s; default
        ``safety * critical_timestep()``).  Fixes run at their intervals;
        ``progress`` is a callable ``progress(done, total, info)`` called
        after each chunk of steps, or ``True`` for a plain bar on stderr
        (drawn only when stderr is a terminal)."""
        if (time is None) == (steps is None):
            raise DemInputError("give exactly one of time or steps", key="run")
        dt = self._resolve_dt(dt, safety)
        if steps is None:
            if not (time >= 0):
                raise DemInputError("must be >= 0", key="time")
            steps = int(round(time / dt))
        steps = int(steps)
        if steps < 0:
            raise DemInputError("must be >= 0", key="steps")
        if not self._primed:
            self._prime()
        done = 0
        t_start = _time.perf_counter()
        report = _progress_reporter(progress)
        while done < steps:
            n = min(chunk, steps - done)
            for fn, every in self._fixes:
                n = min(n, every - self.step_count % every)
            self._advance(n, dt)
            done += n
            for fn, every in self._fixes:
                if self.step_count % every == 0:
                    fn(self)
            if report:
                elapsed = _time.perf_counter() - t_start
                report(done, steps, f"t={self.time:.4g} s  {done / elapsed if elapsed > 0 else 0:,.0f} steps/s")
        if report is _progress_bar:
            sys.stderr.write("\n")
        return self

    def unbalanced_force_ratio(self) -> float:
        """PFC's ratio: mean |net force| over bodies (free spheres and clumps,
        gravity included, local damping excluded) / mean |contact force|
        over all active contacts.  ``inf`` when there is no contact."""
        if not self._primed:
            self._prime()
        s, c = self._s, self._c
        free = s["body"] < 0
        net = [np.linalg.norm(s["f"][free], axis=1)]
        if len(c["cm"]):
            net.append(np.linalg.norm(c["cf"], axis=1))
        net = np.concatenate(net)
        act = self._nb["pfn"] != 0
        fc = [np.linalg.norm(self._nb["pf"][act], axis=1)]
        wact = self._b["wfn"] != 0
        fc.append(np.linalg.norm(self._b["wforce"][wact], axis=1))
        fc = np.concatenate(fc)
        if len(fc) == 0 or np.mean(fc) == 0:
            return math.inf
        return float(np.mean(net) / np.mean(fc))

    def run_to_equilibrium(self, ratio=1e-4, max_steps=1_000_000, check_every=200, dt=None,
                           safety=0.3, progress=False):
        """Run until :meth:`unbalanced_force_ratio` <= ``ratio`` (checked every
        ``check_every`` steps) or ``max_steps``; returns the final ratio.
        ``progress`` as in :meth:`run`, out of ``max_steps``."""
        dt = self._resolve_dt(dt, safety)
        report = _progress_reporter(progress)
        done = 0
        r = self.unbalanced_force_ratio()
        while r > ratio and done < max_steps:
            n = min(check_every, max_steps - done)
            self.run(steps=n, dt=dt)
            done += n
            r = self.unbalanced_force_ratio()
            if report:
                report(done, max_steps, f"unbalanced ratio {r:.3e}")
        if report is _progress_bar:
            sys.stderr.write("\n")
        return r

    # --------------------------------------------------------------- outputs
    @property
    def n_spheres(self) -> int:
        return len(self._s["r"])

    @property
    def n_clumps(self) -> int:
        return len(self._c["cm"])

    @property
    def positions(self) -> np.ndarray:
        """Sphere centres (n, 3), m (clump members included; live view)."""
        return self._s["x"]

    @property
    def velocities(self) -> np.ndarray:
        """Sphere velocities (n, 3), m/s (live view)."""
        return self._s["v"]

    @property
    def angular_velocities(self) -> np.ndarray:
        return self._s["w"]

    @property
    def forces(self) -> np.ndarray:
        """Force on each sphere (n, 3), N: contacts, plus gravity for free
        spheres (clump gravity acts on the body, see :attr:`clump_forces`)."""
        return self._s["f"]

    @property
    def torques(self) -> np.ndarray:
        return self._s["t"]

    @property
    def radii(self) -> np.ndarray:
        return self._s["r"]

    @property
    def material_ids(self) -> np.ndarray:
        return self._s["mat"]

    @property
    def clump_ids(self) -> np.ndarray:
        """Clump index of each sphere, -1 for free spheres."""
        return self._s["body"]

    @property
    def masses(self) -> np.ndarray:
        """Mass of each free sphere, or of the owning clump (kg)."""
        return self._s["me"]

    @property
    def clump_positions(self) -> np.ndarray:
        return self._c["cx"]

    @property
    def clump_velocities(self) -> np.ndarray:
        return self._c["cv"]

    @property
    def clump_orientations(self) -> np.ndarray:
        """Body quaternions (principal frame to lab)."""
        return self._c["cq"]

    @property
    def clump_angular_momenta(self) -> np.ndarray:
        """Lab-frame angular momentum about each centre of mass (kg m^2/s)."""
        return self._c["cL"]

    @property
    def clump_angular_velocities(self) -> np.ndarray:
        s = self._s
        first = self._c["c_members"][self._c["c_start"][:-1]]
        return s["w"][first]

    @property
    def clump_forces(self) -> np.ndarray:
        return self._c["cf"]

    @property
    def clump_masses(self) -> np.ndarray:
        return self._c["cm"]

    def wall_forces(self) -> np.ndarray:
        """(n_walls, 3): force of the particles on each boundary (N)."""
        return -self._b["wforce"].sum(axis=0)

    def _bnd_state(self, b):
        return (self._b["par"][b, 0:3].copy(), self._b["vel"][b].copy(),
                -self._b["wforce"][:, b, :].sum(axis=0))

    def contacts(self, include_walls=False) -> dict:
        """Active contacts as arrays: ``i``, ``j`` (sphere indices; a wall
        ``b`` appears as ``j = -1 - b`` when ``include_walls``), ``point``
        (m), ``normal_force`` and ``shear_force`` (N, acting on ``i``),
        ``overlap`` (m)."""
        if not self._primed:
            self._prime()
        nb, s = self._nb, self._s
        act = np.nonzero(nb["pfn"] != 0)[0]
        owner = np.repeat(np.arange(self.n_spheres), np.diff(nb["start"]))
        i = owner[act]
        j = nb["j"][act]
        d = s["x"][i] - s["x"][j]
        dist = np.linalg.norm(d, axis=1)
        n = d / dist[:, None] if len(dist) else d
        overlap = s["r"][i] + s["r"][j] - dist
        point = s["x"][i] - (s["r"][i] - 0.5 * overlap)[:, None] * n
        F = nb["pf"][act]
        Fn = np.sum(F * n, axis=1)[:, None] * n
        out = {"i": i, "j": j, "point": point, "normal_force": Fn, "shear_force": F - Fn,
               "overlap": overlap}
        if include_walls:
            wi, wb = np.nonzero(self._b["wfn"] != 0)
            F = self._b["wforce"][wi, wb]
            pts, nrm, ov = [], [], []
            from .geometry import closest_point
            for a, b in zip(wi, wb):
                dist, n0, n1, n2, c0, c1, c2 = closest_point(
                    self._b["type"][b], self._b["par"][b], *s["x"][a])
                pts.append((c0, c1, c2))
                nrm.append((n0, n1, n2))
                ov.append(s["r"][a] - dist)
            nrm = np.array(nrm).reshape(-1, 3)
            Fn = np.sum(F * nrm, axis=1)[:, None] * nrm
            out = {"i": np.concatenate([out["i"], wi]), "j": np.concatenate([out["j"], -1 - wb]),
                   "point": np.concatenate([out["point"], np.array(pts).reshape(-1, 3)]),
                   "normal_force": np.concatenate([out["normal_force"], Fn]),
                   "shear_force": np.concatenate([out["shear_force"], F - Fn]),
                   "overlap": np.concatenate([out["overlap"], np.array(ov)])}
        return out

    # ---------------------------------------------------------------- energy
    def kinetic_energy(self) -> float:
        """Translational + rotational kinetic energy (J), Eqs. 18-19."""
        s, c = self._s, self._c
        free = s["body"] < 0
        m = s["me"][free]
        e = 0.5 * np.sum(m * np.sum(s["v"][free] ** 2, axis=1))
        e += 0.5 * np.sum(np.sum(s["w"][free] ** 2, axis=1) / s["inv_i"][free])
        if len(c["cm"]):
            e += 0.5 * np.sum(c["cm"] * np.sum(c["cv"] ** 2, axis=1))
            e += 0.5 * np.sum(c["cL"] * self.clump_angular_velocities)
        return float(e)

    def potential_energy(self) -> float:
        """Gravitational potential ``-sum m g.x`` (J)."""
        s, c = self._s, self._c
        free = s["body"] < 0
        e = -np.sum(s["me"][free] * (s["x"][free] @ self.gravity))
        if len(c["cm"]):
            e -= np.sum(c["cm"] * (c["cx"] @ self.gravity))
        return float(e)

    def strain_energy(self) -> float:
        """Elastic strain energy of all contacts, Eq. 17 (J)."""
        if not self._primed:
            self._prime()
        s, nb, b = self._s, self._nb, self._b
        return float(strain_energy(s["r"], s["mat"], self.table, nb["start"], nb["j"],
                                   nb["hist"], nb["pfn"], b["mat"], b["whist"], b["wfn"]))

    def _sum_dissipation(self):
        acc = self._s["eacc"].sum(axis=0)
        acc[E_LOCAL] += self._c["c_eloc"].sum()
        return acc

    # ----------------------------------------------------------- checkpoint
    def state_arrays(self) -> dict:
        """Copies of every state array (spheres, clumps, boundaries,
        neighbour list with contact history, contact table, energy
        reference, time and step count), keyed ``sphere_*``, ``clump_*``,
        ``boundary_*``, ``neighbor_*``, ..."""
        out = {}
        for pre, store, keys in (("sphere_", self._s, _SPHERE_KEYS), ("clump_", self._c, _CLUMP_KEYS),
                                 ("boundary_", self._b, _BND_KEYS),
                                 ("neighbor_", self._nb, _NB_STATE_KEYS)):
            for k in keys:
                out[pre + k] = np.array(store[k], copy=True)
        out["contact_table"] = self.table.copy()
        out["energy_baseline"] = self.energy.baseline_array()
        out["time"] = np.array(self.time)
        out["step_count"] = np.array(self.step_count, dtype=_INT)
        out["dt"] = np.array(np.nan if self.dt is None else self.dt)
        out["skin"] = np.array(np.nan if self.skin is None else self.skin)
        out["primed"] = np.array(self._primed)
        return out

    def load_state_arrays(self, d: dict):
        """Restore a state from :meth:`state_arrays`.  The simulation must have
        the same materials and walls (in the same order) as the one saved."""
        need = [pre + k for pre, keys in (("sphere_", _SPHERE_KEYS), ("clump_", _CLUMP_KEYS),
                                          ("boundary_", _BND_KEYS), ("neighbor_", _NB_STATE_KEYS))
                for k in keys]
        missing = [k for k in need if k not in d]
        if missing:
            raise DemInputError(f"state is missing {missing[0]!r}", key="state")
        if len(np.asarray(d["boundary_type"])) != len(self.walls):
            raise DemInputError("saved state has a different number of walls", key="state")
        if np.asarray(d["contact_table"]).shape != self.table.shape:
            raise DemInputError("saved state has a different number of materials or contact-table "
                                "layout", key="state")
        for k in ("neighbor_hist", "boundary_whist"):
            if np.asarray(d[k]).shape[-1] != NHIST:
                raise DemInputError(f"saved {k} has {np.asarray(d[k]).shape[-1]} history slots per "
                                    f"contact, this dem_core {NHIST}", key="state")
        for row in np.asarray(d["contact_table"]).reshape(-1, LAW_NCOL):
            bad = row[LAW_DEFINED] != 0.0 and registry.check_row(row)
            if bad:
                raise DemInputError(f"saved contact table: {bad}", key="state")
        for pre, store, keys in (("sphere_", self._s, _SPHERE_KEYS), ("clump_", self._c, _CLUMP_KEYS),
                                 ("boundary_", self._b, _BND_KEYS),
                                 ("neighbor_", self._nb, _NB_STATE_KEYS)):
            for k in keys:
                store[k] = np.ascontiguousarray(np.array(d[pre + k], copy=True))
        self.table = np.ascontiguousarray(np.array(d["contact_table"], dtype=float))
        self.energy.set_baseline_array(d.get("energy_baseline", np.full(8, np.nan)))
        self.time = float(d.get("time", self.time))
        self.step_count = int(d.get("step_count", self.step_count))
        dt = float(d.get("dt", np.nan))
        self.dt = None if math.isnan(dt) else dt
        skin = float(d.get("skin", np.nan))
        self.skin = None if math.isnan(skin) else skin
        self._primed = bool(d.get("primed", True))
        self._wall_candidates()

    def _wall_candidates(self):
        """Wall candidates of the neighbour build at ``x_ref`` (derived data:
        which walls are skipped never changes a force)."""
        s, b = self._s, self._b
        n = len(s["r"])
        if len(self._nb["start"]) != n + 1 or b["whist"].shape[:2] != (n, len(b["type"])):
            self._primed = False            # inconsistent: the next run rebuilds
            return
        self._nb["wc_start"], self._nb["wc_b"] = wall_candidates(
            s["x_ref"], s["r"], self._skin(), b["type"], b["par"], b["vel"], b["mode"],
            b["track"], b["whist"], b["wforce"], b["wfn"])


def _progress_reporter(progress):
    """The callable behind a ``progress`` argument, or None for no progress.

    The plain bar redraws its line with a carriage return, which belongs on a
    terminal only: into a log file it would pile up, so there it is off.
    """
    if callable(progress):
        return progress
    if progress and getattr(sys.stderr, "isatty", lambda: False)():
        return _progress_bar
    return None


def _progress_bar(done, total, info=""):
    width = 30
    frac = done / total if total else 1.0
    fill = int(width * frac)
    sys.stderr.write(f"\r[{'#' * fill}{'.' * (width - fill)}] {100 * frac:5.1f}%  {info} ")
    sys.stderr.flush()
