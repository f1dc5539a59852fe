"""Synthetic traffic and loggers: accelerating trains, the six-axle wagon,
mixed loads, mixed traffic, inverted transducers, raw counts, integer
micrometres with stamp jitter and dropouts, continuous logs, TDMS in m/s2."""
import json
import tomllib
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import xarray as xr

import data_schema
from loadshare.ingest.consist import axle_layout, parse_consist
from loadshare.errors import InputError
from loadshare.ingest.campaign_writer import ingest_campaign
from loadshare.synth import SynthConfig, generate, write_campaign
from loadshare.synth.kinematics import travel_time
from loadshare.synth.traffic import consist_text
from loadshare.synth.vehicles import VEHICLE_EXTRA, train_axles, vehicles

SMALL_TRACK = {"n_sleepers": 17}


def _ingest(folder, out):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ingest_campaign(folder, out, progress=False)
    return data_schema.open_campaign(out)


@pytest.fixture(scope="module")
def braking_mixed(tmp_path_factory):
    """Two trains of a loaded and an empty C70E, one braking at 0.5 m/s2 (+1),
    one accelerating (-1); raw ADC counts, right-hand transducers inverted."""
    cfg = SynthConfig.preset("sandy", n_passages=2, seed=5, consists=["C70E*2"], load_mix=1.0, accel_fraction=1.0,
                             accel_range_mps2=(0.5, 0.5), track=SMALL_TRACK, passage_interval_s=20.0,
                             raw_values="counts", inverted_channels=("*DR*",), n_jobs=1)
    res = generate(cfg)
    out = tmp_path_factory.mktemp("bm") / "bm"
    paths = write_campaign(res, out)
    return cfg, res, paths


def test_accelerating_axles_follow_constant_acceleration(braking_mixed):
    cfg, res, paths = braking_mixed
    truth = json.loads(Path(paths["truth_json"]).read_text())
    s = truth["track"]["sleeper_spacing_m"]
    assert sorted(p["accel_mps2"] for p in truth["passages"]) == [-0.5, 0.5]
    assert {p["direction"] for p in truth["passages"]} == {1, -1}
    A = xr.open_dataset(paths["truth_nc"])
    for i, p in enumerate(truth["passages"]):
        v1, a, d = p["speed_mps"], p["accel_mps2"], p["direction"]
        T1 = p["axle_times_sleeper1_s"][0]
        assert p["sleeper_labels"] == [str(k) for k in range(1, 8)]
        times = np.array(p["axle_times_by_sleeper_s"])
        assert times.shape == (7, 8)
        assert np.array_equal(times[0], p["axle_times_sleeper1_s"])
        # rolled distance since the first axle was above Sleeper 1: v1 tau + a tau^2 / 2;
        # axle j (s_j behind the first) is above Sleeper k (x_k = -(k-1) s) when it equals s_j + d x_k
        x_k = -s * np.arange(7)
        D = np.asarray(p["axle_offset_m"])[None, :] + d * x_k[:, None]
        tau = times - T1
        assert np.abs(v1 * tau + 0.5 * a * tau ** 2 - D).max() < 5e-5
        # the simulated track response follows the same motion: every axle's displacement
        # peak is within 6 ms of its true time, while constant speed misses the last ones by > 50 ms
        m = A["passage"].values == i
        t = A["time"].values[m]
        w_c = A["sleeper_displacement"].values[m][:, :, 1]
        for k in (0, 6):
            err = [t[(np.abs(t - tj) < 0.05)][np.argmax(w_c[np.abs(t - tj) < 0.05, k])] - tj for tj in times[k]]
            assert np.abs(err).max() < 0.006, (i, k, err)
        t_const = T1 + D / v1
        assert np.abs(t_const - times).max() > 0.05
    A.close()


def test_travel_time_closed_form():
    # x(t) = v0 t + a t^2 / 2 solved for t, both signs of a, against the quadratic formula
    for v0, a in ((12.0, 0.4), (12.0, -0.4), (8.0, 0.0)):
        D = np.linspace(0.0, 60.0, 7)
        t = travel_time(D, v0, a)
        ref = D / v0 if a == 0 else (-v0 + np.sqrt(v0 ** 2 + 2 * a * D)) / a
        np.testing.assert_allclose(t, ref, rtol=1e-12, atol=1e-12)
    with pytest.raises(ValueError, match="stops"):
        travel_time(200.0, 10.0, -0.5)


