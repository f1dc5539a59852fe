"""Each effect changes the truth the way its physics says."""
import numpy as np
import pytest

from loadshare.errors import InputError
from loadshare.synth import SynthConfig, build_track, generate, static_sharing
from loadshare.synth.effects import drift_signal


def sharing(section="clean", effects=(), **kw):
    cfg = SynthConfig.preset(section, n_passages=1, effects=list(effects))
    tm, es, laws = build_track(cfg)
    return tm, static_sharing(tm, laws, es.left_fraction, **kw)


def test_support_stiffness_single_sleeper():
    _, ref = sharing()
    _, soft = sharing(effects=[{"effect": "support_stiffness", "sleeper": "2", "factor": 0.5}])
    r0 = ref["single_axle"]["by_sleeper"]["2"]["share_pct"]
    r1 = soft["single_axle"]["by_sleeper"]["2"]["share_pct"]
    assert r1[2] < r0[2] - 3          # the soft sleeper carries less
    assert r1[1] > r0[1] and r1[3] > r0[3]   # its neighbours more
    # the other sleepers, far from "2", are almost unchanged
    assert ref["single_axle"]["by_sleeper"]["6"]["share_pct"][2] == pytest.approx(
        soft["single_axle"]["by_sleeper"]["6"]["share_pct"][2], abs=0.2)


def test_support_stiffness_profiles():
    cfg = SynthConfig.preset("sandy", n_passages=1, effects=[
        {"effect": "support_stiffness", "profile": "sinusoidal", "amplitude": 0.3, "wavelength_m": 6.0}])
    tm, _, _ = build_track(cfg)
    k0 = cfg.track.ballast_k_N_m
    expect = k0 * (1 + 0.3 * np.sin(2 * np.pi * tm.x_sleepers / 6.0))
    assert np.allclose(tm.ballast_k[:, 0], expect) and np.allclose(tm.ballast_k[:, 1], expect)
    cfg = SynthConfig.preset("sandy", n_passages=1, effects=[
        {"effect": "support_stiffness", "profile": "linear", "gradient_per_m": 0.02, "side": "L"}])
    tm, _, _ = build_track(cfg)
    assert np.allclose(tm.ballast_k[:, 0], k0 * (1 + 0.02 * (tm.x_sleepers + 1.8)))
    assert np.allclose(tm.ballast_k[:, 1], k0)


def test_nonlinear_support_stiffens_under_load():
    _, lin = sharing()
    fx = [{"effect": "nonlinear_support", "w_ref_mm": 1.0, "n": 2}]
    _, heavy = sharing(effects=fx)
    _, light = sharing(effects=fx, Q=20e3)
    c_lin = lin["single_axle"]["by_sleeper"]["4"]["eq2_pct"][2]
    c_heavy = heavy["single_axle"]["by_sleeper"]["4"]["eq2_pct"][2]
    c_light = light["single_axle"]["by_sleeper"]["4"]["eq2_pct"][2]
    # the most deflected support stiffens most: the loaded sleeper takes more
    assert c_heavy > c_lin + 2
    # a light axle hardly engages the stiffening: ratios stay near the linear ones
    assert abs(c_light - c_lin) < 0.3 * (c_heavy - c_lin)


def test_voided_sleeper_engages_after_the_gap():
    _, ref = sharing()
    _, small = sharing(effects=[{"effect": "voided_sleeper", "sleeper": "5", "gap_mm": 0.2}])
    _, big = sharing(effects=[{"effect": "voided_sleeper", "sleeper": "5", "gap_mm": 5.0}])
    r = [d["single_axle"]["by_sleeper"]["5"]["share_pct"][2] for d in (ref, small, big)]
    assert r[0] > r[1] > r[2] == pytest.approx(0.0, abs=1e-6)
    assert sum(big["single_axle"]["by_sleeper"]["5"]["share_pct"]) > 95.0


