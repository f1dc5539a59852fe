"""Synthetic campaigns: field-format round trip, effects, determinism, TDMS, CLI."""
import json
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import xarray as xr

from loadshare.errors import InputError
from loadshare.synth import SynthConfig, generate, write_campaign

SMALL = dict(n_passages=2, seed=7, consists=["DF4+C70E"], passage_interval_s=60.0)

EFFECTS = [
    {"effect": "voided_sleeper", "sleeper": "3", "gap_mm": 0.4},
    {"effect": "channel_gain", "channel": "CDC2", "factor": 1.1},
    {"effect": "time_offset", "module": "modB", "offset_ms": 12.0},
    {"effect": "transducer_drift", "channel": "CDL6", "rate_mm_per_s": 0.002},
    {"effect": "lateral_imbalance", "fraction": 0.55},
]


def read_campaign(folder):
    """A minimal reader of the field format (independent of the generator)."""
    folder = Path(folder)
    with open(folder / "campaign.toml", "rb") as fh:
        manifest = tomllib.load(fh)
    sensors = pd.read_csv(folder / "sensors.csv", dtype={"sleeper": str})
    logs = {}
    for rel in manifest["daq"]["files"]:
        path = folder / rel
        with open(path) as fh:
            header = next(line for line in fh if not line.startswith("#"))
        sep = ";" if header.count(";") > header.count(",") else ","
        logs[rel] = pd.read_csv(path, comment="#", sep=sep)
    return manifest, sensors, logs


def calibrated(sensors, logs):
    """channel -> (time_s, physical value) concatenated over the logs."""
    out = {}
    cal = sensors.set_index("channel")
    for df in logs.values():
        for ch in df.columns[1:]:
            g, o = cal.loc[ch, "gain"], cal.loc[ch, "offset"]
            t, v = out.get(ch, (np.array([]), np.array([])))
            out[ch] = (np.r_[t, df["time_s"].to_numpy()], np.r_[v, g * df[ch].to_numpy() + o])
    return out


@pytest.fixture(scope="module")
def clean_campaign(tmp_path_factory):
    cfg = SynthConfig.preset("clean", delimiter=";", **SMALL)
    res = generate(cfg)
    out = tmp_path_factory.mktemp("c") / "clean"
    paths = write_campaign(res, out)
    return cfg, res, paths


@pytest.fixture(scope="module")
def effect_campaign(tmp_path_factory):
    cfg = SynthConfig.preset("clean", effects=EFFECTS, **SMALL)
    res = generate(cfg)
    out = tmp_path_factory.mktemp("e") / "withfx"
    paths = write_campaign(res, out)
    return cfg, res, paths


def test_round_trip_calibrated_equals_truth(clean_campaign):
    cfg, res, paths = clean_campaign
    manifest, sensors, logs = read_campaign(paths["campaign"])
    assert manifest["campaign"]["section"] == "clean"
    assert manifest["track"]["sleeper_spacing_m"] == 0.6
    assert manifest["vehicles"]["C70E"]["axle_positions_m"] == [0.0, 1.83, 9.21, 11.04]
    assert set(sensors["quantity"]) == {"displacement", "acceleration", "rail_seat_load"}
    assert sorted(sensors["sleeper"].unique()) == [str(k) for k in range(1, 8)]
    s1 = sensors.set_index("channel")
    assert s1.loc["CDL4", "x_m"] == pytest.approx(-1.8) and s1.loc["CDR4", "y_m"] == pytest.approx(0.75)
    assert np.isfinite(s1.loc["CBA4L", "depth_m"]) and 0.1 <= s1.loc["CBA4L", "depth_m"] <= 0.15
    assert len(logs) == 3 * cfg.n_passages
    for df in logs.values():
        dt = np.diff(df["time_s"].to_numpy())
        assert np.all(dt > 0) and np.allclose(dt, dt[0], rtol=1e-2)
    cal = calibrated(sensors, logs)
    truth = xr.open_dataset(paths["truth_nc"])
    t_true = truth["time"].to_numpy()
    disp = truth["sleeper_displacement"].to_numpy() * 1e3  # mm
    for k in (1, 4, 7):
        for j, side in enumerate("LCR"):
            t, v = cal[f"CD{side}{k}"]
            assert np.allclose(t, t_true, atol=1e-6)
            resid = v - disp[:, k - 1, j]
            assert abs(resid.mean()) < 1e-3
            assert 0.5 * cfg.disp_noise_mm < resid.std() < 2.0 * cfg.disp_noise_mm
    load = truth["rail_seat_load"].to_numpy() / 1e3
    t, v = cal["CPL4"]
    assert np.std(v - load[:, 0]) < 2.0 * cfg.load_noise_kN
    assert v.max() > 20.0     # kN: a real rail-seat load peak under a 112.8 kN wheel
    # displacement positive downward: the peaks under the axles are positive
    assert disp.max() > 0.5 and disp.max() > -5 * disp.min()
    truth.close()