def test_mixed_loads_in_truth_and_amplitudes(braking_mixed):
    cfg, res, paths = braking_mixed
    truth = json.loads(Path(paths["truth_json"]).read_text())
    A = xr.open_dataset(paths["truth_nc"])
    for i, p in enumerate(truth["passages"]):
        assert p["load"] == "M" and sorted(p["wagons_loaded"]) == [False, True]
        assert p["vehicle_loaded"] == p["wagons_loaded"] and p["loaded"] is False
        loads = np.asarray(p["axle_load_kN"])
        av = np.asarray(p["axle_vehicle"])
        for v, flag in enumerate(p["wagons_loaded"]):
            want = 225.6 if flag else 23.8 * 9.81 / 4
            assert np.allclose(loads[av == v], want, rtol=1e-4)
        assert p["axle_vehicle_axle"][5] == [2, 2, "C70E"] and p["axle_vehicle_type"] == ["C70E"] * 8
        # the inner axles of each wagon (2 and 3: no other wagon's axle within 3 m) over Sleeper 4
        m = A["passage"].values == i
        t = A["time"].values[m]
        w = A["sleeper_displacement"].values[m][:, 3, 1]
        t4 = np.asarray(p["axle_times_s"]["4"])
        peak = {v: [w[np.abs(t - t4[j]) < 0.03].max() for j in np.flatnonzero(av == v)[1:3]] for v in (0, 1)}
        loaded = peak[p["wagons_loaded"].index(True)]
        empty = peak[p["wagons_loaded"].index(False)]
        ratio = np.mean(empty) / np.mean(loaded)
        assert ratio == pytest.approx(58.37 / 225.6, abs=0.03)   # about a quarter
    A.close()


def test_inverted_counts_round_trip_through_ingest(braking_mixed, tmp_path):
    cfg, res, paths = braking_mixed
    folder = Path(paths["campaign"])
    sensors = pd.read_csv(folder / "sensors.csv").set_index("channel")
    assert (sensors.loc[[f"SDR{k}" for k in range(1, 8)], "gain"] < 0).all()
    assert (sensors.loc[[f"SDL{k}" for k in range(1, 8)], "gain"] > 0).all()
    # a count of a 16-bit ADC over +-10 V on a 0.5 mm/V LVDT is about 0.15 um
    assert np.abs(sensors.loc["SDL1", "gain"]) == pytest.approx(0.5 * 20 / 2 ** 16, rel=0.15)
    head = (folder / "data" / "run01_modA.csv").read_text().splitlines()
    row = [line for line in head if not line.startswith("#")][5].split(",")
    assert all("." not in cell for cell in row[1:]) and "." in row[0]
    truth = json.loads(Path(paths["truth_json"]).read_text())
    assert truth["sensors"]["inverted"] == [f"SDR{k}" for k in range(1, 8)]
    # the same counts in TDMS are int32 waveforms that the reader gives back exactly
    from nptdms import TdmsFile
    from loadshare.ingest.readers import read_log
    from loadshare.synth.writer import write_tdms_log
    lg = res.logs[0]
    write_tdms_log(tmp_path / "counts.tdms", lg)
    assert TdmsFile.read(tmp_path / "counts.tdms")["modA"]["SDR1"][:].dtype == np.int32
    part = read_log(tmp_path / "counts.tdms").parts[0]
    got = np.concatenate([b.values["SDR1"] for b in part.blocks(["SDR1"])])
    assert np.array_equal(got, lg["channels"]["SDR1"]) and part.dt == pytest.approx(lg["dt_s"])
    tree = _ingest(folder, tmp_path / "c.nc")
    A = xr.open_dataset(paths["truth_nc"])
    t_true = A["time"].values
    for ch, k, j in (("SDR2", 1, 2), ("SDL2", 1, 0), ("SDR6", 5, 2)):
        da = data_schema.signal(tree, ch)
        t, v = da["time"].values, da.values.astype(float)
        ref = np.interp(t, t_true, A["sleeper_displacement"].values[:, k, j], left=np.nan, right=np.nan)
        ok = np.isfinite(ref) & np.isfinite(v)
        # calibrated displacement is positive downward for the inverted transducer too
        assert v[ok].max() > 0.2e-3 and v[ok].max() > -5 * v[ok].min()
        assert np.abs(v[ok] - ref[ok]).std() < 2 * cfg.disp_noise_mm * 1e-3
    A.close()
    tree.close()


