"""The public API: a campaign from a folder or file to frozen results."""
import dataclasses
import json

import numpy as np
import pytest

import data_schema
import loadshare
from loadshare.errors import InputError
from loadshare.models import GaussianSharing, WinklerSharing
from loadshare.results import TIDY_COLUMNS, plain
from loadshare.sharing import ShareConfig, compute_sharing
from synth_campaigns import campaign

N_BOOT = 40


@pytest.fixture(scope="module")
def nc():
    path, _, _ = campaign("clean")
    return path


@pytest.fixture(scope="module")
def camp(nc):
    # in memory: the tests open the same file by path too
    return loadshare.open(nc, in_memory=True)


def test_open_a_campaign_file(camp, nc):
    assert camp.file is None and camp.source == nc
    with loadshare.open(nc) as lazy:
        assert lazy.file == nc
        assert set(lazy.sensors["quantity"]) >= {"displacement"}
        assert lazy.to_xarray() is lazy.tree
        assert lazy.sensors.equals(camp.sensors)


def test_open_a_raw_folder_in_memory_and_to_a_cache(tmp_path):
    _, _, folder = campaign("clean")
    mem = loadshare.open(folder)
    assert mem.file is None and mem.source == folder
    cache = tmp_path / "c.nc"
    with loadshare.open(folder, cache=cache) as c:
        assert c.file == cache
        assert len(loadshare.find_passages(c)) == len(loadshare.find_passages(mem)) == 5
    stamp = cache.stat().st_mtime_ns
    loadshare.open(folder, cache=cache).close()  # newer than the folder: reused, not ingested again
    assert cache.stat().st_mtime_ns == stamp
    with pytest.raises(InputError, match="no such file"):
        loadshare.open(tmp_path / "missing")
    with pytest.raises(InputError, match="raw campaign folders"):
        loadshare.open(cache, format="csv")


def test_passages_are_a_tidy_frozen_result(camp):
    ps = loadshare.find_passages(camp)
    df = ps.to_dataframe()
    assert tuple(df.columns) == TIDY_COLUMNS
    assert not df.duplicated(["passage", "axle", "sleeper", "quantity", "estimate"]).any()
    p = ps[0]
    t = df[(df.passage == p.passage) & (df.quantity == "axle_time") & (df.axle == 1)]
    assert np.allclose(t["value"].to_numpy(), p.axle_time_s[1])
    assert json.loads(ps.to_json())["passages"][0]["passage"] == p.passage
    assert ps.to_xarray().sizes["passage"] == len(ps)
    with pytest.raises(dataclasses.FrozenInstanceError):
        ps.passages = ()


@pytest.fixture(scope="module")
def sh(camp):
    return loadshare.share(camp, n_boot=N_BOOT)


def test_share_gives_todays_numbers(camp, sh):
    want = plain(compute_sharing(camp.tree, ShareConfig(n_boot=N_BOOT)).to_json())
    got = sh.to_dict()
    assert {k: got[k] for k in want} == want
    assert json.loads(sh.to_json()) == got
    with pytest.raises(dataclasses.FrozenInstanceError):
        sh.result = None


def test_share_takes_a_path_and_the_estimators_given(nc, sh):
    given = [GaussianSharing(), WinklerSharing(axle_x_m=(0.0,))]
    by_path = loadshare.share(nc, n_boot=N_BOOT, estimators=given, rail_seat=lambda tree, res: [])
    assert by_path.single == sh.single and by_path.dual == sh.dual
    assert set(by_path.models) == {"eq1_single", "winkler_sharing"}
    assert by_path.models["eq1_single"] == sh.models["eq1_single"]
    assert by_path.models["winkler_sharing"]["u"] > 0 and by_path.models["winkler_sharing"]["r2"] > 0.9
    assert not hasattr(given[0], "sigma_")  # cloned: the given ones stay unfitted
    assert by_path.result.rail_seat == []
    assert "lambda" in by_path.to_dict()["chain"]["rail_seat"]


