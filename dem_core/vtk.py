"""VTK XML PolyData (``.vtp``) files and ``.pvd`` series for ParaView.

Three kinds of geometry are written, each as its own ``.vtp`` per frame:

* **particles**: one vertex per sphere centre with point data ``radius`` (m),
  ``velocity`` (m/s), ``force`` (N) and any other per-particle arrays
  (``id``, ``material``...).  In ParaView, a *Glyph* filter with a sphere
  source scaled by ``radius`` (scale factor 2 for a unit-diameter sphere,
  1 for ParaView's default sphere of radius 0.5 x 2) shows the packing.
* **contacts** (force chains): one line per contact, from the centre of
  particle ``i`` to the centre of particle ``j`` (to the contact point for a
  wall contact), with cell data ``fn`` (normal force magnitude, N),
  ``fs`` (shear force magnitude, N) and ``force`` (the contact force vector,
  N) when given.  A *Tube* filter scaled by ``fn`` draws the chains.
* **walls**: polygons (an infinite plane is clipped to a bounding box by
  :func:`plane_polygon`; a box body gives its six faces via
  :func:`box_faces`).

The files are written by this module alone (no VTK library): XML with
``format="binary"`` (base64 of the raw little-endian array preceded by a
UInt64 byte count, ``header_type="UInt64"``) or ``format="ascii"``.  Each file
is written to a temporary name and renamed, so a reader never sees half a
file; a :class:`PVDSeries` rewrites its ``.pvd`` index the same way after
each frame, so an interrupted run leaves a valid series.
"""
from __future__ import annotations

import base64
import os
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from ._files import write_bytes
from .errors import DemInputError

_VTK_TYPES = {
    np.dtype("float32"): "Float32",
    np.dtype("float64"): "Float64",
    np.dtype("int8"): "Int8",
    np.dtype("uint8"): "UInt8",
    np.dtype("int16"): "Int16",
    np.dtype("uint16"): "UInt16",
    np.dtype("int32"): "Int32",
    np.dtype("uint32"): "UInt32",
    np.dtype("int64"): "Int64",
    np.dtype("uint64"): "UInt64",
}


def _as_vtk_array(values) -> np.ndarray:
    arr = np.asarray(values)
    if arr.dtype == np.bool_:
        arr = arr.astype(np.uint8)
    if arr.dtype.kind == "f" and arr.dtype != np.float32:
        arr = arr.astype(np.float64)
    if arr.dtype not in _VTK_TYPES:
        if arr.dtype.kind in "iu":
            arr = arr.astype(np.int64)
        else:
            raise DemInputError(f"cannot write array of dtype {arr.dtype} to VTK", key="array")
    return np.ascontiguousarray(arr.astype(arr.dtype.newbyteorder("<"), copy=False))


def _data_array(name: str, values, fmt: str, n_expected: int | None = None) -> str:
    arr = _as_vtk_array(values)
    if n_expected is not None and arr.shape[0] != n_expected:
        raise DemInputError(f"has {arr.shape[0]} rows, expected {n_expected}", key=name)
    ncomp = 1 if arr.ndim == 1 else int(np.prod(arr.shape[1:]))
    flat = arr.reshape(-1)
    head = (f'<DataArray type="{_VTK_TYPES[arr.dtype]}" Name={quoteattr(name)} '
            f'NumberOfComponents="{ncomp}" format="{fmt}">')
    if fmt == "ascii":
        if arr.dtype.kind == "f":
            body = " ".join(repr(float(v)) for v in flat)
        else:
            body = " ".join(str(int(v)) for v in flat)
    else:
        raw = flat.tobytes()
        body = base64.b64encode(np.uint64(len(raw)).tobytes() + raw).decode("ascii")
    return f"{head}\n{body}\n</DataArray>\n"


def _check_fmt(fmt: str) -> str:
    if fmt not in ("binary", "ascii"):
        raise DemInputError(f"must be 'binary' or 'ascii', got {fmt!r}", key="format")
    return fmt


