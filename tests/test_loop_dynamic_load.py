"""The dynamic wheel load (:mod:`loadshare.loop.dynamic_load`): a planted per-wheel
fluctuation recovered sample by sample, its prior chosen by leaving transducers
out, nothing invented in pure noise; and through the field path, a track with
long-wave rail roughness (a load fluctuation the quasi-static model lacks, made
by the generator's vehicle-track dynamics, not by the estimator's equations)."""
import dataclasses

import numpy as np
import pytest

from loadshare.loop.dynamic_load import estimate, rail_seat_check
from loadshare.loop.effects import TimeOffset
from loadshare.loop.model import LoopModel
from test_loop_machinery import C0, K0, KPAD, NOISE, campaign


def _planted(sigma_b, sigma_e, seed=5, clock_ms=0.0):
    """Residuals of a campaign made of the model's per-axle columns times a
    random fluctuation smooth over a few samples, plus white noise; with
    ``clock_ms`` the channels of stream modB log on a clock that far ahead."""
    data = campaign(seed=seed, n_passages=3)
    m = LoopModel(data)
    theta = np.r_[np.log(K0), np.log(KPAD), C0]
    late = np.array([c.stream == "modB" for c in data.channels])
    rng = np.random.default_rng(seed + 100)
    infl = m.axle_influence(theta, [])
    R, truth = [], []
    kernel = np.ones(3) / np.sqrt(3.0)
    for p in data.passages:
        Y, U = m.axle_columns(infl, p)
        r = NOISE * rng.standard_normal(p.y.shape)
        bs = np.zeros((p.t.size, len(Y)))
        for j, (y, u) in enumerate(zip(Y, U)):
            if y is None:
                continue
            b = sigma_b * np.convolve(rng.standard_normal(p.t.size), kernel, "same")
            e = sigma_e * np.convolve(rng.standard_normal(p.t.size), kernel, "same")
            dy = b[:, None] * y + e[:, None] * u
            for c in np.nonzero(late)[0] if clock_ms else ():
                dy[:, c] = np.interp(p.t - 1e-3 * clock_ms, p.t, dy[:, c])
            r += dy
            bs[:, j] = b
        R.append(r)
        truth.append(bs)
    return data, m, theta, R, truth


def test_a_planted_wheel_load_is_recovered_and_a_left_out_transducer_predicted():
    data, m, theta, R, truth = _planted(0.01, 0.01)
    d = estimate(m, theta, [], data.passages, R, NOISE)
    assert d.rmse_before_m > 3 * NOISE
    # a transducer that took no part is predicted to near the noise
    assert d.rmse_heldout_m < 1.35 * NOISE
    assert d.rmse_fitted_m < d.rmse_heldout_m
    # the cross-validated prior is of the planted size (within a step of the grid)
    assert 0.004 <= d.sigma <= 0.03
    # the fluctuation itself, where the axle is near the instrumented sleepers
    est = np.concatenate([p.b.ravel() for p in d.passages])
    tru = np.concatenate([t.ravel() for t in truth])
    near = np.isfinite(est) & np.concatenate([_near(m, p) for p in data.passages])
    assert np.corrcoef(est[near], tru[near])[0, 1] > 0.8


def test_channels_on_another_clock_are_brought_onto_the_model_time():
    # 7 ms is most of a 100 Hz sample: the fluctuation of one instant lands on
    # another sample of the late channels
    data, m, theta, R, _ = _planted(0.01, 0.01, seed=6, clock_ms=7.0)
    offset = [TimeOffset(stream="modB")]
    aligned = estimate(m, np.r_[theta, 7e-3], offset, data.passages, R, NOISE)
    blind = estimate(m, theta, [], data.passages, R, NOISE)
    assert aligned.rmse_heldout_m < 1.35 * NOISE
    assert blind.rmse_heldout_m > 1.2 * aligned.rmse_heldout_m
    # the residuals come back on each channel's own clock
    assert aligned.passages[0].fitted.shape == R[0].shape


def _near(m, p, reach=0.6):
    """(n_t * n_axles,) mask: the axle is over the instrumented stretch."""
    lo, hi = m.data.sleeper_x_m.min() - reach, m.data.sleeper_x_m.max() + reach
    return ((p.x_axle >= lo) & (p.x_axle <= hi)).ravel()


