"""The campaign file as CF tools read it.

Each group is written as a file of its own (CF checkers look at the root group
only) with the campaign's global attributes, and the IOOS compliance checker
(cf:1.10) must find no error in it; warnings are allowed.  The checker reads
the CF standard-name table it ships, so no network is needed.
"""
import shutil

import netCDF4
import numpy as np
import pytest

import data_schema
from data_schema.store import _copy_group
from synth_campaigns import campaign

checker = pytest.importorskip("compliance_checker.runner", reason="compliance-checker (test extra) not installed")

HIGH = 3  # the checker's weight of a failed requirement ("high priority")


def _groups(src):
    yield src
    for g in src.groups.values():
        yield from _groups(g)


def _split(nc, out_dir):
    """``{group path: file}``: every group alone, with the root's attributes."""
    files = {}
    with netCDF4.Dataset(nc) as src:
        for g in _groups(src):
            name = g.path.strip("/").replace("/", "_") or "root"
            path = out_dir / f"{name}.nc"
            with netCDF4.Dataset(path, "w") as dst:
                dst.setncatts({k: src.getncattr(k) for k in src.ncattrs()})
                _copy_group(g, dst, {c.path for c in g.groups.values()})
            files[g.path] = path
    return files


#: the checker's monotonicity check raises on a text coordinate variable (the
#: channel, vehicle and passage names): CF wants coordinate variables numeric,
#: a departure of the layout that the checker reports by failing to run
TEXT_COORDINATE_CHECK = "check_coordinate_variables_strict_monotonicity"


def _text_dimension_coordinates(path):
    with netCDF4.Dataset(path) as ds:
        return [n for n, v in ds.variables.items() if n in ds.dimensions and v.dtype == str]


def _check(path):
    """``(errors, warnings)``: messages of failed high- and lower-priority CF 1.10 checks."""
    suite = checker.CheckSuite()
    suite.load_all_available_checkers()
    ds = suite.load_dataset(str(path))
    try:
        results, crashed = suite.run_all(ds, ["cf:1.10"], skip_checks=[])["cf:1.10"]
    finally:
        ds.close()
    if set(crashed) == {TEXT_COORDINATE_CHECK} and _text_dimension_coordinates(path):
        crashed = {}
    assert not crashed, f"{path.name}: checks that raised: {crashed}"
    errors, warnings = [], []
    for r in results:
        failed = not r.value if isinstance(r.value, bool) else r.value[0] < r.value[1]
        if failed:
            (errors if r.weight >= HIGH else warnings).extend(f"{r.name}: {m}" for m in r.msgs or ["failed"])
    return errors, warnings


@pytest.fixture(scope="module")
def split(tmp_path_factory):
    shared = campaign("clean")[0]  # ingested from raw logs, passages found: every group a writer makes
    # a copy: the same HDF5 file opened here through netCDF4 and elsewhere through
    # xarray's cached handles would share one file id, and closing ours broke theirs
    nc = tmp_path_factory.mktemp("campaign") / "clean.nc"
    shutil.copyfile(shared, nc)
    return nc, _split(nc, tmp_path_factory.mktemp("groups"))


def test_every_group_passes_the_cf_checker(split):
    _, files = split
    assert {"/", "/sensors", "/vehicles", "/passages", "/provenance", "/quality"} <= set(files)
    assert any(p.startswith("/signals/") for p in files)
    report = {g: _check(f) for g, f in files.items()}
    errors = {g: e for g, (e, _) in report.items() if e}
    assert errors == {}


def test_the_checker_catches_a_sensor_place_that_is_not_there(split, tmp_path):
    # the 0 above means something only if the checker reads the coordinates attribute
    _, files = split
    stream = next(f for g, f in files.items() if g.startswith("/signals/"))
    bad = tmp_path / "bad.nc"
    bad.write_bytes(stream.read_bytes())
    with netCDF4.Dataset(bad, "a") as ds:
        var = next(v for v in ds.variables.values() if "coordinates" in v.ncattrs())
        var.coordinates = var.coordinates + " NOWHERE_x_m"
    errors, _ = _check(bad)
    assert any("NOWHERE_x_m" in e for e in errors), errors


def test_each_sensor_carries_its_place_as_cf_coordinates(split):
    nc, _ = split
    tree = data_schema.open_campaign(nc)
    sf = data_schema.sensors_frame(tree)
    for ch, row in sf.iterrows():
        ds = tree[f"signals/{row['stream']}"].ds
        coords = ds[ch].encoding["coordinates"].split()
        assert {f"{ch}_x_m", f"{ch}_y_m", f"{ch}_sleeper", f"{ch}_side", f"{ch}_quantity"} <= set(coords)
        assert float(ds[f"{ch}_x_m"]) == pytest.approx(row["x_m"]) and str(ds[f"{ch}_side"].values) == row["side"]
        in_ballast = np.isfinite(row["depth_m"])
        assert (f"{ch}_depth_m" in coords) == in_ballast
        if in_ballast:
            assert ds[f"{ch}_depth_m"].attrs["positive"] == "down"
            assert f"in the ballast {row['depth_m']:g} m below" in ds[ch].attrs["long_name"]
        # the access layer hands a channel out as before: values along time, nothing else
        assert list(data_schema.signal(tree, ch).coords) == ["time"]
    d = tree["passages"].ds["direction"]
    assert list(d.attrs["flag_values"]) == [1, -1] and d.attrs["flag_values"].dtype == np.int8
    assert d.attrs["flag_meanings"].split() == ["toward_increasing_x_m", "toward_decreasing_x_m"]
    for key in ("institution", "source", "references", "history"):
        assert tree.attrs[key], key
    assert "/passages replaced" in tree.attrs["history"]


def test_a_place_that_contradicts_the_sensor_table_is_refused(split, tmp_path):
    nc, _ = split
    tree = data_schema.open_campaign(nc).load()
    ch = str(tree["sensors"].ds["channel"].values[0])
    stream = str(tree["sensors"].ds["stream"].values[0])
    ds = tree[f"signals/{stream}"].to_dataset()
    ds[f"{ch}_x_m"] = ds[f"{ch}_x_m"] + 1.0
    tree[f"signals/{stream}"] = ds
    problems = [str(p) for p in data_schema.validate(tree)]
    assert any(p.startswith(f"/signals/{stream}/{ch}_x_m: ") for p in problems), problems
    # and a faithful tree keeps its coordinates through save_campaign
    good = data_schema.open_campaign(nc).load()
    out = data_schema.save_campaign(good, tmp_path / "again.nc")
    back = data_schema.open_campaign(out)
    assert back[f"signals/{stream}"].ds[ch].encoding["coordinates"] == \
        good[f"signals/{stream}"].ds[ch].encoding["coordinates"]