def test_six_axle_wagon_layout_and_declaration():
    vs = vehicles()
    names = parse_consist("DF4*2+C70E*3+X6*2+DF4", vs)
    assert names == ["DF4", "DF4", "C70E", "C70E", "C70E", "X6", "X6", "DF4"]
    lay = axle_layout(names, vs)
    assert lay.n_axles == 6 * 2 + 4 * 3 + 6 * 2 + 6
    x6 = vs["X6"]
    assert len(x6.axle_positions_m) == 6
    # two three-axle bogies: 1.75 m within a bogie, 13.0 m between bogie centres
    pos = np.asarray(x6.axle_positions_m)
    assert np.allclose(np.diff(pos[:3]), 1.75) and np.allclose(np.diff(pos[3:]), 1.75)
    assert pos[4] - pos[1] == pytest.approx(13.0)
    assert x6.length_m == pytest.approx(2 * x6.front_overhang_m + pos[-1])
    b = lay.bogie[lay.vehicle_index == 5]
    assert list(b) == [b[0]] * 3 + [b[0] + 1] * 3
    # first X6 axle behind the train's front coupler: 2 DF4 + 3 C70E + overhang
    first = np.flatnonzero(lay.vehicle_index == 5)[0]
    assert lay.offset_m[first] == pytest.approx(2 * 20.5 + 3 * 13.976 + 1.65)
    _, _, loads = train_axles("X6+C70E", [False, True])
    assert np.allclose(loads[:6], 30e3 * 9.81 / 6) and np.allclose(loads[6:], 225.6e3)
    assert VEHICLE_EXTRA["X6"]["can_be_empty"] and not VEHICLE_EXTRA["DF4"]["can_be_empty"]
    # locomotives keep their load in an "empty" train
    _, _, loads = train_axles("DF4+X6", False)
    assert np.allclose(loads[:6], 225.6e3) and np.allclose(loads[6:], 30e3 * 9.81 / 6)
    assert consist_text(names) == "DF4*2+C70E*3+X6*2+DF4"
    cfg = SynthConfig.preset("clean", consists=["DF4*2+C70E*3+X6*2+DF4"])
    assert cfg.consist_list() == ["DF4*2+C70E*3+X6*2+DF4"]


def test_mixed_traffic_draws():
    from loadshare.synth.generate import campaign_manifest
    from loadshare.synth.traffic import draw_passages
    cfg = SynthConfig.preset("clean", traffic="mixed", n_passages=60, seed=2)
    rng = np.random.default_rng(1)
    ps = draw_passages(cfg, rng, np.random.default_rng(2))
    vs = vehicles()
    heads, wagons, rear, loads, acc = [], [], [], set(), []
    for p in ps:
        names = parse_consist(p["consist"], vs)
        assert names == p["vehicles"]
        n_head = next(i for i, n in enumerate(names) if n != "DF4")
        heads.append(n_head)
        body = names[n_head:]
        rear.append(body[-1] == "DF4")
        w = [n for n in body if n != "DF4"]
        wagons.append(len(w))
        assert set(w) <= {"C70E", "X6"} and body == w + ["DF4"] * rear[-1]
        loads.add(p["load"])
        assert len(p["vehicle_loaded"]) == len(names)
        acc.append(p["accel_mps2"])
    assert set(heads) == {1, 2, 3} and min(wagons) >= 3 and max(wagons) <= 10 and any(rear) and not all(rear)
    assert loads == {"L", "E", "M"}
    a = np.abs(acc)
    assert np.any(a == 0) and np.all((a == 0) | ((a >= 0.1) & (a <= 0.5)))
    assert min(acc) < 0 < max(acc)
    assert {p["direction"] for p in ps} == {1, -1}
    # the campaign declares every type the traffic may draw
    man = campaign_manifest(cfg, [], ps[:1])
    assert set(man["vehicles"]) == {"DF4", "C70E", "X6"}
    assert man["vehicles"]["X6"]["axle_positions_m"] == [0.0, 1.75, 3.5, 13.0, 14.75, 16.5]


