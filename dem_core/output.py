"""Particle snapshots as CF-style netCDF (via xarray).

Layout of a snapshot file (one ``xarray.Dataset``)::

    dimensions: time (frames), particle, spatial = 3
    coordinates:
      time(time)            float64  s     simulated time
      step(time)            int64    1     step counter at the frame
      particle(particle)    int64          particle identifier (stable over the run)
      spatial(spatial)      str            "x", "y", "z"
    variables:
      position(time, particle, spatial)    m        sphere centre
      velocity(time, particle, spatial)    m s-1    translational velocity
      force(time, particle, spatial)       N        resultant force (contacts + gravity)
      angular_velocity(time, particle, spatial)  rad s-1  (when recorded)
      radius(particle)                     m
      material(particle)                   1        material index (when known)
      body(particle)                       1        clump index, -1 for a free sphere

Particles missing from a frame (inserted later, or removed) are NaN there.
The time axis is *simulated* time, not a calendar, so its units are plain
``s`` (``axis = "T"``), which keeps xarray from decoding it to dates.
Files are written to a temporary name and renamed (atomic).
"""
from __future__ import annotations

from datetime import datetime, timezone
from pathlib import Path

import numpy as np
import xarray as xr

from ._files import atomic_path
from .errors import DemInputError

_VECTOR_VARS = {
    "position": ("m", "sphere centre position"),
    "velocity": ("m s-1", "sphere translational velocity"),
    "force": ("N", "resultant force on the sphere"),
    "angular_velocity": ("rad s-1", "sphere angular velocity"),
}

#: names a simulation's ``state_arrays()`` may use for each quantity
_ALIASES = {
    "position": ("x", "position", "positions", "pos", "sphere_x"),
    "velocity": ("v", "velocity", "velocities", "vel", "sphere_v"),
    "force": ("f", "force", "forces", "sphere_f"),
    "angular_velocity": ("w", "omega", "angular_velocity", "sphere_w"),
    "radius": ("r", "radius", "radii", "sphere_r"),
    "particle_id": ("id", "ids", "particle_id", "sphere_id"),
    "material": ("mat", "material", "sphere_mat"),
    "body": ("body", "sphere_body"),
}


def particle_arrays(sim) -> dict:
    """The per-sphere arrays of a simulation under canonical names:
    ``position`` (n, 3) m, ``velocity`` (n, 3) m/s, ``force`` (n, 3) N,
    ``angular_velocity`` (n, 3) rad/s, ``radius`` (n,) m, ``particle_id`` (n,),
    and, where the simulation has them, ``material`` and ``body``.

    Reads the simulation's array properties (``positions``, ``velocities``,
    ``forces``, ``angular_velocities``, ``radii``, ``material_ids``,
    ``clump_ids``) when it has them, else its ``state_arrays()``; always
    copies, so later steps do not change the result."""
    props = {"position": "positions", "velocity": "velocities", "force": "forces",
             "angular_velocity": "angular_velocities", "radius": "radii",
             "material": "material_ids", "body": "clump_ids"}
    if all(hasattr(type(sim), p) for p in ("positions", "radii")):
        out = {}
        for canon, prop in props.items():
            if hasattr(type(sim), prop):
                out[canon] = np.array(getattr(sim, prop), copy=True)
        n = len(out["radius"])
        out.setdefault("particle_id", np.arange(n, dtype=np.int64))
        for k in ("velocity", "force"):
            out.setdefault(k, np.zeros((n, 3)))
        return out
    raw = dict(sim.state_arrays())
    out = {}
    for canon, names in _ALIASES.items():
        for n in names:
            if n in raw:
                out[canon] = np.array(raw[n], copy=True)
                break
    for need in ("position", "radius"):
        if need not in out:
            raise DemInputError(f"simulation state has no {need} array (keys: {sorted(raw)})",
                                key="sim")
    n = len(out["radius"])
    if "particle_id" not in out:
        out["particle_id"] = np.arange(n, dtype=np.int64)
    for k in ("velocity", "force"):
        if k not in out:
            out[k] = np.zeros((n, 3))
    return out