def test_passages_csv_and_truth_passages(clean_campaign):
    cfg, res, paths = clean_campaign
    pas = pd.read_csv(Path(paths["campaign"]) / "passages.csv")
    assert list(pas.columns) == ["passage", "t_start_s", "t_end_s", "consist", "direction", "speed_kmh"]
    assert set(pas["direction"]) <= {1, -1}
    assert np.all(pas["speed_kmh"] % 5 == 0)
    truth = json.loads(Path(paths["truth_json"]).read_text())
    for row, tp in zip(pas.itertuples(), truth["passages"]):
        assert abs(row.speed_kmh - tp["speed_mps"] * 3.6) <= 2.5 + 1e-9
        times = np.array(tp["axle_times_s"]["1"])
        assert row.t_start_s < times.min() and times.max() < row.t_end_s
        assert len(times) == 10  # DF4 (6) + C70E (4)
        # quiet lead-in and lead-out of at least 1 s around the train
        assert times.min() - tp["t_record_start_s"] > 1.0
        # the axle times follow the geometry: a +1 train passes sleeper 7 (x = -3.6 m) before sleeper 1
        t7 = np.array(tp["axle_times_s"]["7"])
        dt = (times - t7) * tp["direction"]
        assert np.allclose(dt, 3.6 / tp["speed_mps"], rtol=1e-5)
    assert truth["single_axle"]["labels"] == ["3'", "2'", "1", "2", "3"]


def test_negative_direction_passage():
    res = generate(SynthConfig.preset("sandy", n_passages=1, seed=4, consists=["DF4"], direction_mix=0.0))
    p = res.passages[0]
    assert p["direction"] == -1
    t1, t7 = np.array(p["axle_times_s"]["1"]), np.array(p["axle_times_s"]["7"])
    assert np.all(t1 < t7)     # coming from +x, the train meets sleeper 1 first
    A = res.truth_arrays
    d = A["sleeper_displacement"][:, :, 1]
    for k, ta in ((0, t1), (6, t7)):
        w = np.abs(A["time"] - ta[0]) < 0.1
        t_peak = A["time"][w][np.argmax(d[w, k])]
        # the bogie's next axle pulls the peak a little behind the first axle
        assert -0.001 <= t_peak - ta[0] < 0.03
        assert np.interp(ta, A["time"], d[:, k]).min() > 0.8 * d[:, k].max()


