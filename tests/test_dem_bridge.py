"""The DEM ballast-bed scenario driven by a rail-seat load (tiny system)."""
from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

from loadshare.dem.load_history import (passage_histories, signal_band_hz, wheel_times_from_load,
                                        without_noise)
from loadshare.dem.sphere_slice import BallastBedConfig, simulate_ballast_bed
from loadshare.dem.validation import G0, compare
from loadshare.errors import InputError

WHEELS = (0.025, 0.055)


def _two_wheels(t, peak=8e3, width=0.008):
    return peak * sum(np.exp(-((t - w) / width) ** 2) for w in WHEELS)


@pytest.fixture(scope="module")
def tiny():
    import numba

    threads = numba.get_num_threads()
    numba.set_num_threads(1)     # a 40-grain bed gains nothing from threads
    try:
        cfg = BallastBedConfig(box_x_m=0.14, box_y_m=0.14, bed_depth_m=0.10,
                               grain_diameter_m=0.03, accelerometer_depth_m=0.04,
                               max_duration_s=0.08, settle_max_s=1.0, sample_rate_hz=5000)
        t = np.linspace(0.0, 0.08, 161)
        ds = simulate_ballast_bed(t, _two_wheels(t), cfg)
    finally:
        numba.set_num_threads(threads)
    return cfg, ds


def test_outputs_and_units(tiny):
    cfg, ds = tiny
    for name, unit in (("sleeper_displacement_m", "m"), ("ballast_acceleration_m_s2", "m s-2"),
                       ("sleeper_force_N", "N"), ("energy_boundary_work_J", "J"),
                       ("energy_residual_J", "J")):
        assert ds[name].attrs["units"] == unit
        assert np.all(np.isfinite(ds[name].values))
    assert ds["time"].values[0] == 0.0
    assert ds["time"].values[-1] == pytest.approx(0.08, abs=2 * ds.attrs["dt_s"])
    assert ds.attrs["n_particles"] > 20 and ds.attrs["n_accelerometer_particles"] >= 1
    h = cfg.sleeper_half_extents
    assert ds.attrs["load_fraction"] == pytest.approx(4 * h[0] * h[1] / 0.34)


def test_displacement_sign_and_order(tiny):
    cfg, ds = tiny
    t = ds["time"].values
    d = ds["sleeper_displacement_m"].values
    f = ds["sleeper_force_N"].values
    # the sleeper goes down (positive) under each wheel and does not rise
    # above its settled position afterwards
    for w in WHEELS:
        at = np.abs(t - w) < 0.004
        assert d[at].mean() > 0
    assert d[-1] > -1e-6
    # it moves down while the first wheel's load rises
    rise = (t > 0.005) & (t < WHEELS[0])
    assert np.all(np.diff(d[rise]) > -1e-6) and d[rise][-1] > d[rise][0]
    # order: at least the elastic compression of a 1-D column of contacts in
    # series, delta ~ F / k_n * layers / columns, and less than a tenth of
    # the bed depth (first loading of a fresh bed adds plastic compaction)
    peak_f = f.max() + cfg.sleeper_mass_kg * 9.81
    layers = cfg.bed_depth_m / cfg.grain_diameter_m
    columns = (cfg.box_x_m * cfg.box_y_m) / cfg.grain_diameter_m ** 2
    estimate = peak_f / cfg.kn_N_m * layers / columns
    assert estimate < d.max() < 0.1 * cfg.bed_depth_m
    # the ballast pushes back as the load comes (averaged over 5 ms: the
    # sleeper rings on the bed at a few hundred hertz)
    k = max(1, int(0.005 / np.median(np.diff(t))))
    smooth = np.convolve(ds["sleeper_reaction_N"], np.ones(k) / k, mode="valid")
    assert np.corrcoef(smooth, np.convolve(f, np.ones(k) / k, mode="valid"))[0, 1] > 0.7