def test_braking_is_limited_to_keep_the_train_moving():
    from loadshare.synth.generate import build_track, plan_motion
    cfg = SynthConfig.preset("clean", track=SMALL_TRACK)
    tm = build_track(cfg)[0]
    lay = train_axles("DF4*3+X6*10+DF4", True)[1]
    mo = plan_motion(tm, lay, {"direction": 1, "speed_mps": 11.0, "accel_mps2": -0.5}, 5000.0)
    # the last axle leaves the track at no less than half the speed over Sleeper 1
    rest = (tm.x_nodes[-1] - tm.x_nodes[0]) + lay.offset_m[-1] + 0.05
    v_end2 = mo["v0_mps"] ** 2 + 2 * mo["accel_mps2"] * rest
    assert -0.5 < mo["accel_mps2"] < 0 and v_end2 >= (0.5 * 11.0) ** 2 - 1e-9


@pytest.fixture(scope="module")
def continuous_um(tmp_path_factory):
    """Two trains in one continuous log per module: integer micrometres,
    1 % of the cells empty, no passages.csv."""
    cfg = SynthConfig.preset("clean", n_passages=2, seed=3, consists=["C70E"], track=SMALL_TRACK,
                             log_layout="continuous", passage_interval_s=12.0, raw_values="physical",
                             disp_unit="um", dropout_fraction=0.01, write_passages=False, n_jobs=1)
    res = generate(cfg)
    out = tmp_path_factory.mktemp("cu") / "cu"
    paths = write_campaign(res, out)
    return cfg, res, paths


def test_continuous_integer_um_dropout_files(continuous_um):
    cfg, res, paths = continuous_um
    folder = Path(paths["campaign"])
    man = tomllib.loads((folder / "campaign.toml").read_text())
    assert man["daq"]["files"] == ["data/log01_modA.csv", "data/log01_modB.csv", "data/log01_modC.csv"]
    assert set(man["vehicles"]) == {"C70E"}
    assert not (folder / "passages.csv").exists()
    truth = json.loads(Path(paths["truth_json"]).read_text())
    for p in truth["passages"]:
        assert p["files"] == ["log01_modA", "log01_modB", "log01_modC"]
    sensors = pd.read_csv(folder / "sensors.csv").set_index("channel")
    assert sensors.loc["CDL1", "unit"] == "um" and sensors.loc["CDL1", "gain"] == 1
    df = pd.read_csv(folder / "data" / "log01_modA.csv", comment="#")
    t = df["time_s"].to_numpy()
    assert np.allclose(np.diff(t), 1.0 / cfg.disp_rate_hz, rtol=1e-6, atol=1e-9)
    d = df["CDC2"].to_numpy()
    assert 0.005 < np.isnan(d).mean() < 0.015
    assert np.all(d[np.isfinite(d)] == np.round(d[np.isfinite(d)]))
    # quiet track between the two trains (only noise: 3 um RMS)
    end1 = max(max(v) for v in truth["passages"][0]["axle_times_s"].values())
    start2 = min(min(v) for v in truth["passages"][1]["axle_times_s"].values())
    assert start2 - end1 > 5.0
    gap = (t > end1 + 2.0) & (t < start2 - 2.0)
    assert gap.sum() > 1000 and np.nanstd(d[gap]) < 6.0
    assert np.nanmax(d[(t > start2 - 0.5) & (t < start2 + 1.5)]) > 100.0