class SnapshotRecorder:
    """Collects particle frames during a run and writes them as one netCDF.

    Parameters
    ----------
    variables : sequence of str
        Vector quantities to record (subset of ``position``, ``velocity``,
        ``force``, ``angular_velocity``); ``position`` is always recorded.
    dtype : numpy dtype
        Storage type of the vector variables (``float32`` halves the size).
    attrs : dict, optional
        Global attributes (title, scenario parameters...).

    Use as a fix (``sim.add_fix(recorder, every=N)``: it is called with the
    simulation) or call :meth:`add` with arrays.
    """

    def __init__(self, variables=("position", "velocity", "force"), *, dtype=np.float64,
                 attrs: dict | None = None):
        variables = tuple(dict.fromkeys(("position",) + tuple(variables)))
        for v in variables:
            if v not in _VECTOR_VARS:
                raise DemInputError(f"unknown variable {v!r}; choose from {sorted(_VECTOR_VARS)}",
                                    key="variables")
        self.variables = variables
        self.dtype = np.dtype(dtype)
        self.attrs = dict(attrs or {})
        self._frames: list[dict] = []

    def __len__(self) -> int:
        return len(self._frames)

    def __call__(self, sim) -> None:
        self.record(sim)

    def record(self, sim) -> None:
        """Add the simulation's current state as a frame."""
        arr = particle_arrays(sim)
        self.add(float(sim.time), arr["particle_id"], arr["radius"],
                 step=int(getattr(sim, "step_count", len(self._frames))),
                 material=arr.get("material"), body=arr.get("body"),
                 **{v: arr[v] for v in self.variables if v in arr})

    def add(self, time: float, particle_id, radius, *, step: int | None = None,
            material=None, body=None, **vectors) -> None:
        """Add one frame from arrays: ``particle_id`` (n,), ``radius`` (n,) m,
        and the recorded vectors as keyword arrays (n, 3) in SI units."""
        ids = np.asarray(particle_id, dtype=np.int64).reshape(-1)
        n = ids.size
        if np.unique(ids).size != n:
            raise DemInputError("particle identifiers must be unique within a frame",
                                key="particle_id")
        rad = np.asarray(radius, dtype=np.float64).reshape(-1)
        if rad.size != n:
            raise DemInputError(f"has {rad.size} entries for {n} particles", key="radius")
        if self._frames and not float(time) >= self._frames[-1]["time"]:
            raise DemInputError(f"frame time {time!r} goes back from "
                                f"{self._frames[-1]['time']!r}", key="time")
        frame = {"time": float(time), "step": len(self._frames) if step is None else int(step),
                 "id": ids, "radius": rad}
        for v in self.variables:
            if v not in vectors:
                raise DemInputError("missing from the frame", key=v)
            a = np.asarray(vectors[v], dtype=np.float64).reshape(-1)
            if a.size != 3 * n:
                raise DemInputError(f"must have shape ({n}, 3)", key=v)
            frame[v] = a.reshape(n, 3).astype(self.dtype)
        for name, val in (("material", material), ("body", body)):
            if val is not None:
                frame[name] = np.asarray(val, dtype=np.int64).reshape(n)
        self._frames.append(frame)

    def to_dataset(self) -> xr.Dataset:
        """All frames as a :class:`xarray.Dataset` (layout in the module doc)."""
        if not self._frames:
            raise DemInputError("no frames recorded", key="SnapshotRecorder")
        all_ids = np.unique(np.concatenate([f["id"] for f in self._frames]))
        nt, npart = len(self._frames), all_ids.size
        data = {v: np.full((nt, npart, 3), np.nan, dtype=self.dtype) for v in self.variables}
        radius = np.full(npart, np.nan)
        ints = {name: np.full(npart, -1, dtype=np.int64) for name in ("material", "body")
                if any(name in f for f in self._frames)}
        for k, fr in enumerate(self._frames):
            idx = np.searchsorted(all_ids, fr["id"])
            for v in self.variables:
                data[v][k, idx] = fr[v]
            radius[idx] = fr["radius"]
            for name in ints:
                if name in fr:
                    ints[name][idx] = fr[name]
        times = np.array([f["time"] for f in self._frames])
        steps = np.array([f["step"] for f in self._frames], dtype=np.int64)
        ds = xr.Dataset(
            coords={
                "time": ("time", times, {"units": "s", "long_name": "simulated time", "axis": "T"}),
                "step": ("time", steps, {"units": "1", "long_name": "time step counter"}),
                "particle": ("particle", all_ids, {"long_name": "particle identifier",
                                                   "cf_role": "trajectory_id"}),
                "spatial": ("spatial", np.array(["x", "y", "z"]),
                            {"long_name": "Cartesian component (z up)"}),
            })
        for v in self.variables:
            units, long = _VECTOR_VARS[v]
            ds[v] = (("time", "particle", "spatial"), data[v], {"units": units, "long_name": long})
        ds["radius"] = ("particle", radius, {"units": "m", "long_name": "sphere radius"})
        if "material" in ints:
            ds["material"] = ("particle", ints["material"],
                              {"units": "1", "long_name": "material index"})
        if "body" in ints:
            ds["body"] = ("particle", ints["body"],
                          {"units": "1", "long_name": "clump index (-1: free sphere)"})
        attrs = {"Conventions": "CF-1.10", "title": "DEM particle snapshots",
                 "source": "dem_core", "featureType": "trajectory",
                 "history": f"{datetime.now(timezone.utc).isoformat(timespec='seconds')} "
                            "written by dem_core.output"}
        attrs.update({k: _attr_value(v) for k, v in self.attrs.items()})
        ds.attrs.update(attrs)
        return ds

    def save(self, path) -> Path:
        """Write the frames to ``path`` (netCDF4, atomic)."""
        return write_dataset(self.to_dataset(), path)