def _polydata_xml(points: np.ndarray, *, verts=None, lines=None, polys=None,
                  point_data=None, cell_data=None, fmt="binary") -> bytes:
    """Assemble one PolyData piece.  ``verts``/``lines``/``polys`` are
    (connectivity, offsets) pairs; only one cell kind is used per file."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    npts = points.shape[0]
    kinds = {"Verts": verts, "Lines": lines, "Polys": polys}
    ncell = {k: (0 if v is None else len(v[1])) for k, v in kinds.items()}
    out = ['<?xml version="1.0"?>\n',
           '<VTKFile type="PolyData" version="1.0" byte_order="LittleEndian" header_type="UInt64">\n',
           "<PolyData>\n",
           f'<Piece NumberOfPoints="{npts}" NumberOfVerts="{ncell["Verts"]}" '
           f'NumberOfLines="{ncell["Lines"]}" NumberOfStrips="0" NumberOfPolys="{ncell["Polys"]}">\n']
    n_cells = sum(ncell.values())
    if point_data:
        out.append("<PointData>\n")
        for name, vals in point_data.items():
            out.append(_data_array(name, vals, fmt, npts))
        out.append("</PointData>\n")
    if cell_data:
        out.append("<CellData>\n")
        for name, vals in cell_data.items():
            out.append(_data_array(name, vals, fmt, n_cells))
        out.append("</CellData>\n")
    out.append("<Points>\n")
    out.append(_data_array("Points", points, fmt))
    out.append("</Points>\n")
    for kind, cells in kinds.items():
        if cells is None:
            continue
        conn, offs = cells
        out.append(f"<{kind}>\n")
        out.append(_data_array("connectivity", np.asarray(conn, dtype=np.int64), fmt))
        out.append(_data_array("offsets", np.asarray(offs, dtype=np.int64), fmt))
        out.append(f"</{kind}>\n")
    out.append("</Piece>\n</PolyData>\n</VTKFile>\n")
    return "".join(out).encode("ascii")


def write_particles(path, positions, radii, point_data: dict | None = None,
                    *, format: str = "binary") -> Path:
    """Write spheres as VTK vertices with their radius and other point data.

    Parameters
    ----------
    path : str or Path
        Output ``.vtp`` file.
    positions : (n, 3) array
        Sphere centres (m).
    radii : (n,) array
        Sphere radii (m), written as point data ``radius``.
    point_data : dict of name -> (n,) or (n, k) array, optional
        Further per-sphere arrays (``velocity`` m/s, ``force`` N, ``id``...).
    format : {"binary", "ascii"}
    """
    fmt = _check_fmt(format)
    pos = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    n = pos.shape[0]
    pdata = {"radius": np.asarray(radii, dtype=np.float64).reshape(n)}
    for k, v in (point_data or {}).items():
        pdata[k] = v
    conn = np.arange(n, dtype=np.int64)
    xml = _polydata_xml(pos, verts=(conn, conn + 1), point_data=pdata, fmt=fmt)
    write_bytes(Path(path), xml)
    return Path(path)


def write_contacts(path, positions, i, j, fn, *, point=None, fs=None, force=None,
                   cell_data: dict | None = None, format: str = "binary") -> Path:
    """Write contacts as force-chain lines with the normal force magnitude.

    Parameters
    ----------
    path : str or Path
        Output ``.vtp`` file.
    positions : (n, 3) array
        Particle centres (m) indexed by ``i`` and ``j``.
    i, j : (m,) int arrays
        The two particles of each contact; ``j < 0`` (a wall) draws the line
        from the centre of ``i`` to the contact ``point``.
    fn : (m,) or (m, 3) array
        Normal force (N); a vector is reduced to its magnitude.
    point : (m, 3) array, optional
        Contact points (m); required when any ``j < 0``.
    fs : (m,) or (m, 3) array, optional
        Shear force (N), written as magnitude ``fs``.
    force : (m, 3) array, optional
        Contact force vector (N), written as ``force``.
    cell_data : dict, optional
        Further per-contact arrays.
    """
    fmt = _check_fmt(format)
    pos = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    i = np.asarray(i, dtype=np.int64).reshape(-1)
    j = np.asarray(j, dtype=np.int64).reshape(-1)
    m = i.size
    if j.size != m:
        raise DemInputError(f"i has {m} entries but j has {j.size}", key="j")
    if m and (i.min() < 0 or i.max() >= pos.shape[0] or j.max() >= pos.shape[0]):
        raise DemInputError("contact particle index out of range", key="i")
    wall = j < 0
    if wall.any() and point is None:
        raise DemInputError("wall contacts (j < 0) need contact points", key="point")
    a = pos[i]
    b = pos[np.where(wall, 0, j)]
    if wall.any():
        pt = np.asarray(point, dtype=np.float64).reshape(m, 3)
        b[wall] = pt[wall]
    pts = np.empty((2 * m, 3))
    pts[0::2] = a
    pts[1::2] = b
    conn = np.arange(2 * m, dtype=np.int64)
    offs = 2 * np.arange(1, m + 1, dtype=np.int64)

    def mag(v):
        v = np.asarray(v, dtype=np.float64)
        return np.linalg.norm(v.reshape(m, v.shape[-1]), axis=1) if v.ndim > 1 else np.abs(v.reshape(m))

    cdata = {"fn": mag(fn), "wall": wall.astype(np.uint8)}
    if fs is not None:
        cdata["fs"] = mag(fs)
    if force is not None:
        cdata["force"] = np.asarray(force, dtype=np.float64).reshape(m, 3)
    for k, v in (cell_data or {}).items():
        cdata[k] = v
    xml = _polydata_xml(pts, lines=(conn, offs), cell_data=cdata, fmt=fmt)
    write_bytes(Path(path), xml)
    return Path(path)


def write_polygons(path, polygons, cell_data: dict | None = None,
                   *, format: str = "binary") -> Path:
    """Write planar polygons (walls, sleeper faces).

    Parameters
    ----------
    polygons : sequence of (k, 3) arrays
        Vertices of each polygon in order around its boundary (m).
    cell_data : dict, optional
        Per-polygon arrays (e.g. ``wall_id``).
    """
    fmt = _check_fmt(format)
    polys = [np.asarray(p, dtype=np.float64).reshape(-1, 3) for p in polygons]
    if polys:
        pts = np.concatenate(polys, axis=0)
    else:
        pts = np.zeros((0, 3))
    sizes = np.array([len(p) for p in polys], dtype=np.int64)
    offs = np.cumsum(sizes)
    conn = np.arange(pts.shape[0], dtype=np.int64)
    xml = _polydata_xml(pts, polys=(conn, offs), cell_data=cell_data or None, fmt=fmt)
    write_bytes(Path(path), xml)
    return Path(path)


def plane_polygon(point, normal, box_min, box_max) -> np.ndarray:
    """The polygon in which the plane through ``point`` with ``normal``
    cuts the axis-aligned box ``[box_min, box_max]`` (m).

    Returns the (k, 3) vertices (3 <= k <= 6) ordered counter-clockwise about
    ``normal``, or an empty (0, 3) array if the plane misses the box.
    """
    p0 = np.asarray(point, dtype=np.float64).reshape(3)
    nrm = np.asarray(normal, dtype=np.float64).reshape(3)
    nn = np.linalg.norm(nrm)
    if not nn > 0:
        raise DemInputError("plane normal must be non-zero", key="normal")
    nrm = nrm / nn
    lo = np.asarray(box_min, dtype=np.float64).reshape(3)
    hi = np.asarray(box_max, dtype=np.float64).reshape(3)
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                        for z in (lo[2], hi[2])])
    dist = (corners - p0) @ nrm
    edges = [(a, b) for a in range(8) for b in range(a + 1, 8)
             if bin(a ^ b).count("1") == 1]
    pts = []
    tol = 1e-12 * max(1.0, float(np.abs(hi - lo).max()))
    for a, b in edges:
        da, db = dist[a], dist[b]
        if abs(da) <= tol:
            pts.append(corners[a])
        if (da < -tol and db > tol) or (da > tol and db < -tol):
            t = da / (da - db)
            pts.append(corners[a] + t * (corners[b] - corners[a]))
        if abs(db) <= tol:
            pts.append(corners[b])
    if len(pts) < 3:
        return np.zeros((0, 3))
    pts = np.unique(np.round(np.array(pts), 15), axis=0)
    if len(pts) < 3:
        return np.zeros((0, 3))
    c = pts.mean(axis=0)
    u = pts[0] - c
    u /= np.linalg.norm(u)
    v = np.cross(nrm, u)
    ang = np.arctan2((pts - c) @ v, (pts - c) @ u)
    return pts[np.argsort(ang)]


def box_faces(center, half_extents, rotation=None) -> list[np.ndarray]:
    """The six faces (4 vertices each, outward counter-clockwise) of a box
    with ``center`` (m), ``half_extents`` (m) and optional 3x3 ``rotation``
    (columns: the box axes in the world frame)."""
    c = np.asarray(center, dtype=np.float64).reshape(3)
    h = np.asarray(half_extents, dtype=np.float64).reshape(3)
    rot = np.eye(3) if rotation is None else np.asarray(rotation, dtype=np.float64).reshape(3, 3)
    faces = []
    for axis in range(3):
        u, w = (axis + 1) % 3, (axis + 2) % 3
        for sign in (-1.0, 1.0):
            quad = []
            for su, sw in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                local = np.zeros(3)
                local[axis] = sign * h[axis]
                # reverse the winding on the negative face so normals point out
                local[u] = su * h[u]
                local[w] = (sw if sign > 0 else -sw) * h[w]
                quad.append(c + rot @ local)
            faces.append(np.array(quad))
    return faces


class PVDSeries:
    """A ParaView collection (``NAME.pvd``) indexing ``.vtp`` frames by time.

    Parameters
    ----------
    directory : str or Path
        Folder holding the ``.pvd`` file and its frames.
    name : str
        Base name: the index is ``directory/NAME.pvd``.

    Each :meth:`add` appends a ``DataSet`` entry (time in s, part name,
    file relative to the ``.pvd``) and rewrites the index atomically.
    """

    def __init__(self, directory, name: str):
        self.directory = Path(directory)
        self.name = str(name)
        self.path = self.directory / f"{self.name}.pvd"
        self.entries: list[tuple[float, str, str]] = []

    def add(self, time: float, file, part: str = "") -> None:
        rel = os.path.relpath(Path(file), self.directory)
        self.entries.append((float(time), str(part), Path(rel).as_posix()))
        self._write()

    def _write(self) -> None:
        lines = ['<?xml version="1.0"?>\n',
                 '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">\n',
                 "<Collection>\n"]
        for t, part, f in self.entries:
            lines.append(f'<DataSet timestep="{t!r}" group="" part={quoteattr(part)} file={quoteattr(f)}/>\n')
        lines.append("</Collection>\n</VTKFile>\n")
        write_bytes(self.path, "".join(lines).encode("ascii"))


class SimulationVTKWriter:
    """Write a running simulation as three ``.pvd`` series in ``directory``:
    ``PREFIX_particles.pvd``, ``PREFIX_contacts.pvd`` and ``PREFIX_walls.pvd``.

    Parameters
    ----------
    directory : str or Path
        Output folder (created).
    prefix : str
        Base name of the series.
    box : (min, max) pair of 3-vectors, optional
        Box to which infinite plane walls are clipped (m); default the
        simulation's domain.
    contacts : bool
        Also write the force chains (particle-particle and particle-wall).
    format : {"binary", "ascii"}

    Call :meth:`write` (or pass the writer to ``sim.add_fix``) to write one
    frame.  Particle data come from :func:`dem_core.output.particle_arrays`;
    contacts from ``sim.contacts(include_walls=True)``; walls from
    :func:`wall_polygons`.
    """

    def __init__(self, directory, prefix: str = "dem", *, box=None, contacts: bool = True,
                 format: str = "binary"):
        self.directory = Path(directory)
        self.directory.mkdir(parents=True, exist_ok=True)
        self.prefix = prefix
        self.box = box
        self.with_contacts = bool(contacts)
        self.format = _check_fmt(format)
        self.frame = 0
        self.particles = PVDSeries(self.directory, f"{prefix}_particles")
        self.contacts = PVDSeries(self.directory, f"{prefix}_contacts")
        self.walls = PVDSeries(self.directory, f"{prefix}_walls")

    def __call__(self, sim) -> None:
        self.write(sim)

    def write(self, sim) -> None:
        from .output import particle_arrays

        t = float(sim.time)
        arrays = particle_arrays(sim)
        k = self.frame
        pfile = self.directory / f"{self.prefix}_particles_{k:06d}.vtp"
        extra = {name: arrays[name] for name in ("velocity", "force", "angular_velocity",
                                                   "particle_id", "body", "material")
                 if name in arrays}
        write_particles(pfile, arrays["position"], arrays["radius"], extra, format=self.format)
        self.particles.add(t, pfile)

        if self.with_contacts:
            c = sim.contacts(include_walls=True)
            cfile = self.directory / f"{self.prefix}_contacts_{k:06d}.vtp"
            fn = c.get("normal_force", c.get("fn"))
            fs = c.get("shear_force", c.get("fs"))
            force = None
            if fn is not None and fs is not None and np.ndim(fn) == 2:
                force = np.asarray(fn) + np.asarray(fs)
            write_contacts(cfile, arrays["position"], c["i"], c["j"], fn, point=c.get("point"),
                           fs=fs, force=force, format=self.format)
            self.contacts.add(t, cfile)

        box = self.box
        if box is None:
            box = (np.asarray(getattr(sim, "lo")), np.asarray(getattr(sim, "hi")))
        polys, ids = wall_polygons(sim, box)
        wfile = self.directory / f"{self.prefix}_walls_{k:06d}.vtp"
        write_polygons(wfile, polys, {"wall_id": np.asarray(ids, dtype=np.int64)},
                       format=self.format)
        self.walls.add(t, wfile)
        self.frame += 1


def _circle(center, axis, radius, n=32):
    axis = np.asarray(axis, dtype=float)
    axis = axis / np.linalg.norm(axis)
    ref = np.array([1.0, 0, 0]) if abs(axis[0]) < 0.9 else np.array([0, 1.0, 0])
    u = np.cross(axis, ref)
    u /= np.linalg.norm(u)
    v = np.cross(axis, u)
    ang = 2 * np.pi * np.arange(n) / n
    return np.asarray(center, dtype=float) + radius * (np.outer(np.cos(ang), u)
                                                        + np.outer(np.sin(ang), v))


def _frustum(point, axis, r0, h0, r1, h1, n=32):
    axis = np.asarray(axis, dtype=float)
    axis = axis / np.linalg.norm(axis)
    a = _circle(np.asarray(point) + h0 * axis, axis, r0, n)
    b = _circle(np.asarray(point) + h1 * axis, axis, r1, n)
    return [np.array([a[k], a[(k + 1) % n], b[(k + 1) % n], b[k]]) for k in range(n)]


def wall_polygons(sim, box) -> tuple[list[np.ndarray], list[int]]:
    """Polygons of the simulation's boundaries at their current positions:
    plane walls clipped to ``box``, rectangles and discs as flat polygons,
    cylinders and cones as strips of quads, box sleepers as six faces.
    Returns (polygons, boundary index of each polygon)."""
    polys: list[np.ndarray] = []
    ids: list[int] = []
    walls = list(getattr(sim, "walls", []))
    # moving boundaries: the first three parameters are the current
    # reference point; the wall objects keep their initial geometry
    par = getattr(sim, "_b", {}).get("par") if hasattr(sim, "_b") else None
    for k, w in enumerate(walls):
        shift = np.zeros(3)
        ref = getattr(w, "point", getattr(w, "center", None))
        if par is not None and ref is not None and k < len(par):
            shift = np.asarray(par[k][0:3], dtype=float) - np.asarray(ref, dtype=float)
        name = type(w).__name__
        new: list[np.ndarray] = []
        if hasattr(w, "half_extents"):
            new = box_faces(np.asarray(w.center, dtype=float) + shift, w.half_extents)
        elif name == "PlaneWall":
            poly = plane_polygon(np.asarray(w.point, dtype=float) + shift, w.normal, box[0], box[1])
            new = [poly] if len(poly) else []
        elif name == "RectWall":
            n = np.asarray(w.normal, dtype=float)
            n = n / np.linalg.norm(n)
            u = np.asarray(w.u, dtype=float)
            u = u - (u @ n) * n
            u /= np.linalg.norm(u)
            v = np.cross(n, u)
            c = np.asarray(w.center, dtype=float) + shift
            new = [np.array([c - w.half_u * u - w.half_v * v, c + w.half_u * u - w.half_v * v,
                             c + w.half_u * u + w.half_v * v, c - w.half_u * u + w.half_v * v])]
        elif name == "DiscWall":
            new = [_circle(np.asarray(w.center, dtype=float) + shift, w.normal, w.radius)]
        elif name == "CylinderWall":
            new = _frustum(np.asarray(w.point, dtype=float) + shift, w.axis, w.radius, w.h0,
                           w.radius, w.h1)
        elif name == "ConeWall":
            new = _frustum(np.asarray(w.point, dtype=float) + shift, w.axis, w.r0, w.h0,
                           w.r1, w.h1)
        for poly in new:
            polys.append(np.asarray(poly, dtype=float))
            ids.append(k)
    return polys, ids
