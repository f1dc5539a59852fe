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
