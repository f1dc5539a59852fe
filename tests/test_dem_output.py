"""dem_core output: netCDF snapshots, VTK files, checkpoints."""
from __future__ import annotations

import base64
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from dem_core import checkpoint as ckpt
from dem_core import output, vtk
from dem_core.errors import DemInputError


# --- a small VTK XML PolyData reader, independent of the writer ---------------

_NP = {"Float32": "<f4", "Float64": "<f8", "Int8": "i1", "UInt8": "u1", "Int16": "<i2",
       "UInt16": "<u2", "Int32": "<i4", "UInt32": "<u4", "Int64": "<i8", "UInt64": "<u8"}


def _decode(el, header_type):
    dtype = np.dtype(_NP[el.get("type")])
    ncomp = int(el.get("NumberOfComponents", "1"))
    text = (el.text or "").strip()
    if el.get("format") == "ascii":
        vals = np.array(text.split(), dtype=float).astype(dtype) if text else np.zeros(0, dtype)
    else:
        raw = base64.b64decode(text)
        hsize = np.dtype(_NP[header_type]).itemsize
        nbytes = int(np.frombuffer(raw[:hsize], dtype=_NP[header_type])[0])
        vals = np.frombuffer(raw[hsize:hsize + nbytes], dtype=dtype)
        assert len(raw) == hsize + nbytes
    return vals.reshape(-1, ncomp) if ncomp > 1 else vals


def read_vtp(path):
    root = ET.parse(path).getroot()
    assert root.get("type") == "PolyData"
    header = root.get("header_type", "UInt32")
    piece = root.find("PolyData/Piece")
    out = {"n_points": int(piece.get("NumberOfPoints")),
           "n_verts": int(piece.get("NumberOfVerts")),
           "n_lines": int(piece.get("NumberOfLines")),
           "n_polys": int(piece.get("NumberOfPolys")),
           "points": _decode(piece.find("Points/DataArray"), header),
           "point_data": {}, "cell_data": {}, "cells": {}}
    for sec, key in (("PointData", "point_data"), ("CellData", "cell_data")):
        node = piece.find(sec)
        if node is not None:
            for da in node.findall("DataArray"):
                out[key][da.get("Name")] = _decode(da, header)
    for kind in ("Verts", "Lines", "Polys"):
        node = piece.find(kind)
        if node is not None:
            arrs = {da.get("Name"): _decode(da, header) for da in node.findall("DataArray")}
            out["cells"][kind] = (arrs["connectivity"], arrs["offsets"])
    return out


@pytest.mark.parametrize("fmt", ["binary", "ascii"])
def test_particles_vtp_round_trip(tmp_path, fmt):
    rng = np.random.default_rng(0)
    n = 17
    x = rng.normal(size=(n, 3))
    r = rng.uniform(0.1, 0.2, n)
    v = rng.normal(size=(n, 3))
    f = rng.normal(size=(n, 3))
    ids = np.arange(100, 100 + n)
    p = vtk.write_particles(tmp_path / "p.vtp", x, r, {"velocity": v, "force": f, "id": ids},
                            format=fmt)
    d = read_vtp(p)
    assert d["n_points"] == n and d["n_verts"] == n
    np.testing.assert_allclose(d["points"], x, rtol=0, atol=0 if fmt == "binary" else 1e-15)
    np.testing.assert_allclose(d["point_data"]["radius"], r, rtol=1e-15)
    np.testing.assert_allclose(d["point_data"]["velocity"], v, rtol=1e-15)
    np.testing.assert_allclose(d["point_data"]["force"], f, rtol=1e-15)
    np.testing.assert_array_equal(d["point_data"]["id"], ids)
    conn, offs = d["cells"]["Verts"]
    np.testing.assert_array_equal(conn, np.arange(n))
    np.testing.assert_array_equal(offs, np.arange(1, n + 1))


