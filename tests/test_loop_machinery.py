"""The loop's machinery on campaigns made with its own forward model: effects
recovered at the right place with the right size, nothing found in pure
noise, the statistics behind the selection, the JSON contract and the CLI."""
import json
import subprocess
import sys

import numpy as np
import pytest

from loadshare.ingest.consist import Vehicle, axle_layout
from loadshare.errors import InputError
from loadshare.loop import LoopSettings, run_loop, write_json
from loadshare.loop.data import LoopData, layout_passage, paper_channels
from loadshare.loop.effects import ChannelGain, TimeOffset, VoidedSleeper
from loadshare.loop.model import LoopModel
from loadshare.loop.selection import bic, integrated_time
from loadshare.loop.track import track_bending_stiffness

DF4 = Vehicle("DF4", (0, 1.8, 3.6, 11.9, 13.7, 15.5), 225.6e3, 2.5, 20.5)
C70E = Vehicle("C70E", (0, 1.83, 9.21, 11.04), 225.6e3, 1.468, 13.976)
K0, KPAD, C0 = 6.0e7, 4.0e8, 6.0e4
NOISE = 2e-6


def campaign(effects=(), params=(), n_passages=4, seed=0, noise=NOISE, ei_factor=1.0):
    """A small campaign simulated by the loop's own model (+ white noise),
    on rails ``ei_factor`` times as stiff in bending as the handbook's."""
    rng = np.random.default_rng(seed)
    lay = axle_layout(["DF4", "C70E", "C70E"], {"DF4": DF4, "C70E": C70E})
    ch = paper_channels()
    for c in ch:
        c.stream = "modA" if int(c.sleeper) <= 4 else "modB"
    rate = 100.0
    ps = []
    for i in range(n_passages):
        v = 12.5 + rng.uniform(-1, 1)
        d = 1 if i % 2 == 0 else -1
        off = lay.relative_to_first_axle()
        t0 = 200.0 * i + 20.0
        t = np.arange(t0 - 2.0, t0 + off[-1] / v + 2.0, 1 / rate)
        load = lay.load_N * (1.0 if i % 3 else 0.35)
        load[:6] = 225.6e3
        p = layout_passage(f"run{i + 1:02d}", t, off, load, d, v, t0, len(ch), lay.vehicle_index)
        p.files = [f"run{i + 1:02d}_{c.stream}" for c in ch]
        ps.append(p)
    data = LoopData(ch, ps, [str(k) for k in range(1, 8)], -0.6 * np.arange(7), 0.6,
                    track_bending_stiffness("CHN60N"), rate)
    m = LoopModel(data)
    m.set_bending_stiffness(ei_factor)
    theta = np.r_[np.log(K0), np.log(KPAD), C0, np.asarray(params, float)]
    Y = m.predict(theta, list(effects), ps)
    for p, y in zip(ps, Y):
        p.y = y + 1e-4 + noise * rng.standard_normal(y.shape)
    return data


@pytest.fixture(scope="module")
def clean_result():
    return run_loop(campaign(seed=3))


def test_nothing_is_found_in_a_clean_campaign(clean_result):
    r = clean_result
    assert r.steps == []
    assert r.to_json()["accepted"] == []
    assert r.rmse_after_mm == pytest.approx(r.noise_floor_m * 1e3, rel=0.15)
    assert r.to_json()["unexplained"] == []
    j = r.to_json()
    assert j["baseline"]["k_kN_per_mm"] == pytest.approx(K0 * 1e-6, rel=0.02)


def test_voided_sleeper_is_named_with_its_gap():
    r = run_loop(campaign([VoidedSleeper("4")], [0.45e-3], seed=1))
    j = r.to_json()
    assert [a["effect"] for a in j["accepted"]] == ["voided_sleeper"]
    a = j["accepted"][0]
    assert a["where"] == {"sleeper": "4", "side": "both"}
    assert a["params"]["gap_mm"] == pytest.approx(0.45, rel=0.03)
    lo, hi = a["interval_95"]["gap_mm"]
    assert lo <= a["params"]["gap_mm"] <= hi
    assert j["rmse_after_mm"] < 1.2 * j["noise_floor_mm"] < j["rmse_before_mm"]
    assert a["delta_bic"] < -10
    # the voided sleeper carries less than its displacement says
    sh = j["sharing"]["single_axle"]["by_sleeper"]["4"]
    assert sh["corrected_pct"][2] < sh["displacement_pct"][2]