def test_momentum_and_energy_closure(tiny):
    cfg, ds = tiny
    # sleeper: M dv/dt = -F_applied + R - M g  =>  time means balance
    m = cfg.sleeper_mass_kg
    t = ds["time"].values
    v_up = -ds["sleeper_velocity_m_s"].values
    lhs = m * (v_up[-1] - v_up[0]) / (t[-1] - t[0])
    rhs = np.trapezoid(ds["sleeper_reaction_N"] - ds["sleeper_force_N"], t) / (t[-1] - t[0]) - m * 9.81
    assert abs(lhs - rhs) < 0.05 * ds["sleeper_force_N"].max()
    # particle energy balance (Eq. 16): reported, and its residual is W
    # minus the sum of the parts
    assert np.isfinite(ds.attrs["energy_closure"]) and ds.attrs["energy_closure"] >= 0
    w = ds["energy_boundary_work_J"].values[-1]
    assert w > 0          # the loaded sleeper does work on the ballast
    parts = sum(ds[f"energy_{k}_J"].values[-1] for k in
                ("kinetic", "gravitational", "strain", "dashpot", "friction", "rolling",
                 "local_damping"))
    np.testing.assert_allclose(w - parts, ds["energy_residual_J"].values[-1], rtol=1e-9, atol=1e-12)


def test_energy_closes(tiny):
    _, ds = tiny
    # |W - (dEk + dEg + dEs + Ed + Ef)| / max(|W|, |dEg|) at the end of the load
    assert ds.attrs["energy_closure"] < 0.05


def test_acceleration_is_reported_in_a_plausible_range(tiny):
    _, ds = tiny
    a = ds["ballast_acceleration_m_s2"].values
    assert 0.01 < np.abs(a).max() / G0 < 50
    c = compare(ds, ds)
    assert c["peak_displacement_error_mm"] == 0 and c["displacement_rmse_mm"] == 0
    assert c["n_wheels"] == 2


def test_compare_known_errors():
    t = np.linspace(0, 0.1, 2001)
    pulse = sum(np.exp(-((t - w) / 0.006) ** 2) for w in (0.03, 0.07))
    wave = np.zeros_like(t)
    for w, amp in ((0.03, 0.75), (0.07, 0.79)):
        wave -= amp * G0 * np.exp(-((t - w) / 0.004) ** 2)     # peaks of |a|, downward
    meas = {"time": t, "sleeper_displacement_m": 1.0e-3 * pulse,
            "ballast_acceleration_m_s2": wave}
    sim = {"time": t, "sleeper_displacement_m": 0.9e-3 * pulse,
           "ballast_acceleration_m_s2": 0.96 * wave}
    c = compare(meas, sim, wheel_times_s=[0.03, 0.07], lowpass_hz=None)
    assert c["peak_displacement_error_pct"] == pytest.approx(-10.0, abs=0.2)
    assert c["peak_displacement_error_mm"] == pytest.approx(-0.1, abs=0.002)
    rmse = 1e3 * np.sqrt(np.mean((0.1e-3 * pulse) ** 2))
    assert c["displacement_rmse_mm"] == pytest.approx(rmse, rel=1e-6)
    np.testing.assert_allclose(c["acceleration_peak_diff_pct"], [-4.0, -4.0], atol=0.02)   # measured median removed
    assert c["acceleration_peak_diff_pct_mean"] == pytest.approx(4.0, abs=0.02)
    m0, m1 = c["acceleration_measured_range_g"]
    assert m0 == pytest.approx(0.75, rel=1e-3) and m1 == pytest.approx(0.79, rel=1e-3)
    with pytest.raises(InputError):
        compare(meas, {"time": t + 1.0, "sleeper_displacement_m": pulse})


def test_wheel_times_from_load():
    t = np.linspace(0, 0.1, 1001)
    wt = wheel_times_from_load(t, _two_wheels(t))
    np.testing.assert_allclose(wt, WHEELS, atol=2e-4)