def test_contacts_vtp_force_chains(tmp_path):
    x = np.array([[0.0, 0, 0], [1.0, 0, 0], [0, 1.0, 0]])
    i = np.array([0, 0, 2])
    j = np.array([1, 2, -1])        # the last one touches a wall
    point = np.array([[0.5, 0, 0], [0, 0.5, 0], [0, 1.0, -0.1]])
    fn = np.array([[3.0, 4.0, 0.0], [0, 0, 1.0], [0, 2.0, 0]])
    p = vtk.write_contacts(tmp_path / "c.vtp", x, i, j, fn, point=point, fs=np.array([0.1, 0, 0.2]))
    d = read_vtp(p)
    assert d["n_lines"] == 3 and d["n_points"] == 6
    np.testing.assert_allclose(d["cell_data"]["fn"], [5.0, 1.0, 2.0])
    np.testing.assert_array_equal(d["cell_data"]["wall"], [0, 0, 1])
    pts = d["points"]
    np.testing.assert_allclose(pts[0], x[0]); np.testing.assert_allclose(pts[1], x[1])
    np.testing.assert_allclose(pts[5], point[2])          # wall contact ends at the point
    with pytest.raises(DemInputError):
        vtk.write_contacts(tmp_path / "bad.vtp", x, [0], [-1], [1.0])   # wall contact, no point


def test_plane_polygon_and_box_faces(tmp_path):
    lo, hi = np.zeros(3), np.array([1.0, 2.0, 3.0])
    sq = vtk.plane_polygon([0, 0, 1.5], [0, 0, 1], lo, hi)
    assert sq.shape == (4, 3)
    np.testing.assert_allclose(sq[:, 2], 1.5)
    # the polygon's area is the box's cross-section, and it winds about the normal
    area = 0.5 * np.cross(sq - sq[0], np.roll(sq, -1, axis=0) - sq[0]).sum(axis=0)
    np.testing.assert_allclose(area, [0, 0, 2.0])
    # the plane through a cube's centre normal to a diagonal: a regular hexagon
    hexagon = vtk.plane_polygon([0.5, 0.5, 0.5], [1, 1, 1], lo, [1.0, 1.0, 1.0])
    assert len(hexagon) == 6
    np.testing.assert_allclose((hexagon - 0.5) @ np.ones(3), 0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(hexagon - 0.5, axis=1), np.sqrt(0.5))
    assert len(vtk.plane_polygon([0, 0, 5.0], [0, 0, 1], lo, hi)) == 0
    faces = vtk.box_faces([0, 0, 0], [1, 2, 3])
    assert len(faces) == 6
    for face in faces:       # outward normals
        nrm = np.cross(face[1] - face[0], face[2] - face[0])
        assert nrm @ face.mean(axis=0) > 0
    p = vtk.write_polygons(tmp_path / "w.vtp", [sq, hexagon] + faces,
                           {"wall_id": np.arange(8)})
    d = read_vtp(p)
    assert d["n_polys"] == 8 and d["n_points"] == 4 + 6 + 24
    np.testing.assert_array_equal(d["cells"]["Polys"][1], np.cumsum([4, 6] + [4] * 6))


def test_pvd_series(tmp_path):
    s = vtk.PVDSeries(tmp_path, "run")
    for k in range(3):
        f = vtk.write_particles(tmp_path / f"p{k}.vtp", np.zeros((1, 3)), [1.0])
        s.add(0.1 * k, f)
    root = ET.parse(tmp_path / "run.pvd").getroot()
    ds = root.findall("Collection/DataSet")
    assert [d.get("file") for d in ds] == ["p0.vtp", "p1.vtp", "p2.vtp"]
    np.testing.assert_allclose([float(d.get("timestep")) for d in ds], [0, 0.1, 0.2])


# --- netCDF snapshots --------------------------------------------------------