def test_gain_and_clock_offset_together():
    r = run_loop(campaign([ChannelGain("SDC2"), TimeOffset(stream="modB")], [0.08, 0.006], seed=2))
    found = {(a["effect"], tuple(a["where"].items())): a["params"] for a in r.to_json()["accepted"]}
    assert set(found) == {("channel_gain", (("channel", "SDC2"),)), ("time_offset", (("stream", "modB"),))}
    assert found[("channel_gain", (("channel", "SDC2"),))]["gain"] == pytest.approx(1.08, abs=0.004)
    assert found[("time_offset", (("stream", "modB"),))]["offset_ms"] == pytest.approx(6.0, abs=0.2)


def test_integrated_time_of_an_ar1_series():
    rng = np.random.default_rng(0)
    phi = 0.8
    e = rng.standard_normal(200_000)
    x = np.empty_like(e)
    x[0] = e[0]
    for i in range(1, x.size):
        x[i] = phi * x[i - 1] + e[i]
    # (1 + phi) / (1 - phi) = 9; the sum stops where rho < 0.05 (phi^14), i.e. 8.6
    assert integrated_time(x, floor=0.05) == pytest.approx(1 + 2 * sum(phi**k for k in range(1, 14)), rel=0.05)
    assert integrated_time(e) == pytest.approx(1.0, abs=0.05)


def test_bic_counts_independent_samples():
    # same fit, ten times the correlation length: ten times less evidence
    d1 = bic(0.9, 10000, 3, 1.0) - bic(1.0, 10000, 2, 1.0)
    d10 = bic(0.9, 10000, 3, 10.0) - bic(1.0, 10000, 2, 10.0)
    assert d1 < d10 < 0
    assert d1 == pytest.approx(10000 * np.log(0.9) + np.log(10000))


def test_json_contract_and_atomic_write(clean_result, tmp_path):
    out = tmp_path / "loop.json"
    write_json(clean_result.to_json(), out)
    j = json.loads(out.read_text())
    for key in ("rmse_before_mm", "rmse_after_mm", "noise_floor_mm", "accepted", "unexplained"):
        assert key in j
    assert not list(tmp_path.glob("*.tmp-*"))


def test_html_report_embeds_figures(clean_result, tmp_path):
    from loadshare.report.loop_html import write_html

    p = write_html(clean_result, tmp_path / "loop.html")
    text = p.read_text()
    assert text.count("data:image/png;base64,") >= 4
    assert "Verdict" in text


def test_bad_input():
    with pytest.raises(InputError):
        run_loop(campaign(n_passages=1))
    with pytest.raises(InputError):
        run_loop(campaign(n_passages=2), no_such_setting=1)
    assert LoopSettings().bic_threshold == 10.0


def test_cli_reports_a_missing_file(tmp_path):
    r = subprocess.run([sys.executable, "-m", "loadshare", "loop", str(tmp_path / "none.nc")],
                       capture_output=True, text=True)
    assert r.returncode == 2
    assert "error" in r.stderr