def test_continuous_integer_um_dropouts_ingest(continuous_um, tmp_path):
    cfg, res, paths = continuous_um
    tree = _ingest(paths["campaign"], tmp_path / "c.nc")
    A = xr.open_dataset(paths["truth_nc"])
    da = data_schema.signal(tree, "CDC2")
    t, v = da["time"].values, da.values.astype(float)
    truth = json.loads(Path(paths["truth_json"]).read_text())
    assert t[0] <= truth["passages"][0]["t_record_start_s"] + 1e-6
    assert t[-1] >= truth["passages"][1]["t_record_end_s"] - 1e-3
    assert 0.005 < np.isnan(v).mean() < 0.015
    ref = np.interp(t, A["time"].values, A["sleeper_displacement"].values[:, 1, 1], left=np.nan, right=np.nan)
    # the truth holds the passages' own windows; between them the track is at rest
    in_pass = np.zeros(t.size, bool)
    for p in truth["passages"]:
        in_pass |= (t >= p["t_record_start_s"]) & (t <= p["t_record_end_s"])
    ref[~in_pass] = 0.0
    ok = np.isfinite(v)
    r = v[ok] - ref[ok]
    assert abs(r.mean()) < 0.5e-6 and r.std() < 2 * cfg.disp_noise_mm * 1e-3   # 1 um steps, 3 um noise
    assert v[ok & in_pass].max() > 0.3e-3
    A.close()
    tree.close()


@pytest.fixture(scope="module")
def jittered(tmp_path_factory):
    cfg = SynthConfig.preset("clean", n_passages=1, seed=8, consists=["C70E"], track=SMALL_TRACK, time_jitter=0.004,
                             n_jobs=1)
    out = tmp_path_factory.mktemp("j") / "j"
    return cfg, write_campaign(generate(cfg), out)


def test_jittered_time_stamps_keep_the_format_rule(jittered):
    cfg, paths = jittered
    for mod, rate in (("modA", cfg.disp_rate_hz), ("modC", cfg.acc_rate_hz)):
        t = pd.read_csv(Path(paths["campaign"]) / "data" / f"run01_{mod}.csv", comment="#")["time_s"].to_numpy()
        dt = 1.0 / rate
        dev = t - (t[0] + dt * np.arange(t.size))
        steps = np.diff(t)
        assert np.all(np.abs(steps - dt) <= 0.01 * dt)       # the format's 1 % rule
        assert np.abs(steps - dt).max() > 0.004 * dt          # but the stamps do jitter
        assert np.abs(dev).max() <= 2 * 0.004 * dt + 1e-8     # around the uniform sample clock


def test_jittered_time_stamps_ingest(jittered, tmp_path):
    cfg, paths = jittered
    tree = _ingest(paths["campaign"], tmp_path / "j.nc")
    da = data_schema.signal(tree, "CDC2")
    assert da.size > 1000
    tree.close()


def test_tdms_physical_acceleration_in_m_s2(tmp_path):
    from nptdms import TdmsFile
    kw = dict(n_passages=1, seed=4, consists=["C70E"], track=SMALL_TRACK, n_jobs=1)
    ref = generate(SynthConfig.preset("sandy", **kw))
    cfg = SynthConfig.preset("sandy", fmt="tdms", raw_values="physical", acc_unit="m/s2", **kw)
    paths = write_campaign(generate(cfg), tmp_path / "t")
    sensors = pd.read_csv(tmp_path / "t" / "sensors.csv").set_index("channel")
    assert sensors.loc["SBA4L", "unit"] == "m/s2" and sensors.loc["SBA4L", "gain"] == 1
    f = TdmsFile.read(tmp_path / "t" / "data" / "run01_modC.tdms")
    ch = f["modC"]["SBA4L"]
    assert ch.properties["unit_string"] == "m/s2" and ch.properties["wf_increment"] == pytest.approx(1 / 5000)
    assert TdmsFile.read(tmp_path / "t" / "data" / "run01_modA.tdms")["modA"]["SDL1"].properties[
        "wf_increment"] == pytest.approx(1 / 2000)
    # same seed, same signal: the volts-in-g campaign calibrated and converted with standard gravity
    lg = next(lg for lg in ref.logs if lg["module"] == "modC")
    c = next(c for c in ref.channels if c.name == "SBA4L")
    g_ref = (c.gain * lg["channels"]["SBA4L"] + c.offset) * 9.80665
    lsb = 2 * 10.0 / 2 ** 16 * abs(c.gain) * 9.80665
    assert np.abs(ch[:] - g_ref).max() < 1.01 * lsb
    assert 3.0 < np.abs(ch[:]).max() < 20.0   # m/s2: ballast acceleration peaks of some tenths of g to 2 g
    tree = _ingest(tmp_path / "t", tmp_path / "t.nc")
    da = data_schema.signal(tree, "SBA4L")
    np.testing.assert_allclose(da.values, ch[:], rtol=1e-6, atol=1e-5)
    tree.close()