def _attr_value(v):
    if isinstance(v, (bool, np.bool_)):
        return int(v)
    if isinstance(v, (int, float, str, np.integer, np.floating)):
        return v
    if isinstance(v, (list, tuple, np.ndarray)):
        return np.asarray(v)
    return str(v)


def write_dataset(ds: xr.Dataset, path) -> Path:
    """Write ``ds`` to netCDF4 at ``path`` via a temporary file and rename,
    so that a crash never leaves a truncated file under the final name."""
    path = Path(path)
    encoding = {name: {"zlib": True, "complevel": 1, "_FillValue": np.nan}
                for name, var in ds.data_vars.items() if var.dtype.kind == "f"}
    with atomic_path(path) as tmp:
        ds.to_netcdf(tmp, engine="netcdf4", format="NETCDF4", encoding=encoding)
    return path


def write_snapshots(path, recorder: SnapshotRecorder) -> Path:
    """Write a recorder's frames to ``path`` (atomic netCDF4)."""
    return recorder.save(path)


def read_snapshots(path) -> xr.Dataset:
    """Read a snapshot file written by :class:`SnapshotRecorder` (loaded
    into memory, file closed)."""
    path = Path(path)
    if not path.exists():
        raise DemInputError(f"no such snapshot file: {path}", key="path")
    with xr.open_dataset(path, engine="netcdf4", decode_times=False) as ds:
        return ds.load()


# ------------------------------------------------------------ contact snapshots