def _wheel_with_hum(fs=2000.0, hum_hz=250.0, noise_n=200.0, seed=0):
    """A 30 kN wheel pulse with a 300 N dynamic force at ``hum_hz``, white
    sensor noise of ``noise_n`` N RMS, and a quiet record of the same noise."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(2 * fs)) / fs
    signal = 3e4 * np.exp(-((t - 1.0) / 0.05) ** 2) + 300.0 * np.sin(2 * np.pi * hum_hz * t)
    return t, signal, signal + noise_n * rng.standard_normal(t.size), noise_n * rng.standard_normal(int(fs))


def test_signal_band_ends_above_the_last_force_above_the_noise():
    t, _, logged, quiet = _wheel_with_hum(hum_hz=250.0)
    b = signal_band_hz(t, logged, quiet)
    # the top of the third-octave band that holds 250 Hz; above it the record is noise
    assert 250.0 < b["upper_hz"] < 250.0 * 2 ** (1 / 3)
    assert b["cap_hz"] == pytest.approx(800.0)
    assert max(r for c, r in b["bands"] if c > 400) < 2.0
    t, _, logged, quiet = _wheel_with_hum(hum_hz=500.0)
    assert 500.0 < signal_band_hz(t, logged, quiet)["upper_hz"] < 500.0 * 2 ** (1 / 3)
    assert signal_band_hz(t, logged, quiet[:10])["upper_hz"] is None


def test_without_noise_keeps_the_force_and_drops_the_noise():
    t, signal, logged, quiet = _wheel_with_hum()
    clean = without_noise(t, logged, quiet)
    err_before = float(np.std(logged - signal))
    err_after = float(np.std(clean - signal))
    assert err_before == pytest.approx(200.0, rel=0.05)
    assert err_after < 0.5 * err_before
    # the dynamic force keeps its amplitude (power subtraction does not shrink it)
    hum = np.fft.rfft(clean - signal + 300.0 * np.sin(2 * np.pi * 250.0 * t))
    amp = 2 * np.abs(hum[int(round(250.0 * t.size / 2000.0))]) / t.size
    assert amp == pytest.approx(300.0, rel=0.1)
    assert float(clean.max()) == pytest.approx(float(signal.max()), rel=0.02)
    # no quiet record: the record unchanged
    np.testing.assert_array_equal(without_noise(t, logged, quiet[:10]), logged)


def test_bad_input():
    with pytest.raises(InputError):
        simulate_ballast_bed([0.0, 0.0, 1.0], [1.0, 2.0, 3.0])
    with pytest.raises(InputError):
        simulate_ballast_bed([0.0, 1.0], [1.0])
    with pytest.raises(InputError):
        simulate_ballast_bed([0.0, 1.0], [np.nan, 1.0])
    with pytest.raises(InputError):
        simulate_ballast_bed([0.0, 1.0], [0.0, 1.0],
                             BallastBedConfig(bed_depth_m=0.2, accelerometer_depth_m=0.3))
    with pytest.raises(InputError):
        simulate_ballast_bed([0.0, 1.0], [0.0, 1.0], BallastBedConfig(sleeper_clearance_m=0.05))


def _tiny_campaign():
    t = np.arange(0, 2.0, 0.001)
    wheel = (0.8, 1.2)
    load = 80e3 * sum(np.exp(-((t - w) / 0.01) ** 2) for w in wheel)
    disp = 1e-3 * load / 80e3 + 2e-4          # an offset the extraction removes
    acc = 0.7 * G0 * sum(np.exp(-((t - w) / 0.01) ** 2) for w in wheel)
    chans = ["RSL4", "SDL4", "ACC4", "RSL1"]
    sensors = xr.Dataset(
        {"quantity": ("channel", ["rail_seat_load", "displacement", "acceleration",
                                  "rail_seat_load"]),
         "sleeper": ("channel", ["4", "4", "4", "1"]),
         "side": ("channel", ["L", "C", "C", "L"]),
         "depth_m": ("channel", [np.nan, np.nan, 0.2, np.nan]),
         "status": ("channel", ["ok"] * 4),
         "stream": ("channel", ["s1"] * 4)},
        coords={"channel": chans})
    sig = xr.Dataset({"RSL4": ("time", load), "SDL4": ("time", disp), "ACC4": ("time", acc),
                      "RSL1": ("time", 0 * load)}, coords={"time": t})
    passages = xr.Dataset({"t_start_s": ("passage", [0.5]), "t_end_s": ("passage", [1.6])},
                          coords={"passage": ["P1"]})
    return xr.DataTree.from_dict({"/sensors": sensors, "/signals/s1": sig, "/passages": passages})


def test_passage_histories_from_campaign():
    tree = _tiny_campaign()
    h = passage_histories(tree, "4", "P1")
    assert h["channels"]["rail_seat_load"] == "RSL4"
    assert h["channels"]["acceleration"] == "ACC4"
    assert h["accelerometer_depth_m"] == 0.2
    assert h["load_time_s"][0] == pytest.approx(0.0)
    assert h["load_time_s"][-1] == pytest.approx(1.1)
    np.testing.assert_allclose(h["wheel_times_s"], [0.3, 0.7], atol=2e-3)
    d = h["measured"]["sleeper_displacement_m"].values
    assert abs(d[0]) < 1e-6 and d.max() == pytest.approx(1e-3, rel=1e-3)
    with pytest.raises(InputError):
        passage_histories(tree, "4", "nope")
    with pytest.raises(InputError):
        passage_histories(tree, "7", "P1")


def test_dem_command_end_to_end(tmp_path, capsys):
    import json

    from loadshare.commands.cli import main

    path = tmp_path / "camp.nc"
    _tiny_campaign().to_netcdf(path)
    out = tmp_path / "out"
    rc = main(["dem", "run", str(path), "--sleeper", "4", "--passage", "P1", "-o", str(out),
               "--box", "0.14", "--bed-depth", "0.1", "--grain", "0.03", "--duration", "0.12",
               "--start", "0.25", "--depth", "0.04", "--quiet", "--threads", "1",
               "--settle-max", "0.5"])
    assert rc == 0
    text = capsys.readouterr().out
    assert "sleeper displacement: peak test 1.000 mm" in text and "energy closure" in text
    c = json.loads((out / "dem_comparison.json").read_text())
    assert c["channels"] == {"rail_seat_load": "RSL4", "displacement": "SDL4",
                             "acceleration": "ACC4"}
    assert c["n_wheels"] == 1 and c["acceleration_peaks_measured_g"][0] == pytest.approx(0.7, rel=0.05)
    res = xr.open_dataset(out / "dem_result.nc")
    assert res["sleeper_displacement_m"].max() > 0 and res.attrs["passage"] == "P1"
    # the accelerations were low-passed at the band the load's force fills, and it is said
    assert c["acceleration_band"]["upper_hz"] == pytest.approx(res["ballast_acceleration_m_s2"].attrs["lowpass_hz"])
    res.close()
    assert (out / "dem_comparison.png").stat().st_size > 1000
    assert (out / "vtk" / "ballast_bed_particles.pvd").exists()
    con = xr.open_dataset(out / "dem_contacts.nc")
    assert [str(v) for v in con["snapshot"].values] == ["initial", "peak", "end"]
    assert int(con["contact_count"].sum()) == con.sizes["contact"] > 0
    con.close()
    assert main(["dem", "run", str(tmp_path / "missing.nc"), "--sleeper", "4", "--passage", "P1",
                 "-o", str(out)]) == 2

    # the same bed, walls, laws and load on LIGGGHTS, read back into the same comparison
    from dem_core.liggghts import find_liggghts

    deck = tmp_path / "deck"
    assert main(["dem", "export-liggghts", str(out), "-o", str(deck)]) == 0
    assert (deck / "in.dem").is_file() and (deck / "dem_measured.nc").is_file()
    assert main(["dem", "export-liggghts", str(tmp_path), "-o", str(deck)]) == 2  # not a run
    if find_liggghts() is None:
        return
    assert main(["dem", "export-liggghts", str(out), "-o", str(deck), "--run", "--np", "2"]) == 0
    capsys.readouterr()
    assert main(["dem", "import-liggghts", str(deck), "--json", "-"]) == 0
    c2 = json.loads(capsys.readouterr().out)
    eng = c2["engines"]
    print("dem_core / LIGGGHTS:", eng)
    # a few dozen grains that lose their shear springs on export (a data file has
    # none) re-settle differently: the same response in size and sign, not to a per
    # cent (the like-for-like comparison of the engines is test_dem_liggghts)
    assert 0.5 < eng["liggghts_peak_displacement_mm"] / eng["dem_core_peak_displacement_mm"] < 2.0
    assert c2["n_wheels"] == 1 and c2["peak_displacement_simulated_mm"] > 0
    # the imported deck is a run to the Section 4.3 report, beside dem_core's own
    res = xr.open_dataset(deck / "dem_result.nc")
    assert {"rail_seat_load_N", "energy_strain_J", "energy_boundary_work_J",
            "energy_dissipated_J"} <= set(res.data_vars)
    assert res.attrs["bed"].endswith("(LIGGGHTS)")
    res.close()
    report = tmp_path / "report.html"
    assert main(["dem", "report", str(out), str(deck), "-o", str(report),
                 "--json", str(tmp_path / "report.json")]) == 0
    runs = json.loads((tmp_path / "report.json").read_text())["runs"]
    ours, theirs = runs
    assert theirs["label"].endswith("(LIGGGHTS)") and theirs["n_contacts"] > 0
    # the same bed at the load start: the same particle pairs touching
    assert theirs["coordination"]["n_particles"] == ours["coordination"]["n_particles"]
    assert theirs["under_sleeper"]["max_force_N"] > 0
    # one wheel in the run: no load stages, said so, the rest of the report stands
    assert "wheel peak" in theirs["stages_note"]
    assert "no load stages" in report.read_text()
