"""The campaign layout: validation finds every problem, saving is atomic,
passages are replaced in place, and the package stands alone."""
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

import data_schema
from data_schema import layout


def _tree(n=1000, rate=2000.0):
    """A minimal valid campaign built with data_schema alone."""
    t = np.arange(n) / rate
    sig = xr.Dataset(coords={"time": ("time", t, {"units": "seconds since 2021-06-14T10:22:03Z",
                                                 "standard_name": "time"})})
    for ch, q, u in (("SDL1", "displacement", "m"), ("LOAD4", "rail_seat_load", "N")):
        sig[ch] = ("time", np.sin(t).astype(np.float32),
                   {"units": u, "long_name": layout.long_name(ch, q, "1", "L"), "quantity": q, "sleeper": "1"})
    sig.attrs = {"sample_rate_hz": rate, "files": "data/a.csv"}
    sensors = data_schema.sensors_dataset(["SDL1", "LOAD4"], ["displacement", "rail_seat_load"], ["mm", "kN"],
                                          ["1", "1"], [0.0, 0.0], [-0.75, -0.75], ["L", "L"],
                                          stream=["rate_2000hz"] * 2)
    vehicles = data_schema.vehicles_dataset({"C70E": dict(axle_positions_m=[0, 1.83, 9.21, 11.04], axle_load_N=225.6e3,
                                                          front_overhang_m=1.468, length_m=13.976)})
    root = xr.Dataset(attrs={"Conventions": "CF-1.10", "title": "t", "campaign_id": "X", "start_time":
                             "2021-06-14T10:22:03Z", "track_sleeper_spacing_m": 0.6, "manifest_json": "{}",
                             "loadshare_version": "0", "ingest_time": "2021-06-14T10:22:03Z", "history": ""})
    return xr.DataTree.from_dict({
        "/": root, "/sensors": sensors, "/signals/rate_2000hz": sig, "/vehicles": vehicles,
        "/provenance": data_schema.provenance_dataset(["data/a.csv"], ["0" * 64], [10], ["csv"]),
        "/quality": data_schema.quality_dataset([]),
    })


def _passages(consist="C70E*2", direction=(1, -1)):
    return data_schema.passages_dataset(["A", "B"], [0.1, 0.3], [0.2, 0.45], [consist, "C70E"], list(direction),
                                        source="data", speed_mps=[16.0, 17.5],
                                        axle_time_s=np.full((2, 8, 1), 0.15), sleeper_label=["1"],
                                        axle_offset_m=np.zeros((2, 8)), axle_vehicle=np.full((2, 8), "C70E"))


def test_a_valid_tree_has_no_problem():
    assert data_schema.validate(_tree()) == []


def test_every_problem_is_reported_at_once():
    tree = _tree()
    sig = tree["signals/rate_2000hz"].to_dataset()
    t = sig["time"].values.copy()
    t[10] = t[9]
    sig = sig.assign_coords(time=("time", t, sig["time"].attrs))
    sig["SDL1"].attrs["units"] = "mm"
    tree["signals/rate_2000hz"] = xr.DataTree(sig)
    sensors = tree["sensors"].to_dataset()
    sensors["quantity"] = ("channel", np.array(["strain", "rail_seat_load"], dtype=object))
    sensors["side"] = ("channel", np.array(["L", "Q"], dtype=object))
    tree["sensors"] = xr.DataTree(sensors)
    tree["passages"] = xr.DataTree(_passages(consist="C70E+X9", direction=(1, 2)))
    tree.attrs = {k: v for k, v in tree.attrs.items() if k != "campaign_id"} | {"start_time": "soon"}
    problems = [str(p) for p in data_schema.validate(tree)]
    expected = ["/@campaign_id", "/@start_time", "/sensors/quantity[SDL1]", "/sensors/side[LOAD4]",
                "/signals/rate_2000hz/time: not strictly increasing", "/passages/direction[B]",
                "/passages/consist[A]: names unknown vehicle 'X9'"]
    for e in expected:
        assert any(p.startswith(e) for p in problems), (e, problems)
    quick = [str(p) for p in data_schema.validate(tree, deep=False)]
    assert not any("strictly increasing" in p for p in quick) and len(quick) == len(problems) - 1


def test_sensor_without_signal_and_signal_without_sensor():
    tree = _tree()
    sig = tree["signals/rate_2000hz"].to_dataset().rename({"LOAD4": "LOAD9"})
    tree["signals/rate_2000hz"] = xr.DataTree(sig)
    problems = [str(p) for p in data_schema.validate(tree)]
    assert any(p.startswith("/sensors/stream[LOAD4]: no signal variable") for p in problems)
    assert any(p.startswith("/signals/rate_2000hz/LOAD9: signal has no row") for p in problems)


def test_save_is_atomic_and_refuses_invalid(tmp_path):
    out = tmp_path / "c.nc"
    data_schema.save_campaign(_tree(), out)
    back = data_schema.open_campaign(out)
    assert data_schema.validate(back) == []
    np.testing.assert_array_equal(data_schema.signal(back, "SDL1").values,
                                  np.sin(np.arange(1000) / 2000.0).astype(np.float32))
    bad = _tree()
    bad.attrs = {}
    with pytest.raises(data_schema.SchemaError) as e:
        data_schema.save_campaign(bad, tmp_path / "d.nc")
    assert "/@Conventions" in str(e.value)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.nc"]