def test_sharing_tables(sh):
    df = sh.to_dataframe()
    assert tuple(df.columns) == TIDY_COLUMNS
    assert not df.duplicated(["passage", "axle", "sleeper", "quantity", "estimate"]).any()
    single = df[(df.quantity == "single_ratio") & (df.estimate == "influence_line")]
    assert single["value"].sum() == pytest.approx(100.0)
    assert list(single["sleeper"]) == sh.single["sleepers"]
    ds = sh.to_xarray()
    assert float(ds["dual_ratio_pct"].sum()) == pytest.approx(200.0)
    assert (ds["single_ci95_low_pct"] <= ds["single_ratio_pct"]).all()
    loads = df[df.quantity == "axle_load"]
    assert loads["passage"].nunique() == len(sh.result.passages)


def test_bad_settings_are_one_line_errors(camp):
    with pytest.raises(InputError, match="unknown sharing setting.*n_bot") as e:
        loadshare.share(camp, n_bot=10)
    assert e.value.key == "n_bot"
    with pytest.raises(InputError, match="unknown influence step 'nope'"):
        loadshare.share(camp, influence="nope", n_boot=N_BOOT)
    with pytest.raises(InputError, match="unknown effect"):
        loadshare.loop(camp, effects=("no_such_effect",))
    with pytest.raises(InputError, match="unknown loop setting"):
        loadshare.loop(camp, rate=3)
    with pytest.raises(InputError, match="expected a campaign path"):
        loadshare.share(42)


def test_report_writes_html(camp, sh, tmp_path):
    out = loadshare.report(camp, tmp_path / "r.html", sharing=sh)
    assert out.html.read_text().lstrip().lower().startswith("<!doctype html")
    assert out.pdf is None


def test_stage_packages_stay_importable_and_callable():
    import loadshare.loop.effects
    from loadshare.loop import LoopSettings

    assert callable(loadshare.loop) and callable(loadshare.report)
    assert loadshare.loop.LoopSettings is LoopSettings
    assert callable(loadshare.dem.validate)


def test_dem_validate_one_sleeper_and_passage(monkeypatch):
    """The wiring only (the bed's physics is tested in test_dem_bridge): a stand-in
    bed that answers the load with a spring of 80 kN/mm and a still bed."""
    import xarray as xr

    from loadshare.dem import sphere_slice
    from test_dem_bridge import _tiny_campaign

    seen = {}

    def spring_bed(t, load, cfg):
        seen["cfg"] = cfg
        t = np.asarray(t) - t[0]
        return xr.Dataset({"sleeper_displacement_m": ("time", np.asarray(load) / 8e7),
                           "ballast_acceleration_m_s2": ("time", np.zeros(t.size)),
                           "rail_seat_load_N": ("time", np.asarray(load))}, coords={"time": t})

    monkeypatch.setattr(sphere_slice, "simulate_ballast_bed", spring_bed)
    v = loadshare.dem.validate(_tiny_campaign(), "4", "P1", duration_s=0.6, grain_diameter_m=0.03)
    assert seen["cfg"].grain_diameter_m == 0.03 and seen["cfg"].max_duration_s == 0.6
    assert seen["cfg"].accelerometer_depth_m == 0.2  # the campaign's accelerometer
    assert v.comparison["channels"]["rail_seat_load"] == "RSL4"
    # the tiny campaign's displacement is 1 mm per 80 kN: the spring reproduces it
    assert v.comparison["displacement_rmse_mm"] < 0.02
    df = v.to_dataframe()
    assert tuple(df.columns) == TIDY_COLUMNS and (df.quantity == "displacement_rmse_mm").sum() == 1
    assert "simulated_sleeper_displacement_m" in v.to_xarray()
    assert json.loads(v.to_json())["passage"] == "P1"
    # the accelerations are compared in the band the load's force fills, and the bed saw it
    assert v.comparison["acceleration_band"]["upper_hz"] == seen["cfg"].accel_lowpass_hz
    given = loadshare.dem.validate(_tiny_campaign(), "4", "P1", duration_s=0.6, band=150, keep_load_noise=True)
    assert seen["cfg"].accel_lowpass_hz == 150.0 and given.comparison["acceleration_band"]["why"] == "given"
    with pytest.raises(InputError, match="unknown ballast bed setting"):
        loadshare.dem.validate(_tiny_campaign(), "4", "P1", grains=3)
    with pytest.raises(InputError, match="band"):
        loadshare.dem.validate(_tiny_campaign(), "4", "P1", band="wide")