@pytest.mark.parametrize("x_sign", [1.0, -1.0])
def test_corrected_ratios_name_physical_sleepers(x_sign):
    """A soft sleeper on one side of the loaded one: the corrected ratios
    carry its label and place whichever way the labels run along x, and equal
    the support reactions of the beam solved directly."""
    from loadshare.loop.effects import SleeperStiffness
    from loadshare.loop.model import Fit
    from loadshare.loop.report import corrected_sharing

    ch = paper_channels()
    for c in ch:
        c.x_m = x_sign * 0.6 * (int(c.sleeper) - 1)
    p = layout_passage("p", np.linspace(0, 1, 10), [0.0], [2e5], 1, 3.0, 0.5, len(ch))
    labels = [str(k) for k in range(1, 8)]
    data = LoopData(ch, [p], labels, x_sign * 0.6 * np.arange(7), 0.6, track_bending_stiffness("CHN60N"), 10.0)
    m = LoopModel(data)
    base = np.r_[np.log(K0), np.log(KPAD), 0.0]
    soft = [SleeperStiffness("2")]
    fit0 = Fit([], base, 0.0, 1)
    fit1 = Fit(soft, np.r_[base, np.log(0.3)], 0.0, 1)
    sh = corrected_sharing(m, fit0, fit1, soft)["single_axle"]["by_sleeper"]
    one = sh["1"]
    assert one["sleepers"] == ["3'", "2'", "1", "2", "3"]
    assert one["x_m"] == pytest.approx([-1.2, -0.6, 0.0, 0.6, 1.2])
    assert one["x_track_m"] == pytest.approx([x_sign * v for v in (-1.2, -0.6, 0.0, 0.6, 1.2)])
    # the soft Sleeper 2 carries less than 2' on the other side
    c = one["corrected_pct"]
    assert c[3] < c[1] - 5.0
    # against the reactions of the track solved directly, k of Sleeper 2 lowered
    k = np.full(m.n_model_sleepers, K0)
    k[m.inst_model_idx[1]] *= 0.3
    # (the fitted k is the pad and the ballast in series; R is the pad force)
    w, R = m.beam.static_response(k, [0.0], [225.6e3])
    idx = [int(np.argmin(np.abs(m.x_model - x))) for x in one["x_track_m"]]
    assert c == pytest.approx(list(100 * R[idx] / R[idx].sum()), abs=0.05)
    assert sh["3"]["sleepers"] == ["1", "2", "3", "4", "5"]
    # one static bogie, front axle above Sleeper 1, the rear one toward Sleeper 4
    bog = corrected_sharing(m, fit0, fit1, soft)["dual_axle"]["static_bogie"]
    w, R = m.beam.static_response(k, [0.0, x_sign * 1.83], [225.6e3, 225.6e3])
    idx = [int(np.argmin(np.abs(m.x_model - x))) for x in bog["x_track_m"]]
    assert bog["x_track_m"][2] == 0.0 and bog["x_track_m"][5] == pytest.approx(x_sign * 1.8)
    assert bog["corrected_pct"] == pytest.approx(list(200 * R[idx] / R[idx].sum()), abs=0.05)


def test_stiffening_exponent_is_free():
    """A stiffening law with n = 3.5 in the data: the fit recovers the
    exponent from n = 2, and the report gives it (not a fixed 2)."""
    from loadshare.loop.baseline import fit_theta
    from loadshare.loop.effects import NonlinearSupport

    eff = NonlinearSupport("4", s_ref_m=3e-4)
    data = campaign([eff], [0.6, 3.5], n_passages=2, seed=5)
    m = LoopModel(data)
    th0 = np.r_[np.log(K0), np.log(KPAD), C0, 0.2, 2.0]
    f = fit_theta(m, [eff], th0, [3, 4], max_nfev=40)
    rep = eff.report(f.theta[3:], m)
    assert rep["n"] == pytest.approx(3.5, abs=0.15)
    assert rep["w_ref_mm"] == pytest.approx(0.3 * 0.6 ** (-1 / 3.5), rel=0.05)
    assert f.rmse < 1.2 * NOISE


def test_cross_validation_folds_never_see_their_held_out_passages():
    """Each fold's fits (baseline, start points, candidate) come from its
    training passages alone: spoiling the held-out passage of a fold leaves
    that fold's parameters exactly as they were."""
    from loadshare.loop.selection import FoldStates, cross_validate

    def fold0(spoil):
        data = campaign([ChannelGain("SDC2")], [0.08], n_passages=2, seed=4)
        m = LoopModel(data)
        st = FoldStates(m, 2)
        held = st.splits[0][1]
        if spoil:
            for i in held:
                data.passages[i].y = 3.0 * data.passages[i].y[::-1] + 1e-3
        th = st.current(m, [], 0).copy()
        cross_validate(m, [], ChannelGain("SDC2"), st, k=2)
        return th, st.pending[0]

    a, pa = fold0(False)
    b, pb = fold0(True)
    assert np.array_equal(a, b)
    assert np.array_equal(pa, pb)
    assert pa[-1] == pytest.approx(0.08, abs=0.01)


def test_ballast_stiffness_in_series_with_the_pad():
    """The support of a rail seat is its pad and the ballast in series: a
    ballast factor changes ``k`` by less than itself, by nothing at 1, by
    itself with a rigid pad."""
    from loadshare.loop.effects import series_log_ratio

    k0, kp = 6e7, 4e8
    kb0 = 1.0 / (1.0 / k0 - 1.0 / kp)
    f = np.array([0.5, 1.0, 1.3])
    want = np.log(1.0 / (1.0 / kp + 1.0 / (f * kb0)) / k0)
    np.testing.assert_allclose(series_log_ratio(f, k0, kp), want, rtol=1e-12)
    assert series_log_ratio(1.0, k0, kp) == pytest.approx(0.0, abs=1e-15)
    assert np.all(np.abs(series_log_ratio(f, k0, kp)) < np.abs(np.log(f)) + 1e-15)
    np.testing.assert_allclose(series_log_ratio(f, k0, 1e6 * k0), np.log(f), atol=1e-5)
    # a pad no stiffer than the whole support: the factor acts on the support
    np.testing.assert_allclose(series_log_ratio(f, k0, 0.5 * k0), np.log(f))