def test_snapshot_netcdf_round_trip(tmp_path):
    rng = np.random.default_rng(1)
    rec = output.SnapshotRecorder(("position", "velocity", "force"), attrs={"scenario": "test"})
    frames = []
    for k in range(4):
        n = 5 if k < 2 else 6                      # a particle inserted at frame 2
        ids = np.arange(n)[::-1] + 10              # any order
        fr = {"position": rng.normal(size=(n, 3)), "velocity": rng.normal(size=(n, 3)),
              "force": rng.normal(size=(n, 3))}
        rad = 0.01 + 0.001 * ids
        rec.add(0.5 * k, ids, rad, step=100 * k, **fr)
        frames.append((ids, fr))
    path = rec.save(tmp_path / "snap.nc")
    ds = output.read_snapshots(path)
    assert ds.attrs["Conventions"] == "CF-1.10" and ds.attrs["scenario"] == "test"
    assert ds.sizes == {"time": 4, "particle": 6, "spatial": 3}
    assert ds["position"].attrs["units"] == "m"
    assert ds["velocity"].attrs["units"] == "m s-1"
    assert ds["force"].attrs["units"] == "N"
    assert ds["time"].attrs["units"] == "s"
    np.testing.assert_array_equal(ds["step"], [0, 100, 200, 300])
    np.testing.assert_array_equal(ds["particle"], np.arange(10, 16))
    for k, (ids, fr) in enumerate(frames):
        for name, arr in fr.items():
            np.testing.assert_array_equal(ds[name].isel(time=k).sel(particle=ids).values, arr)
    assert np.isnan(ds["position"].isel(time=0).sel(particle=15)).all()
    np.testing.assert_allclose(ds["radius"], 0.01 + 0.001 * np.arange(10, 16))
    assert not list(tmp_path.glob("*.tmp"))


def test_snapshot_bad_input():
    rec = output.SnapshotRecorder()
    with pytest.raises(DemInputError):
        rec.add(0.0, [1, 1], [0.1, 0.1], position=np.zeros((2, 3)),
                velocity=np.zeros((2, 3)), force=np.zeros((2, 3)))
    rec.add(1.0, [1], [0.1], position=np.zeros((1, 3)), velocity=np.zeros((1, 3)),
            force=np.zeros((1, 3)))
    with pytest.raises(DemInputError):          # time going back
        rec.add(0.5, [1], [0.1], position=np.zeros((1, 3)), velocity=np.zeros((1, 3)),
                force=np.zeros((1, 3)))
    with pytest.raises(DemInputError):
        output.SnapshotRecorder(("temperature",))


# --- with a running simulation ---------------------------------------------

def _box_sim(with_sleeper=True):
    import dem_core as dc

    sim = dc.Simulation((0, 0, 0), (0.06, 0.06, 0.1), gravity=(0, 0, -9.81), seed=3)
    sand = sim.add_material("sand", 2650.0)
    sim.set_contact(sand, sand, dc.ContactLaw(kn=2e5, ks=1.5e5, mu=0.65, beta_n=0.2,
                                              beta_s=0.2, mu_r=0.05))
    rng = np.random.default_rng(0)
    g = np.stack(np.meshgrid(np.arange(4), np.arange(4), np.arange(4), indexing="ij"),
                 -1).reshape(-1, 3)
    x = (g + 0.5) * 0.0105 + rng.uniform(-1e-3, 1e-3, g.shape)
    sim.add_spheres(x, np.full(len(x), 0.005), material=sand)
    for p, n in (((0, 0, 0), (0, 0, 1)), ((0, 0, 0), (1, 0, 0)), ((0, 0, 0), (0, 1, 0)),
                 ((0.042, 0, 0), (-1, 0, 0)), ((0, 0.042, 0), (0, -1, 0))):
        sim.add_wall(dc.PlaneWall(p, n, material=sand))
    if with_sleeper:
        sim.add_sleeper(dc.BoxSleeper((0.021, 0.021, 0.055), (0.02, 0.02, 0.004), sand,
                                      mass=0.05, force=[[0.0, 0.0], [0.01, -0.5]]))
    return sim


@pytest.fixture(scope="module")
def one_thread():
    import numba

    n = numba.get_num_threads()
    numba.set_num_threads(1)
    yield
    numba.set_num_threads(n)


def _same(a, b):
    sa, sb = a.state_arrays(), b.state_arrays()
    assert sa.keys() == sb.keys()
    for k in sa:
        np.testing.assert_array_equal(sa[k], sb[k], err_msg=k)