def test_effects_in_truth_not_in_campaign(effect_campaign, clean_campaign):
    cfg, res, paths = effect_campaign
    folder = Path(paths["campaign"])
    words = ["voided", "void", "effect", "drift", "offset_ms", "imbalance", "gap_mm", "channel_gain", "time_offset"]
    for f in folder.rglob("*"):
        if f.is_file() and f.suffix in (".toml", ".csv"):
            head = f.read_text()[:20000].lower()
            for w in words:
                assert w not in head, (f, w)
    truth = json.loads(Path(paths["truth_json"]).read_text())
    assert [e["effect"] for e in truth["effects"]] == [e["effect"] for e in EFFECTS]
    ref = json.loads(Path(clean_campaign[2]["truth_json"]).read_text())
    # the voided sleeper carries less of an axle standing above it
    assert truth["single_axle"]["by_sleeper"]["3"]["share_pct"][2] < \
        ref["single_axle"]["by_sleeper"]["3"]["share_pct"][2] - 5
    # lateral imbalance: 55 % on the left wheel; roll balance of the rigid sleepers,
    # sum (R_L - R_R) y_ballast = (F_L - F_R) y_rail_seat, sets the left halves' share
    b = truth["single_axle"]["by_sleeper"]["1"]
    left = sum(b["left_half_pct"]) / (sum(b["left_half_pct"]) + sum(b["right_half_pct"]))
    assert left == pytest.approx(0.5 + 0.05 * 0.75 / 0.625, abs=0.005)
    manifest, sensors, logs = read_campaign(folder)
    s = sensors.set_index("channel")
    assert s.loc["CDC2", "gain"] == pytest.approx(1.1 * truth["sensors"]["true_gain"]["CDC2"], rel=1e-5)
    # the modB clock is 12 ms ahead of modA
    a = logs["data/run01_modA.csv"]["time_s"].iloc[0]
    bt = logs["data/run01_modB.csv"]["time_s"].iloc[0]
    assert bt - a == pytest.approx(0.012, abs=1e-6)
    assert truth["sensors"]["clock_offset_s"]["run01_modB"] == pytest.approx(0.012)
    # the drifting transducer: calibrated minus truth grows at the drift rate
    cal = calibrated(sensors, logs)
    tds = xr.open_dataset(paths["truth_nc"])
    t, v = cal["CDL6"]
    resid = v - tds["sleeper_displacement"].to_numpy()[:, 5, 0] * 1e3
    slope = np.polyfit(t, resid, 1)[0]
    assert slope == pytest.approx(0.002, rel=0.05)
    # the wrong gain scales the calibrated channel
    t, v = cal["CDC2"]
    d = tds["sleeper_displacement"].to_numpy()[:, 1, 1] * 1e3
    big = d > 0.3
    assert np.median(v[big] / d[big]) == pytest.approx(1.1, rel=0.01)
    tds.close()


def test_deterministic_for_a_seed():
    kw = dict(n_passages=1, consists=["DF4"], passage_interval_s=30.0)
    a = generate(SynthConfig.preset("sandy", seed=11, **kw))
    b = generate(SynthConfig.preset("sandy", seed=11, **kw))
    c = generate(SynthConfig.preset("sandy", seed=12, **kw))
    for la, lb in zip(a.logs, b.logs):
        for ch in la["channels"]:
            assert np.array_equal(la["channels"][ch], lb["channels"][ch])
    assert a.truth == b.truth
    assert any(not np.array_equal(la["channels"][ch], lc["channels"][ch]) if la["n"] == lc["n"] else True
               for la, lc in zip(a.logs, c.logs) for ch in la["channels"])


def test_tdms_output_has_waveform_properties(tmp_path):
    from nptdms import TdmsFile
    cfg = SynthConfig.preset("sandy", fmt="tdms", n_passages=1, seed=2, consists=["DF4"],
                             effects=[{"effect": "time_offset", "log": "run01_modC", "offset_ms": -5}])
    res = generate(cfg)
    paths = write_campaign(res, tmp_path / "t")
    manifest = tomllib.loads((tmp_path / "t" / "campaign.toml").read_text())
    sensors = pd.read_csv(tmp_path / "t" / "sensors.csv")
    seen = {}
    for rel in manifest["daq"]["files"]:
        assert rel.endswith(".tdms")
        f = TdmsFile.read(tmp_path / "t" / rel)
        for g in f.groups():
            for ch in g.channels():
                pr = ch.properties
                assert pr["unit_string"] == "V"
                seen[ch.name] = (pr["wf_start_offset"], pr["wf_increment"], ch[:])
    assert set(seen) == set(sensors["channel"])
    assert seen["SBA4L"][1] == pytest.approx(1 / 5000) and seen["SDL1"][1] == pytest.approx(1 / 2000)
    assert seen["SBA4L"][0] - seen["SDL1"][0] == pytest.approx(-0.005, abs=1e-9)
    lg = next(lg for lg in res.logs if lg["module"] == "modA")
    assert np.array_equal(seen["SDL1"][2], lg["channels"]["SDL1"])


