"""The clump ballast bed: grading, state guard, cache, load run and the validation loop."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import xarray as xr

from loadshare.dem.bed import BedConfig, bed_state, check_bed, settled_bed
from loadshare.dem.dem_loop import errors, fit_subgrade_stiffness, run_dem_loop
from loadshare.dem.grading import grading_curve, mass_passing, sample_sizes
from loadshare.dem.loading import run_load, traffic_preload, with_subgrade
from loadshare.errors import InputError

TINY = BedConfig(part_width_m=0.10, depth_m=0.08, spacing_m=0.20, sleeper_width_m=0.10, balls=1,
                 shapes=1, grading_scale=0.7, settle_max_s=0.6, settle_ratio=1e-4,
                 porosity_range=(0.25, 0.75))


def test_sizes_follow_the_grading():
    d, p = grading_curve("EN13450-31.5/50")
    s = sample_sizes("EN13450-31.5/50", 20000, np.random.default_rng(3))
    # the drawn stones' own sieve curve, by mass, within 3 points of the standard's mid-band
    np.testing.assert_allclose(mass_passing(s, d)[1:], p[1:], atol=3.0)
    assert np.all((s >= d[0]) & (s <= d[-1]))
    assert np.allclose(sample_sizes("AREMA-24", 10, np.random.default_rng(0), scale=2.0) / 2,
                       sample_sizes("AREMA-24", 10, np.random.default_rng(0)))
    with pytest.raises(InputError, match="unknown grading"):
        grading_curve("sand")


def test_sand_contacts_inherit_and_roll_with_resistance():
    """Ballast-sand contacts: springs in series, the lower friction, the sand's
    rolling resistance; the mirror planes have none; the clean bed's cache
    key does not see the sand's settings, a sandy bed's does."""
    from loadshare.dem.bed import _new_sim

    cfg = BedConfig(sand_content=0.5, sand_cg=30.0)
    sim, m = _new_sim(cfg, 1.0)
    kn_s, _ = cfg.sand_stiffness()
    bs = sim.contact_law(m["ballast"], m["sand"])
    assert bs["normal"]["kn"] == pytest.approx(cfg.kn_N_m * kn_s / (cfg.kn_N_m + kn_s))
    assert bs["tangential"]["mu"] == pytest.approx(min(cfg.mu, cfg.sand_mu))
    assert bs["rolling"]["mu_r"] == pytest.approx(cfg.sand_mu_r) == pytest.approx(0.13)
    assert sim.contact_law(m["sand"], m["sand"])["rolling"]["mu_r"] == pytest.approx(0.13)
    assert sim.contact_law(m["sand"], m["mirror"])["rolling"]["model"] == "none"
    assert sim.contact_law(m["ballast"], m["ballast"])["rolling"]["model"] == "none"
    assert BedConfig().key() == BedConfig(sand_mu_r=0.3).key()
    assert cfg.key() != dataclasses.replace(cfg, sand_mu_r=0.0).key()
    with pytest.raises(InputError, match="sand_mu_r"):
        BedConfig(sand_mu_r=-0.1).validate()


def test_sand_stiffness_follows_eq13_at_the_grains_size():
    # the paper's sand, enlarged 5x (1-4 mm, r = 1.25 mm): Table 4's 2.0e5 / 1.5e5 N/m
    kn, ks = BedConfig(sand_cg=5.0, sand_content=0.5).sand_stiffness()
    assert kn == pytest.approx(math.pi * 1.25e-3 * 1e8 / 2) and kn == pytest.approx(2.0e5, rel=0.02)
    assert ks == pytest.approx(kn * 3 / 4) and ks == pytest.approx(1.5e5, rel=0.02)
    # linear in the grain size: a coarse-grained layer stays as stiff
    kn30, _ = BedConfig(sand_cg=30.0, sand_content=0.5).sand_stiffness()
    assert kn30 == pytest.approx(6 * kn)
    assert BedConfig(sand_kn_N_m=3e5, sand_content=0.5).sand_stiffness() == pytest.approx((3e5, 2.25e5))
    # a bed without sand does not depend on the sand's settings
    assert BedConfig().key() == BedConfig(sand_cg=30.0, sand_modulus_Pa=2e8).key()
    assert BedConfig(sand_content=0.5).key() != BedConfig(sand_content=0.5, sand_cg=30.0).key()
    with pytest.raises(InputError, match="sand_modulus_Pa"):
        BedConfig(sand_modulus_Pa=-1.0).validate()


def test_sand_falls_into_the_crib_of_a_laid_sleeper(monkeypatch):
    """The sand blows in over a built track: the sleeper is laid before the
    first grain, and every grain is poured over the crib, clear of the
    sleeper's footprint, so none starts between the sleeper and its stones
    (poured before the sleeper, the grains made the layer it was laid on)."""
    import dem_core

    import loadshare.dem.bed as bed_mod

    events = []
    monkeypatch.setattr(bed_mod, "_settle", lambda sim, *a, **k: 0.0)
    real_add = dem_core.Simulation.add_spheres
    real_lay = bed_mod._lay_sleeper

    def add(sim, x, r, material, *a, **k):
        events.append(("sand", np.array(x), np.array(r)))
        return real_add(sim, x, r, material, *a, **k)

    def lay(*a, **k):
        events.append(("sleeper",))
        return real_lay(*a, **k)

    monkeypatch.setattr(dem_core.Simulation, "add_spheres", add)
    monkeypatch.setattr(bed_mod, "_lay_sleeper", lay)
    cfg = dataclasses.replace(TINY, sand_content=0.6, sand_cg=25.0, sand_batches=3, sand_top_m=0.01)
    sim, sleeper, state = bed_mod.build_bed(cfg)
    kinds = [e[0] for e in events]
    assert kinds[0] == "sleeper" and kinds.count("sand") == 4 and "sleeper" not in kinds[1:]
    yb = 0.5 * cfg.sleeper_width_m
    for _, x, r in events[1:]:
        assert np.all(x[:, 1] - r > yb) and np.all(x[:, 1] + r < cfg.length_y_m)
    assert state["sand"] == sum(len(e[2]) for e in events[1:]) > 0
    assert state["sand_under_sleeper"] == 0


def test_sand_blows_into_a_bed_after_its_traffic(monkeypatch, tmp_path):
    """A sandy bed that has carried traffic: the clean bed carries the
    passes, then the sand falls into its cribs with the sand's own laws
    (not those of the settings that built the cached clean bed), and the
    result is cached: a second call neither loads nor pours again."""
    import dem_core

    import loadshare.dem.bed as bed_mod
    import loadshare.dem.loading as loading_mod

    events = []
    monkeypatch.setattr(bed_mod, "_settle", lambda sim, *a, **k: 0.0)
    real_add = dem_core.Simulation.add_spheres

    def add(sim, x, r, material, *a, **k):
        events.append("sand")
        return real_add(sim, x, r, material, *a, **k)

    def traffic(sim, sleeper, state, cfg, t, p, cycles, **k):
        events.append(("traffic", cfg.sand_content, int(np.sum(sim.clump_ids < 0)), cycles))
        return dict(state, preload_cycles=cycles, preload_settlement_m=0.0, unbalanced_ratio=0.0)

    monkeypatch.setattr(dem_core.Simulation, "add_spheres", add)
    monkeypatch.setattr(loading_mod, "traffic_preload", traffic)
    t = np.linspace(0.0, 0.1, 21)
    p = 1e4 * np.sin(np.pi * t / 0.1)
    # a clean bed cached with other sand settings than the sandy one's
    clean = dataclasses.replace(TINY, sand_cg=10.0)
    loading_mod.preloaded_bed(clean, tmp_path, t, p, 2)
    assert events == [("traffic", 0.0, 0, 2)]
    cfg = dataclasses.replace(TINY, sand_content=0.6, sand_cg=25.0, sand_batches=3, sand_top_m=0.01)
    sim, sleeper, state = loading_mod.preloaded_bed(cfg, tmp_path, t, p, 2)
    assert events[1:] == ["sand"] * 4
    assert state["sand"] > 0 and state["sand_after_traffic"] and state["preload_cycles"] == 2
    mats = {m.name: m for m in sim.materials}
    kn, _ = cfg.sand_stiffness()
    ref, _ = bed_mod._new_sim(cfg, 1.0)
    np.testing.assert_array_equal(sim.table[2], ref.table[2])
    np.testing.assert_array_equal(sim.table[:, 2], ref.table[:, 2])
    assert kn != clean.sand_stiffness()[0] and mats["sand"].id == 2
    again, _, st2 = loading_mod.preloaded_bed(cfg, tmp_path, t, p, 2)
    assert len(events) == 5 and st2["cached"] and st2["sand"] == state["sand"]
    np.testing.assert_array_equal(again.positions, sim.positions)


def test_sand_share_of_the_sleepers_bearing_counts_its_base_only():
    """``sand_bearing_share``: the sand's part of the normal force on the
    sleeper's base.  A stone carries 30 N and a grain 10 N under the base; a
    crib grain against the side face (horizontal normal, its friction
    vertical) and a grain spilled onto its top (pushed up) bear nothing:
    10 / 40."""
    from types import SimpleNamespace

    cfg = dataclasses.replace(TINY, sand_content=0.5)
    yb = 0.5 * cfg.sleeper_width_m
    xm = 0.5 * sum(cfg.sleeper_x_range)
    x = np.array([[xm, 0.02, 0.03], [xm + 0.02, 0.03, 0.03], [xm, yb + 0.004, 0.07], [xm, 0.02, 0.3]])
    z = np.zeros(4)
    contacts = {"i": np.array([0, 1, 2, 3]), "j": np.array([-1 - 5] * 4),
                "normal_force": np.array([[0, 0, -30.0], [0, 0, -10.0], [0, 4.0, 0], [0, 0, 3.0]]),
                "shear_force": np.array([[1.0, 0, 0], [0, 0.5, 0], [0, 0, -5.0], [0, 0, 0]]),
                "point": x, "overlap": z}
    sim = SimpleNamespace(positions=x, radii=np.array([0.02, 0.004, 0.004, 0.004]),
                          clump_ids=np.array([0, -1, -1, -1]), clump_positions=x[:1], n_clumps=1, n_spheres=4,
                          contacts=lambda include_walls=False: contacts,
                          unbalanced_force_ratio=lambda: 0.0)
    sim.walls = [SimpleNamespace(), SimpleNamespace(sim=sim, index=5)]
    st = bed_state(sim, cfg, samples=200)
    assert st["sand"] == 3 and st["sand_under_sleeper"] == 2
    assert st["sand_bearing_share"] == pytest.approx(0.25)
    sim.walls = sim.walls[:1]
    assert bed_state(sim, cfg, samples=200)["sand_bearing_share"] is None


def test_region_and_load_share():
    half = BedConfig(region="half-section")
    # half cross-section: trapezoid 1.75 m on top, 1.75 + 0.35 * 1.75 at the base, half a spacing long
    assert half.volume_m3 == pytest.approx(0.35 * (1.75 + 0.5 * 0.35 * 1.75) * 0.3, rel=1e-3)
    # the half sleeper (one rail seat) bears on L/2 x b; the model holds half its width
    assert half.load_fraction == pytest.approx(0.5)
    part = BedConfig(part_width_m=0.3)
    assert part.load_fraction == pytest.approx(0.3 * 0.135 / (1.25 * 0.27))
    with pytest.raises(InputError, match="balls"):
        BedConfig(balls=0).validate()


def test_guard_refuses_unsettled_or_loose_beds():
    cfg = BedConfig()
    good = {"unbalanced_ratio": 5e-5, "porosity": 0.40}
    check_bed(good, cfg)
    with pytest.raises(InputError, match="unbalanced-force ratio 2.00e-03 > 1e-04"):
        check_bed(dict(good, unbalanced_ratio=2e-3), cfg)
    with pytest.raises(InputError, match="porosity 0.580 is outside"):
        check_bed(dict(good, porosity=0.58), cfg)
    with pytest.raises(InputError, match="not settled"):
        run_load(None, None, dict(good, unbalanced_ratio=math.inf), cfg, [0, 1], [0, 1])


def test_subgrade_in_series():
    t = np.linspace(0, 0.1, 201)
    r = 1e3 * np.sin(np.pi * t / 0.1) ** 2
    ds = xr.Dataset({"sleeper_displacement_dem_m": ("time", 1e-5 * r / 1e3),
                     "base_force_N": ("time", r),
                     "ballast_acceleration_dem_m_s2": ("time", 0 * t, {"lowpass_hz": np.nan})},
                    coords={"time": t}, attrs={"base_area_m2": 0.02})
    out = with_subgrade(ds, 1e8)
    # u_b = R_b / (k_s A_b): 1 kN on 0.02 m^2 of 1e8 N/m^3 is 0.5 mm
    assert out["subgrade_displacement_m"].max() == pytest.approx(5e-4)
    assert out["sleeper_displacement_m"].max() == pytest.approx(5e-4 + 1e-5)
    # the fit of k_s recovers it from the first wheel's peak
    meas = xr.Dataset({"sleeper_displacement_m": ("time", out["sleeper_displacement_m"].values)},
                      coords={"time": t})
    assert fit_subgrade_stiffness(ds, meas, [0.05]) == pytest.approx(1e8, rel=1e-6)
    # a dashpot delays and lowers the peak
    damped = with_subgrade(ds, 1e8, 1e7)
    assert damped["subgrade_displacement_m"].max() < out["subgrade_displacement_m"].max()


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    import numba

    numba.set_num_threads(1)
    cache = tmp_path_factory.mktemp("beds")
    sim, sleeper, state = settled_bed(TINY, cache)
    return cache, sim, sleeper, state


def test_tiny_bed_state_and_cache(tiny):
    cache, sim, sleeper, state = tiny
    assert state["clumps"] > 10 and state["particles"] == state["clumps"]
    assert 0.25 < state["porosity"] < 0.75 and state["coordination"] > 1
    assert state["unbalanced_ratio"] <= 1e-4
    sim2, sl2, st2 = settled_bed(TINY, cache)
    assert st2["cached"] and sim2.n_spheres == sim.n_spheres
    np.testing.assert_array_equal(sim2.positions, sim.positions)
    assert bed_state(sim2, TINY)["porosity"] == pytest.approx(state["porosity"])


def test_unsettled_cached_bed_settles_on_where_it_stopped(tmp_path):
    import numba

    numba.set_num_threads(1)
    short = dataclasses.replace(TINY, settle_max_s=0.02)
    sim1, _, first = settled_bed(short, tmp_path)
    # a fresh bed above the guard settles on once at once (0.005 s more)
    assert first["unbalanced_ratio"] > 1e-4 and not first["cached"] and first["settle_resumed"] == 1
    assert sim1.time > 0.02
    with pytest.raises(InputError, match="run again: a cached bed settles on"):
        check_bed(first, short)
    sim, _, again = settled_bed(short, tmp_path)
    assert again["cached"] and again["settle_resumed"] == 2
    # it went on from the saved state, and saved where it got to
    assert sim.time > sim1.time
    sim3, _, third = settled_bed(short, tmp_path)
    assert third["settle_resumed"] == (2 if again["unbalanced_ratio"] <= 1e-4 else 3)
    assert sim3.time >= sim.time


def test_tiny_validation_agrees(tiny):
    """Simulation against a 'measurement' made by the same bed on a known
    subgrade (spring and dashpot, the bed's mass riding on it): the loop must
    find the subgrade and then agree within 10 %."""
    cache, _, _, _ = tiny
    t = np.linspace(0.0, 0.06, 121)
    load = 20e3 * np.exp(-((t - 0.03) / 0.01) ** 2)
    sim, sl, st = settled_bed(TINY, cache)
    run = run_load(sim, sl, st, TINY, t, load, depth_m=0.03)
    truth = with_subgrade(run, 3e8, 1e5)
    meas = truth[["sleeper_displacement_m", "ballast_acceleration_m_s2"]]
    res = run_dem_loop(run, meas, [0.03], candidates=("subgrade_compliance",))
    before, after = res["before"], res["final"]
    assert before["displacement_peak_error_pct"] < -30           # a rigid base is too stiff
    assert [s["effect"] for s in res["steps"]] == ["subgrade_compliance"]
    assert abs(after["displacement_peak_error_pct"]) < 10
    assert after["acceleration_peak_error_pct"]["mean"] < 10
    assert res["k_s"] == pytest.approx(3e8, rel=0.05)
    assert 3e4 <= res["c_s"] <= 3e5


def test_traffic_preload_shakes_the_bed_down(tiny):
    """A deposited bed settles for good under its first loads; after some
    passes of the same load the next one leaves less lasting settlement
    (shakedown), and the preloaded bed rests at the stated state again."""
    cache, _, _, _ = tiny
    t = np.linspace(0.0, 0.06, 121)
    load = 20e3 * np.exp(-((t - 0.03) / 0.01) ** 2)

    def lasting(run):
        return float(run["sleeper_displacement_dem_m"].values[-1])

    sim, sl, st = settled_bed(TINY, cache)
    first = lasting(run_load(sim, sl, st, TINY, t, load, depth_m=0.03))
    sim, sl, st = settled_bed(TINY, cache)
    pre = traffic_preload(sim, sl, st, TINY, t, load, 3)
    assert pre["preload_cycles"] == 3 and pre["unbalanced_ratio"] <= TINY.settle_ratio
    assert pre["preload_settlement_m"] > 0
    after = lasting(run_load(sim, sl, pre, TINY, t, load, depth_m=0.03))
    assert after < 0.5 * first


def test_preloaded_bed_is_cached_per_load_history(tiny, tmp_path):
    """The traffic is run once per bed, load history and pass count: a second
    call restores the preloaded state exactly; another load preloads anew."""
    import shutil

    from loadshare.dem.loading import preloaded_bed

    cache = tmp_path / "cache"
    shutil.copytree(tiny[0], cache)
    t = np.linspace(0.0, 0.06, 121)
    load = 20e3 * np.exp(-((t - 0.03) / 0.01) ** 2)
    sim1, sl1, first = preloaded_bed(TINY, cache, t, load, 2)
    assert not first["cached"] and first["preload_cycles"] == 2 and first["unbalanced_ratio"] <= TINY.max_ratio
    sim2, sl2, again = preloaded_bed(TINY, cache, t, load, 2)
    assert again["cached"] and again["preload_settlement_m"] == first["preload_settlement_m"]
    assert sim2.time == sim1.time
    np.testing.assert_array_equal(sim2.positions, sim1.positions)
    assert float(sl2.position[2]) == float(sl1.position[2])
    _, _, other = preloaded_bed(TINY, cache, t, 1.5 * load, 2)
    assert not other["cached"] and len(list(cache.glob("bed-*-traffic-*.npz"))) == 2
    # no passes: the settled bed itself
    _, _, plain = preloaded_bed(TINY, cache, t, load, 0)
    assert "preload_cycles" not in plain


def test_traffic_stopped_after_a_pass_goes_on_from_it(tiny, tmp_path, monkeypatch):
    """Each pass of the traffic is checkpointed: a run stopped after the
    first of three goes on with the second, and ends where the run that was
    never stopped ends."""
    import shutil

    import dem_core.checkpoint as ck
    from loadshare.dem.loading import preloaded_bed

    t = np.linspace(0.0, 0.06, 121)
    load = 18e3 * np.exp(-((t - 0.03) / 0.01) ** 2)
    whole, stopped = tmp_path / "whole", tmp_path / "stopped"
    shutil.copytree(tiny[0], whole)
    shutil.copytree(tiny[0], stopped)
    sim_w, sl_w, st_w = preloaded_bed(TINY, whole, t, load, 3)
    real = ck.save_checkpoint

    def save_then_stop(sim, path, *, extra=None):
        out = real(sim, path, extra=extra)
        if (extra or {}).get("state", {}).get("preload_done") == 1:
            raise KeyboardInterrupt
        return out

    monkeypatch.setattr(ck, "save_checkpoint", save_then_stop)
    with pytest.raises(KeyboardInterrupt):
        preloaded_bed(TINY, stopped, t, load, 3)
    monkeypatch.setattr(ck, "save_checkpoint", real)
    sim_s, sl_s, st_s = preloaded_bed(TINY, stopped, t, load, 3)
    assert not st_s["cached"] and st_s["preload_cycles"] == 3 and "preload_done" not in st_s
    assert sim_s.time == pytest.approx(sim_w.time, abs=1e-12)
    assert float(sl_s.position[2]) == pytest.approx(float(sl_w.position[2]), abs=1e-9)
    assert st_s["preload_settlement_m"] == pytest.approx(st_w["preload_settlement_m"], abs=1e-9)


def test_validate_command_bad_input(tmp_path, capsys):
    from loadshare.commands.cli import main

    assert main(["dem", "validate", str(tmp_path / "missing.nc")]) == 2
    assert "no such campaign file" in capsys.readouterr().err
    (tmp_path / "c.nc").write_bytes(b"")
    assert main(["dem", "validate", str(tmp_path / "c.nc"), "--candidates", "magic"]) == 2
    assert "unknown candidate 'magic'" in capsys.readouterr().err


def test_acceleration_band_from_the_load_and_its_quiet_record():
    from loadshare.dem.load_history import acceleration_band, quiet_load

    rng = np.random.default_rng(4)
    fs = 2000.0
    t = np.arange(int(1.6 * fs)) / fs
    wheel = 1.0
    force = 4e4 * np.exp(-((t - wheel) / 0.05) ** 2) * (1 + 0.02 * np.sin(2 * np.pi * 200.0 * t))
    logged = force + 200.0 * rng.standard_normal(t.size)
    quiet = quiet_load(t, logged, [wheel])
    assert quiet.size == int(round(0.75 * fs))
    window = t >= 0.7
    b = acceleration_band("auto", t, logged, window, quiet, sample_rate_hz=2000.0)
    # a dynamic force of up to 800 N at 200 Hz under the wheel stands above the 200 N noise
    assert 200.0 < b["upper_hz"] < 200.0 * 2 ** (1 / 3)
    # histories sampled at 400 Hz cannot carry it: the band stops below their Nyquist frequency
    assert acceleration_band("auto", t, logged, window, quiet, sample_rate_hz=400.0)["upper_hz"] <= 160.0
    assert acceleration_band("350", t, logged, window, quiet, sample_rate_hz=2000.0) == {
        "upper_hz": 350.0, "why": "given"}
    assert acceleration_band("auto", t, logged, window, quiet[:5], sample_rate_hz=2000.0)["upper_hz"] == 200.0
    for bad in ("fast", "-5"):
        with pytest.raises(InputError, match="--band"):
            acceleration_band(bad, t, logged, window, quiet, sample_rate_hz=2000.0, key="--band")


def test_demo_says_which_bed_the_guard_refused(tmp_path, monkeypatch):
    import json

    from loadshare.commands import demo, dem_validate

    def fake_run(a):
        if a.bed == "sandy":
            raise InputError("bed is not settled: unbalanced-force ratio 1.21e-03 > 1e-04", key="bed")
        (tmp_path / "clean_dem.json").write_text(json.dumps({
            "displacement_peak_error_pct": 2.0, "acceleration_peak_error_pct": {"mean": 5.9},
            "acceleration_band_hz": 570.0, "steps": [{"effect": "traffic_compaction"}]}))
        return 0

    monkeypatch.setattr(dem_validate, "run", fake_run)
    camps = {"clean": (tmp_path / "clean.nc", None), "sandy": (tmp_path / "sandy.nc", None)}
    lines = demo._dem_validate(tmp_path, camps)
    assert lines[0].startswith("  DEM clean bed: sleeper displacement peak +2.0 %")
    assert "5.9 % (below 570 Hz), after traffic_compaction" in lines[0]
    assert lines[1] == "  DEM sandy bed: refused, key bed: bed is not settled: unbalanced-force ratio 1.21e-03 > 1e-04"