def test_bad_traffic_and_logger_options():
    with pytest.raises(InputError, match="traffic"):
        SynthConfig.preset("clean", traffic="rush-hour")
    with pytest.raises(InputError, match="mixed traffic draws"):
        SynthConfig.preset("clean", traffic="mixed", consists=["DF4"])
    with pytest.raises(InputError, match="time_jitter"):
        SynthConfig.preset("clean", time_jitter=0.02)
    with pytest.raises(InputError, match="fmt='csv'"):
        SynthConfig.preset("clean", fmt="tdms", dropout_fraction=0.01)
    with pytest.raises(InputError, match="acceleration range"):
        SynthConfig.preset("clean", accel_range_mps2=(0.5, 0.1))
    with pytest.raises(InputError, match="wagon_types"):
        SynthConfig.preset("clean", traffic="mixed", wagon_types=("DF4",))
    with pytest.raises(InputError, match="matches no channel"):
        generate(SynthConfig.preset("clean", n_passages=1, consists=["C70E"], inverted_channels=("XX*",),
                                    track=SMALL_TRACK))


def test_cli_traffic_and_logger_options(tmp_path, capsys):
    from loadshare.commands import cli
    from loadshare.commands.synth import config_from_args
    args = cli.build_parser().parse_args(
        ["synth", str(tmp_path / "x"), "--traffic", "mixed", "--accel", "0.2", "0.3", "--accel-fraction", "1",
         "--brake-fraction", "0.25", "--load-mix", "0.5", "--logs", "continuous", "--passages-per-log", "3",
         "--raw", "counts", "--disp-unit", "um", "--acc-unit", "m/s2", "--inverted", "*DR*", "--inverted", "SDL1",
         "--time-jitter", "0.003", "--dropouts", "0.01", "--interval", "40", "--no-passages-csv"])
    cfg = config_from_args(args)
    assert (cfg.traffic, cfg.accel_range_mps2, cfg.accel_p, cfg.brake_fraction, cfg.load_mix_p) == \
        ("mixed", (0.2, 0.3), 1.0, 0.25, 0.5)
    assert (cfg.log_layout, cfg.passages_per_log, cfg.raw_values, cfg.disp_unit, cfg.acc_unit) == \
        ("continuous", 3, "counts", "um", "m/s2")
    assert cfg.inverted_channels == ("*DR*", "SDL1") and cfg.time_jitter == 0.003 and cfg.dropout_fraction == 0.01
    assert cfg.interval_s == 40.0 and not cfg.write_passages
    defaults = config_from_args(cli.build_parser().parse_args(["synth", str(tmp_path / "y"), "--logs",
                                                               "continuous"]))
    assert defaults.interval_s == 30.0 and defaults.accel_p == 0.0 and defaults.load_mix_p == 0.0
    mixed = config_from_args(cli.build_parser().parse_args(["synth", str(tmp_path / "z"), "--traffic", "mixed"]))
    assert mixed.accel_p == 0.5 and mixed.load_mix_p == pytest.approx(1 / 3) and mixed.interval_s == 300.0
    rc = cli.main(["synth", str(tmp_path / "bad"), "--time-jitter", "0.5"])
    assert rc == 2 and "time_jitter" in capsys.readouterr().err
    assert not (tmp_path / "bad").exists()