def test_damping_and_wheel_flat_in_the_dynamics():
    kw = dict(n_passages=1, seed=5, consists=["DF4"], direction_mix=1.0, speed_kmh_range=(45.0, 45.0), n_jobs=1)
    base = generate(SynthConfig.preset("clean", **kw))
    damped = generate(SynthConfig.preset("clean", effects=[{"effect": "support_damping", "factor": 3.0}], **kw))
    flat = generate(SynthConfig.preset("clean", effects=[{"effect": "wheel_flat", "axle": 2, "length_mm": 50}], **kw))
    peak = lambda r: np.abs(r.truth_arrays["ballast_acceleration"]).max()
    assert peak(damped) < 0.85 * peak(base)
    assert peak(flat) > 3.0 * peak(base)
    assert damped.truth["track"]["ballast_c_Ns_m"]["4"][0] == pytest.approx(3.0 * 4.0e4)
    # the quasi-static displacement hardly depends on the ballast damping
    d0 = base.truth_arrays["sleeper_displacement"]
    assert np.abs(damped.truth_arrays["sleeper_displacement"] - d0).max() < 0.05 * d0.max()
    # the impact comes from the flat wheel: axle 2 is near sleeper 4 (within a revolution, pi D)
    acc = np.abs(flat.truth_arrays["ballast_acceleration"][:, 0]) - np.abs(base.truth_arrays["ballast_acceleration"][:, 0])
    t_hit = flat.truth_arrays["time_acc"][np.argmax(acc)]
    t_axle = flat.passages[0]["axle_times_s"]["4"][2]
    assert abs(t_hit - t_axle) * 45.0 / 3.6 < np.pi * 1.05


def test_random_walk_drift_is_continuous_and_scaled():
    rng = np.random.default_rng(0)
    t = np.arange(0.0, 3600.0, 0.5)
    w = drift_signal(t, 1e-3, "random_walk", rng)
    assert np.std(np.diff(w)) == pytest.approx(1e-3 * np.sqrt(0.5), rel=0.05)
    assert np.allclose(drift_signal(t, 2e-3, "linear", rng), 2e-3 * t)


def test_cycle_drift_starts_at_its_rate_and_spans_its_amplitude():
    t = np.arange(0.0, 7200.0, 0.5)
    d = drift_signal(t, 1e-3, "cycle", None, period_s=3600.0)
    assert (d[1] - d[0]) / 0.5 == pytest.approx(1e-3, rel=1e-4)
    assert np.ptp(d) == pytest.approx(2 * 1e-3 * 3600.0 / (2 * np.pi), rel=1e-4)
    assert d[7200] == pytest.approx(0.0, abs=1e-9)  # one period later


def test_creep_drift_starts_at_its_rate_and_slows_as_a_logarithm():
    t = np.arange(0.0, 7200.0, 0.5)
    d = drift_signal(t, 1e-3, "creep", None, time_constant_s=1800.0)
    assert d[0] == 0.0
    assert (d[1] - d[0]) / 0.5 == pytest.approx(1e-3, rel=1e-3)
    # slope rate T / (T + t): a quarter of the first at t = 3 T
    assert (d[10801] - d[10799]) / 1.0 == pytest.approx(0.25e-3, rel=1e-3)
    assert d[-1] == pytest.approx(1e-3 * 1800.0 * np.log1p((7200.0 - 0.5) / 1800.0), rel=1e-9)
    with pytest.raises(InputError, match="time_constant_s"):
        build_track(SynthConfig.preset("clean", n_passages=1, effects=[
            {"effect": "transducer_drift", "channel": "CDL1", "rate_mm_per_h": 1, "kind": "creep",
             "time_constant_s": -5}]))


def test_bad_effect_parameters():
    with pytest.raises(InputError, match="kind"):
        build_track(SynthConfig.preset("clean", n_passages=1, effects=[
            {"effect": "transducer_drift", "channel": "CDL1", "rate_mm_per_h": 1, "kind": "wobble"}]))
    with pytest.raises(InputError, match="fraction"):
        build_track(SynthConfig.preset("clean", n_passages=1, effects=[{"effect": "lateral_imbalance",
                                                                        "fraction": 1.2}]))
    with pytest.raises(InputError, match="exactly one"):
        build_track(SynthConfig.preset("clean", n_passages=1, effects=[{"effect": "wheel_flat"}]))
    with pytest.raises(InputError, match="module"):
        build_track(SynthConfig.preset("clean", n_passages=1, effects=[{"effect": "time_offset", "offset_ms": 3}]))