def test_stiffness_wave_is_recovered_from_its_own_form():
    """A ballast stiffness wave planted through the model is fitted back from
    a start a quarter-wave off: wavelength, amplitude and phase, and the
    report's phase is the one of ``1 + A sin(2 pi x / L + phi)``."""
    from loadshare.loop.baseline import fit_theta
    from loadshare.loop.effects import StiffnessWave

    data = campaign(n_passages=1)
    m = LoopModel(data)
    w = StiffnessWave(m)
    lo, hi = w.bounds()
    s = data.spacing_m
    assert hi[2] == pytest.approx(1.0 / (2 * s)) and lo[2] == pytest.approx(1.0 / (2 * (3.6 + s)))
    A, L, phi = 0.3, 3.3, 0.8
    p = [A * np.cos(phi), A * np.sin(phi), 1.0 / L]
    fb = w.ballast_factor(p, m)
    np.testing.assert_allclose(fb, 1.0 + A * np.sin(2 * np.pi * m.x_model / L + phi))
    rep = w.report(p, m)
    assert rep["amplitude"] == pytest.approx(A) and rep["phase_rad_at_x0"] == pytest.approx(phi)
    assert rep["wavelength_sleepers"] == pytest.approx(L / s)
    data = campaign([w], p, n_passages=2, seed=3)
    m = LoopModel(data)
    th0 = np.r_[np.log(K0), np.log(KPAD), C0, 0.0, 0.0, 1.0 / 4.0]
    f = fit_theta(m, [w], th0, [0, 1, 3, 4, 5], max_nfev=60)
    rep = w.report(f.theta[3:], m)
    assert rep["wavelength_m"] == pytest.approx(L, rel=0.01)
    assert rep["amplitude"] == pytest.approx(A, abs=0.01)
    assert rep["phase_rad_at_x0"] == pytest.approx(phi, abs=0.03)
    assert f.rmse < 1.2 * NOISE


def test_loads_and_a_stiffening_law_are_refined_together():
    """Axle loads refined on the linear baseline absorb a stiffening ballast
    (a heavy axle looks light on a bed that stiffens under it); once the law
    is added, the loads and the law must be refitted together.  Taking them
    in turn crawls along that trade-off (six plain rounds leave the exponent
    at 1.4 of 3 and 2.7 times the noise); the extrapolated rounds reach
    the law and the noise floor."""
    from loadshare.loop.baseline import alternate_with_loads, fit_theta
    from loadshare.loop.effects import NonlinearSupport

    eff = NonlinearSupport(None, s_ref_m=6e-4)
    data = campaign([eff], [2.0, 3.0], n_passages=3, seed=7)
    rng = np.random.default_rng(1)
    for p in data.passages:
        f = 1 + 0.03 * rng.standard_normal(p.load_N.size)
        f[:6] = 1.0  # the locomotive: the loads' nominal anchor
        p.load_N = p.load_N * f
    m = LoopModel(data)
    fb = fit_theta(m, [], np.r_[np.log(K0), np.log(KPAD), C0], [0, 1, 2], max_nfev=30)
    fb = alternate_with_loads(m, [], fb, [0, 1, 2], rounds=4, iterations=2, max_nfev=30)
    f0 = fit_theta(m, [eff], np.r_[fb.theta, 0.2, 2.0], [0, 1, 2, 3, 4], max_nfev=30)
    assert f0.rmse > 4 * NOISE  # the loads hold the law back
    f = alternate_with_loads(m, [eff], f0, [0, 1, 2, 3, 4], rounds=6, iterations=1, max_nfev=30)
    assert f.rmse < 1.15 * NOISE
    assert eff.report(f.theta[3:], m)["n"] == pytest.approx(3.0, abs=0.5)