def test_write_passages_replaces_the_group(tmp_path):
    out = tmp_path / "c.nc"
    tree = _tree()
    tree["passages"] = xr.DataTree(_passages())
    data_schema.save_campaign(tree, out)
    new = data_schema.passages_dataset(["Z"], [0.05], [0.4], ["C70E"], [-1], source="data", speed_mps=[20.0])
    data_schema.write_passages(out, new)
    back = data_schema.open_campaign(out)
    pf = data_schema.passages_frame(back)
    assert list(pf.index) == ["Z"] and pf.loc["Z", "speed_mps"] == 20.0 and pf.loc["Z", "direction"] == -1
    assert "axle_time_s" not in back["passages"].ds
    assert data_schema.validate(back) == []
    np.testing.assert_array_equal(data_schema.signal(back, "LOAD4").values,
                                  np.sin(np.arange(1000) / 2000.0).astype(np.float32))
    with pytest.raises(data_schema.SchemaError):
        data_schema.write_passages(out, data_schema.passages_dataset(["Y"], [0.0], [0.1], ["NOPE"], [1],
                                                                     source="data"))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.nc"]
    assert list(data_schema.passages_frame(data_schema.open_campaign(out)).index) == ["Z"]


def test_helpers_and_vehicles():
    tree = _tree()
    assert data_schema.streams(tree) == {"rate_2000hz": 2000.0}
    v = data_schema.vehicles(tree)["C70E"]
    assert v["axle_positions_m"] == (0.0, 1.83, 9.21, 11.04) and v["length_m"] == 13.976
    assert data_schema.passages_frame(tree).empty
    with pytest.raises(KeyError):
        data_schema.signal(tree, "NOPE")


def test_open_errors(tmp_path):
    with pytest.raises(data_schema.CampaignFileError):
        data_schema.open_campaign(tmp_path / "none.nc")
    (tmp_path / "t.nc").write_text("text")
    with pytest.raises(data_schema.CampaignFileError):
        data_schema.open_campaign(tmp_path / "t.nc")


def test_stream_names():
    assert layout.stream_name(2000.0, set()) == "rate_2000hz"
    assert layout.stream_name(2000.0, {"rate_2000hz"}) == "rate_2000hz_2"
    assert layout.stream_name(1666.6667, set()) == "rate_1666p67hz"


def test_package_does_not_import_loadshare():
    code = "import sys, data_schema; print(json.dumps(sorted(m for m in sys.modules if m.startswith('loadshare'))))"
    root = str(Path(__file__).resolve().parents[1])
    r = subprocess.run([sys.executable, "-c", "import json; " + code], capture_output=True, text=True, check=True,
                       env=dict(os.environ, PYTHONPATH=root), cwd=root)
    assert json.loads(r.stdout) == []


def test_quality_kinds_and_files_are_checked():
    tree = _tree()
    ok = [dict(channel="SDL1", stream="rate_2000hz", kind="unit_note", file="data/a.csv", detail="noted"),
          dict(channel="SPARE", stream="", kind="ignored_channel", file="data/a.csv", detail="not in sensors.csv"),
          dict(channel="LOAD4", stream="rate_2000hz", kind="unit_mismatch", file="data/a.csv", detail="g vs kN"),
          dict(channel="", stream="rate_2000hz", kind="file_gap", t_start_s=0.1, t_end_s=0.2, detail="gap")]
    tree["quality"] = xr.DataTree(data_schema.quality_dataset(ok))
    assert data_schema.validate(tree) == []
    bad = ok + [dict(channel="SDL1", kind="unit_trouble", detail="?"),
                dict(channel="SDL1", kind="dead", file="data/elsewhere.csv", detail="?")]
    tree["quality"] = xr.DataTree(data_schema.quality_dataset(bad))
    problems = [str(p) for p in data_schema.validate(tree)]
    assert len(problems) == 2, problems
    assert problems[0].startswith("/quality/kind[4]: 'unit_trouble' is not one of") and "unit_note" in problems[0]
    assert problems[1].startswith("/quality/file[5]: 'data/elsewhere.csv' is not a file of /provenance")


def test_quality_without_a_file_column_is_still_valid():
    tree = _tree()
    q = data_schema.quality_dataset([dict(channel="SDL1", kind="dead", detail="flat")]).drop_vars("file")
    tree["quality"] = xr.DataTree(q)
    assert data_schema.validate(tree) == []


def test_signal_keeps_its_time_without_a_time_index(tmp_path):
    """A campaign opened for window-by-window reading keeps each signal's
    seconds: only the per-channel scalar coordinates are dropped."""
    out = tmp_path / "c.nc"
    data_schema.save_campaign(_tree(), out)
    full = data_schema.signal(data_schema.open_campaign(out), "SDL1")
    lazy = data_schema.signal(data_schema.open_campaign(out, time_index=False), "SDL1")
    np.testing.assert_array_equal(lazy["time"].values, np.arange(1000) / 2000.0)
    np.testing.assert_array_equal(lazy["time"].values, full["time"].values)
    assert set(lazy.coords) == {"time"}


def test_scalar_text_variable_round_trips(tmp_path):
    """A 0-d string variable (a channel's text coordinate) is written whole on
    the netCDF4 installed, and reads back in netCDF4 and in xarray."""
    import netCDF4

    from data_schema.store import assign_scalar_text

    path = tmp_path / "s.nc"
    with netCDF4.Dataset(path, "w") as ds:
        assign_scalar_text(ds.createVariable("side", str, ()), "left")
    with netCDF4.Dataset(path) as ds:
        assert ds["side"].getValue() == "left"
    with xr.open_dataset(path) as ds:
        assert str(ds["side"].values) == "left"