def test_pure_noise_gets_the_smallest_prior_and_no_gain():
    data, m, theta, R, _ = _planted(0.0, 0.0, seed=8)
    d = estimate(m, theta, [], data.passages, R, NOISE)
    assert d.sigma == min(c[0] for c in d.cv)
    # a left-out transducer is predicted no better than by zero
    assert d.rmse_heldout_m >= 0.99 * d.rmse_before_m
    assert np.sqrt(np.nanmean(np.concatenate([p.b.ravel() for p in d.passages]) ** 2)) < 0.003


def test_refuses_without_a_noise_floor():
    data, m, theta, R, _ = _planted(0.0, 0.0, seed=9)
    with pytest.raises(ValueError, match="noise floor"):
        estimate(m, theta, [], data.passages, R, 0.0)
    assert rail_seat_check(m, R, R, estimate(m, theta, [], data.passages, R, NOISE)) == []  # no load cells


@pytest.mark.slow
def test_long_wave_roughness_through_the_field_path(tmp_path):
    """Rail roughness of 0.3-2 m wavelengths, 40 um RMS (a dynamic wheel load
    near 1 % at 45 km/h, the locomotive's larger than the wagons'): the loop
    must not name a track effect for it, the dynamic wheel load must carry
    what the quasi-static model leaves, and the rail-seat load cells, which
    take no part in the estimate, must see the same fluctuation."""
    from loadshare.ingest.campaign_file import opened_campaign
    from loadshare.loop import run_loop
    from loadshare.synth.config import SynthConfig
    from loadshare.synth.generate import generate
    from loadshare.synth.writer import write_campaign

    cfg = dataclasses.replace(SynthConfig.preset("clean", n_passages=4, n_wagons=2, seed=41, effects=[]),
                              roughness_rms_um=40.0, roughness_lambda_m=(0.3, 2.0))
    write_campaign(generate(cfg), tmp_path / "camp")
    with opened_campaign(tmp_path / "camp") as tree:
        r = run_loop(tree)
    j = r.to_json()
    dl = j["dynamic_wheel_load"]
    assert j["rmse_after_effects_mm"] > 2.0 * j["noise_floor_mm"]          # the roughness is seen
    assert dl["heldout_over_floor"] < 1.5
    assert dl["heldout_over_floor"] < 0.5 * j["rmse_after_effects_mm"] / j["noise_floor_mm"]
    # the whole model's RMSE is the held-out one
    assert j["rmse_after_mm"] == dl["rmse_heldout_channel_mm"] == j["rmse_after_dynamic_load_mm"]
    assert [a["effect"] for a in j["accepted"] if a["effect"] in ("support_stiffness", "sleeper_stiffness",
                                                                  "voided_sleeper", "nonlinear_support")] == []
    seat = dl["rail_seat_check"]
    assert seat and all(c["explained_share"] > 0.3 for c in seat)
    assert "dynamic wheel load" in j["verdict"]
    # the locomotive's axles stand out against the static model, not against the dynamic load
    assert j["unexplained"] == []


def test_a_common_lean_taken_into_the_zero_levels_is_given_back():
    """Every wheel of the campaign leans 1 % to one rail (e = 0.02, below a
    track effect) and the static model's zero levels took that in: the
    transducers read a step where no wheel is.  Profiled again with the
    fluctuation in place, the zero levels give it back, and a left-out
    transducer is predicted to near the noise there too."""
    data = campaign(seed=8, n_passages=3)
    m = LoopModel(data)
    theta = np.r_[np.log(K0), np.log(KPAD), C0]
    rng = np.random.default_rng(9)
    infl = m.axle_influence(theta, [])
    R = []
    for p in data.passages:
        _, U = m.axle_columns(infl, p)
        r = NOISE * rng.standard_normal(p.y.shape)
        for u in U:
            if u is not None:
                r += 0.02 * u
        R.append(r)
    zero = np.mean(np.concatenate(R), axis=0)
    assert np.max(np.abs(zero)) > 0.5 * NOISE
    R = [r - zero for r in R]
    kept = estimate(m, theta, [], data.passages, R, NOISE, zero_rounds=0)
    given = estimate(m, theta, [], data.passages, R, NOISE)
    assert given.rmse_heldout_m < 1.15 * NOISE
    assert kept.rmse_heldout_m > 1.1 * given.rmse_heldout_m
    quiet = [np.all(~np.isfinite(pl.b), axis=1) for pl in given.passages]
    far = np.concatenate([pl.heldout[q] for pl, q in zip(given.passages, quiet)])
    assert far.size > 100 and np.sqrt(np.nanmean(far**2)) < 1.2 * NOISE