def test_checkpoint_resume_is_bit_identical(tmp_path, one_thread):
    dt, total, k = 2e-6, 6000, 2500
    ref = _box_sim()
    ref.run(steps=total, dt=dt)
    assert ref.n_rebuilds > 2 and np.any(ref._nb["pfn"] != 0)    # contacts and rebuilds happened
    # a run "killed" after step k: only its checkpoint survives
    first = _box_sim()
    out = ckpt.run_with_checkpoints(first, k, tmp_path / "run.npz", every=1000, dt=dt)
    assert out == {"resumed_from": None, "checkpoints": 3}
    del first
    second = _box_sim()
    out = ckpt.run_with_checkpoints(second, total, tmp_path / "run.npz", every=1000, dt=dt)
    assert out["resumed_from"] == k
    assert second.step_count == total and second.time == ref.time
    _same(ref, second)
    assert second.walls[-1].displacement[2] == ref.walls[-1].displacement[2] != 0
    assert not list(tmp_path.glob("*.tmp"))


def test_checkpoint_refuses_damaged_or_foreign_files(tmp_path, one_thread):
    sim = _box_sim()
    sim.run(steps=10, dt=2e-6)
    p = ckpt.save_checkpoint(sim, tmp_path / "c.npz", extra={"note": "x"})
    arrays, meta = ckpt.load_checkpoint(p)
    assert meta["step_count"] == 10 and meta["extra"] == {"note": "x"}
    raw = bytearray(p.read_bytes())
    raw[len(raw) // 2] ^= 0xFF
    (tmp_path / "bad.npz").write_bytes(bytes(raw))
    with pytest.raises(ckpt.CheckpointError):
        ckpt.load_checkpoint(tmp_path / "bad.npz")
    np.savez(tmp_path / "other.npz", a=np.zeros(3))
    with pytest.raises(ckpt.CheckpointError):
        ckpt.load_checkpoint(tmp_path / "other.npz")
    with pytest.raises(ckpt.CheckpointError):
        ckpt.load_checkpoint(tmp_path / "missing.npz")
    with pytest.raises(DemInputError):     # a different set-up (no sleeper)
        ckpt.restore_checkpoint(_box_sim(with_sleeper=False), p)


def test_simulation_snapshots_and_vtk(tmp_path, one_thread):
    sim = _box_sim()
    rec = output.SnapshotRecorder(("position", "velocity", "force", "angular_velocity"),
                                  dtype=np.float32)
    writer = vtk.SimulationVTKWriter(tmp_path / "vtk", "box")
    sim.add_fix(rec, every=1000)
    sim.add_fix(writer, every=2000)
    sim.run(steps=4000, dt=2e-6)
    ds = output.read_snapshots(rec.save(tmp_path / "s.nc"))
    assert ds.sizes["time"] == 4 and ds.sizes["particle"] == sim.n_spheres
    np.testing.assert_allclose(ds["position"].isel(time=-1), sim.positions, rtol=1e-6)
    np.testing.assert_array_equal(ds["step"], [1000, 2000, 3000, 4000])
    assert ds["position"].dtype == np.float32
    # VTK: the last frame holds the current particles, contacts and walls
    p = read_vtp(tmp_path / "vtk" / "box_particles_000001.vtp")
    assert p["n_points"] == sim.n_spheres
    np.testing.assert_array_equal(p["points"], sim.positions)
    np.testing.assert_array_equal(p["point_data"]["force"], sim.forces)
    c = read_vtp(tmp_path / "vtk" / "box_contacts_000001.vtp")
    cc = sim.contacts(include_walls=True)
    assert c["n_lines"] == len(cc["i"]) > 0
    np.testing.assert_allclose(c["cell_data"]["fn"], np.linalg.norm(cc["normal_force"], axis=1))
    w = read_vtp(tmp_path / "vtk" / "box_walls_000001.vtp")
    assert w["n_polys"] == 5 + 6            # five planes and the sleeper's six faces
    top = w["points"][-24:, 2].max()        # the sleeper's faces moved with it
    z_sleeper = sim.walls[-1].position[2] + 0.004
    assert top == pytest.approx(z_sleeper, abs=1e-12)
    pvd = ET.parse(tmp_path / "vtk" / "box_particles.pvd").getroot()
    assert len(pvd.findall("Collection/DataSet")) == 2