def test_a_smooth_drift_is_screened_in_closed_form():
    """A channel drifting as Legendre P_1..P_3 of the campaign's time: the
    screen's closed-form least squares gives the coefficients back, and the
    report its range over the campaign."""
    from loadshare.loop.baseline import screen_fit
    from loadshare.loop.effects import SmoothDrift

    c = [4e-6, -6e-6, 1.5e-6]
    eff = SmoothDrift("SDR5")
    data = campaign([eff], c, n_passages=5, seed=6)
    m = LoopModel(data)
    th = np.r_[np.log(K0), np.log(KPAD), C0]
    f = screen_fit(m, [], th, SmoothDrift("SDR5"), data.passages)
    assert f.theta[3:] == pytest.approx(c, abs=0.15e-6)
    assert f.rmse < 1.05 * NOISE
    u = np.linspace(-1, 1, 2001)
    d = sum(ci * np.polynomial.legendre.Legendre.basis(i + 1)(u) for i, ci in enumerate(c))
    assert eff.report(f.theta[3:], m)["range_mm"] == pytest.approx(1e3 * np.ptp(d), rel=0.01)



@pytest.mark.parametrize("ei_factor", [1.0, 1.06])
def test_the_rails_bending_stiffness_is_fitted_where_the_support_varies(ei_factor):
    """Rails 6 % stiffer in bending than the handbook's spread each load
    further over a support whose stiffness varies from sleeper to sleeper;
    fitted on the handbook EI a shape error is left near every axle and the
    pad bends to make up for it.  The profile gives the factor back (and 1
    where the handbook is right) inside its interval, with the pad."""
    from loadshare.loop.baseline import fit_theta, profile_bending_stiffness
    from loadshare.loop.effects import StiffnessWave

    w = StiffnessWave(LoopModel(campaign(n_passages=1)))
    p = [0.3, 0.1, 1.0 / 3.0]
    data = campaign([w], p, n_passages=3, seed=8, ei_factor=ei_factor)
    m = LoopModel(data)
    f = fit_theta(m, [w], np.r_[np.log(K0), np.log(KPAD), C0, p], list(range(6)), max_nfev=40)
    if ei_factor != 1.0:
        assert f.rmse > 1.1 * NOISE
    g, rec = profile_bending_stiffness(m, [w], f, loads_known=True)
    assert rec["factor"] == pytest.approx(ei_factor, abs=0.004)
    assert m.EI == pytest.approx(rec["factor"] * data.EI)
    lo, hi = rec["factor_interval_95"]
    assert lo < ei_factor < hi
    assert np.exp(g.theta[1]) == pytest.approx(KPAD, rel=0.03)
    assert g.rmse < 1.01 * NOISE


def test_the_handbook_bending_stiffness_stays_where_the_data_cannot_tell_it():
    """On a uniform support the influence lines' width is EI over the
    support's stiffness and the pad's share sets their depth: a 4 % stiffer
    rail is made up by a softer pad to the noise floor, the profile is flat,
    and the handbook EI is kept rather than a value the noise picks."""
    from loadshare.loop.baseline import fit_theta, profile_bending_stiffness

    data = campaign(n_passages=3, seed=8, ei_factor=1.04)
    m = LoopModel(data)
    f = fit_theta(m, [], np.r_[np.log(K0), np.log(KPAD), C0], [0, 1, 2], max_nfev=40)
    assert f.rmse < 1.01 * NOISE
    assert np.exp(f.theta[1]) < 0.9 * KPAD
    g, rec = profile_bending_stiffness(m, [], f, loads_known=True)
    assert rec["fitted"] is False and rec["factor"] == 1.0 and m.ei_factor == 1.0
    assert g is f


def test_a_stiffness_profile_is_screened_by_its_fit_not_as_a_drift():
    """A smooth stiffness profile carries a basis over the sleepers, as a
    smooth drift carries one over time; only the drift's is a channel's, to
    be solved in closed form.  A profile planted through the model is
    screened by its own fit and found again."""
    from loadshare.loop.baseline import screen_fit
    from loadshare.loop.effects import StiffnessProfile

    prof = StiffnessProfile(LoopModel(campaign(n_passages=1)), basis="per_sleeper")
    a = np.array([0.0, -0.1, 0.2, -0.4, 0.0, 0.15, 0.2])
    data = campaign([prof], a, n_passages=2, seed=5)
    m = LoopModel(data)
    cand = StiffnessProfile(m, basis="per_sleeper")
    f = screen_fit(m, [], np.r_[np.log(K0), np.log(KPAD), C0], cand, data.passages)
    assert f.theta[3:] == pytest.approx(a, abs=0.02)
    assert f.rmse < 1.05 * NOISE