def test_accelerometer_in_g_with_highpass_and_noise(clean_campaign):
    cfg, res, paths = clean_campaign
    manifest, sensors, logs = read_campaign(paths["campaign"])
    cal = calibrated(sensors, logs)
    t, a = cal["CBA4L"]
    quiet = t < res.passages[0]["t_record_start_s"] + 1.0
    assert 0.5 * cfg.acc_noise_g < a[quiet].std() < 2 * cfg.acc_noise_g
    assert 0.3 < np.abs(a).max() < 2.0   # g


def test_bad_input_raises_input_error(tmp_path):
    with pytest.raises(InputError, match="unknown effect"):
        generate(SynthConfig.preset("clean", n_passages=1, effects=[{"effect": "cracked_rail"}]))
    with pytest.raises(InputError, match="gap_mm"):
        generate(SynthConfig.preset("clean", n_passages=1, effects=[{"effect": "voided_sleeper", "sleeper": "2"}]))
    with pytest.raises(InputError, match="unknown channel"):
        generate(SynthConfig.preset("clean", n_passages=1, effects=[{"effect": "channel_gain", "channel": "XX",
                                                                     "factor": 2}]))
    with pytest.raises(InputError, match="unknown parameter"):
        generate(SynthConfig.preset("clean", n_passages=1, effects=[{"effect": "voided_sleeper", "sleeper": "2",
                                                                     "gap_mm": 1, "gapp": 2}]))
    with pytest.raises(InputError, match="format"):
        SynthConfig.preset("clean", fmt="xlsx")
    with pytest.raises(InputError, match="unknown section"):
        SynthConfig.preset("muddy")
    with pytest.raises(InputError):
        generate(SynthConfig.preset("clean", n_passages=1, consists=["DF4+XYZ*2"]))
    (tmp_path / "exists").mkdir()
    res = generate(SynthConfig.preset("clean", n_passages=1, consists=["DF4"]))
    with pytest.raises(InputError, match="exists"):
        write_campaign(res, tmp_path / "exists")


def test_cli_synth(tmp_path, monkeypatch, capsys):
    from loadshare.commands import cli
    from loadshare.commands.synth import parse_effect
    assert parse_effect("voided_sleeper:sleeper=3,gap_mm=0.6") == {"effect": "voided_sleeper", "sleeper": "3",
                                                                  "gap_mm": 0.6}
    assert parse_effect("nonlinear_support:w_ref_mm=1,sleepers=1|2") == {
        "effect": "nonlinear_support", "w_ref_mm": 1, "sleepers": ["1", "2"]}
    monkeypatch.setattr(cli, "COMMANDS", {"synth": cli.COMMANDS["synth"]})
    out = tmp_path / "cli"
    rc = cli.main(["synth", str(out), "--section", "sandy", "--passages", "1", "--seed", "1", "--consist", "DF4",
                   "--effect", "voided_sleeper:sleeper=3,gap_mm=0.6"])
    assert rc == 0
    assert (out / "campaign.toml").exists() and (tmp_path / "cli.truth.json").exists()
    truth = json.loads((tmp_path / "cli.truth.json").read_text())
    assert truth["effects"] == [{"effect": "voided_sleeper", "sleeper": "3", "gap_mm": 0.6}]
    rc = cli.main(["synth", str(tmp_path / "bad"), "--effect", "voided_sleeper:sleeper=99,gap_mm=1"])
    assert rc == 2
    assert "sleeper" in capsys.readouterr().err