def contact_snapshot(sim) -> dict:
    """The contact network and particle positions of a simulation now.

    Returns arrays (SI): ``time`` (s), ``position`` (n, 3) m, ``radius``
    (n,) m, ``body`` (n,) clump index or -1, and per contact ``i``, ``j``
    (sphere indices; a boundary ``b`` as ``j = -1 - b``), ``point`` (m, 3)
    m, ``normal_force`` and ``shear_force`` (m, 3) N acting on ``i``,
    ``material`` (n,) index into ``material_names``,
    ``overlap`` (m,) m; per boundary ``boundary_kind`` (class name),
    ``boundary_centre`` and ``boundary_half_extents`` (b, 3) m (NaN for
    boundaries that are not boxes)."""
    arr = particle_arrays(sim)
    c = sim.contacts(include_walls=True)
    walls = list(getattr(sim, "walls", []))
    centre = np.full((len(walls), 3), np.nan)
    half = np.full((len(walls), 3), np.nan)
    for b, w in enumerate(walls):
        if hasattr(w, "half_extents"):
            centre[b] = np.asarray(w.position if getattr(w, "sim", None) is not None
                                   else w.center, dtype=float)
            half[b] = np.asarray(w.half_extents, dtype=float)
    n = len(arr["radius"])
    return {"time": float(sim.time), "position": arr["position"], "radius": arr["radius"],
            "body": np.asarray(arr.get("body", np.full(n, -1)), dtype=np.int64),
            "material": np.asarray(arr.get("material", np.zeros(n)), dtype=np.int64),
            "material_names": np.array([m.name for m in getattr(sim, "materials", [])], dtype=str),
            "i": np.asarray(c["i"], dtype=np.int64), "j": np.asarray(c["j"], dtype=np.int64),
            "point": np.asarray(c["point"], dtype=float).reshape(-1, 3),
            "normal_force": np.asarray(c["normal_force"], dtype=float).reshape(-1, 3),
            "shear_force": np.asarray(c["shear_force"], dtype=float).reshape(-1, 3),
            "overlap": np.asarray(c["overlap"], dtype=float).reshape(-1),
            "boundary_kind": np.array([type(w).__name__ for w in walls], dtype=str),
            "boundary_centre": centre, "boundary_half_extents": half}


class ContactSnapshots:
    """Contact snapshots of a loading run: ``initial`` at :meth:`start`,
    one per named time ``at`` (s after the start, e.g. the peak load), and
    ``end`` at :meth:`finish`.

    The named frames are taken by a fix every ``every`` steps, at the first
    call at or after their time, so they lag by less than ``every`` steps.
    """

    def __init__(self, at: dict | None = None, *, every: int = 10):
        self.at = {str(k): float(v) for k, v in (at or {}).items()}
        for k, v in self.at.items():
            if not np.isfinite(v) or v < 0:
                raise DemInputError(f"snapshot time must be >= 0 s, got {v!r}", key=k)
        self.every = int(every)
        self.frames: dict[str, dict] = {}
        self._t0 = None

    def start(self, sim) -> None:
        self._t0 = float(sim.time)
        self.frames["initial"] = contact_snapshot(sim)
        if self.at:
            sim.add_fix(self._check, every=self.every)

    def _check(self, sim) -> None:
        for name, t in self.at.items():
            if name not in self.frames and sim.time - self._t0 >= t:
                self.frames[name] = contact_snapshot(sim)

    def finish(self, sim) -> None:
        self._check(sim)
        self.frames["end"] = contact_snapshot(sim)

    def save(self, path, attrs: dict | None = None) -> Path:
        return write_contact_snapshots(path, self.frames, t0=self._t0 or 0.0, attrs=attrs)


def write_contact_snapshots(path, frames: dict, *, t0: float = 0.0, attrs: dict | None = None) -> Path:
    """Write named :func:`contact_snapshot` frames to one netCDF (atomic).

    Layout: dimensions ``snapshot`` (names), ``particle``, ``spatial``,
    ``boundary`` and ``contact`` (the contacts of all snapshots one after
    the other, a CF contiguous ragged array counted by ``contact_count``);
    ``time(snapshot)`` s since ``t0``; ``position(snapshot, particle,
    spatial)`` m; ``radius``, ``body``, ``material`` (its ``names``
    attribute lists the material names, by index); ``contact_i``, ``contact_j``,
    ``contact_point``, ``normal_force``, ``shear_force`` (N, on ``i``),
    ``overlap``; ``boundary_kind``, ``boundary_centre(snapshot, boundary,
    spatial)``, ``boundary_half_extents``.  The particle set must not change
    between frames."""
    if not frames:
        raise DemInputError("no snapshots to write", key="frames")
    names = list(frames)
    first = frames[names[0]]
    n = len(first["radius"])
    for k in names:
        if len(frames[k]["radius"]) != n:
            raise DemInputError(f"has {len(frames[k]['radius'])} particles, {names[0]!r} has {n}",
                                key=k)
    cat = {key: np.concatenate([frames[k][key] for k in names]) for key in
           ("i", "j", "point", "normal_force", "shear_force", "overlap")}
    count = np.array([len(frames[k]["i"]) for k in names], dtype=np.int64)
    nb = len(first["boundary_kind"])
    ds = xr.Dataset(coords={
        "snapshot": ("snapshot", np.array(names, dtype=str)),
        "spatial": ("spatial", np.array(["x", "y", "z"])),
        "time": ("snapshot", np.array([frames[k]["time"] - t0 for k in names]),
                 {"units": "s", "long_name": "time since the load start", "axis": "T"}),
    })
    ds["position"] = (("snapshot", "particle", "spatial"),
                      np.stack([frames[k]["position"] for k in names]), {"units": "m"})
    ds["radius"] = ("particle", first["radius"], {"units": "m"})
    ds["body"] = ("particle", first["body"], {"units": "1",
                                              "long_name": "clump index (-1: free sphere)"})
    ds["material"] = ("particle", first["material"], {"units": "1", "long_name": "material index",
                                                      "names": " ".join(first["material_names"])})
    ds["contact_count"] = ("snapshot", count, {"sample_dimension": "contact",
                                               "long_name": "contacts of each snapshot"})
    ds["contact_i"] = ("contact", cat["i"], {"long_name": "sphere index"})
    ds["contact_j"] = ("contact", cat["j"], {"long_name": "sphere index; -1 - b for boundary b"})
    for key, long in (("point", "contact point"), ("normal_force", "normal force on i"),
                      ("shear_force", "tangential force on i")):
        name = "contact_point" if key == "point" else key
        ds[name] = (("contact", "spatial"), cat[key],
                    {"units": "m" if key == "point" else "N", "long_name": long})
    ds["overlap"] = ("contact", cat["overlap"], {"units": "m"})
    ds["boundary_kind"] = ("boundary", first["boundary_kind"].astype(str))
    ds["boundary_centre"] = (("snapshot", "boundary", "spatial"),
                             np.stack([frames[k]["boundary_centre"] for k in names]).reshape(
                                 len(names), nb, 3), {"units": "m"})
    ds["boundary_half_extents"] = (("boundary", "spatial"),
                                   first["boundary_half_extents"].reshape(nb, 3), {"units": "m"})
    ds.attrs.update({"Conventions": "CF-1.10", "title": "DEM contact snapshots",
                     "source": "dem_core"})
    ds.attrs.update({k: _attr_value(v) for k, v in (attrs or {}).items()})
    return write_dataset(ds, path)


def read_contact_snapshots(path) -> xr.Dataset:
    """Read a file written by :func:`write_contact_snapshots` (in memory)."""
    return read_snapshots(path)


def snapshot_contacts(ds: xr.Dataset, name: str) -> dict:
    """The contact arrays of snapshot ``name`` of a contact-snapshot
    dataset: ``i``, ``j``, ``point``, ``normal_force``, ``shear_force``,
    ``overlap`` and that frame's ``position``."""
    names = [str(v) for v in ds["snapshot"].values]
    if name not in names:
        raise DemInputError(f"no snapshot {name!r} (has {', '.join(names)})", key="snapshot")
    k = names.index(name)
    count = ds["contact_count"].values
    lo, hi = int(count[:k].sum()), int(count[:k + 1].sum())
    out = {"i": ds["contact_i"].values[lo:hi], "j": ds["contact_j"].values[lo:hi],
           "point": ds["contact_point"].values[lo:hi], "normal_force": ds["normal_force"].values[lo:hi],
           "shear_force": ds["shear_force"].values[lo:hi], "overlap": ds["overlap"].values[lo:hi],
           "position": ds["position"].values[k]}
    return out
