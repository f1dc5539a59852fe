"""Physics of the synthetic track: statics, Winkler limit, Table 1, dynamics."""

import numpy as np
import pytest

from loadshare.synth import SynthConfig, build_track, static_sharing
from loadshare.synth.dynamics import Observables, PassageSimulator
from loadshare.synth.kernels import band_cholesky, band_solve
from loadshare.synth.dynamics import to_band
from loadshare.synth.track import SupportLaw, TrackModel, TrackParams, hermite
from loadshare.synth.vehicles import hertz_stiffness, train_wheels

PAPER_TABLE1 = {"clean": [8.92, 24.31, 33.54, 24.31, 8.92], "sandy": [2.06, 25.01, 45.86, 25.01, 2.06]}


def test_hermite_partition_and_slope():
    le = 0.3
    for xi in (0.0, 0.2, 0.5, 1.0):
        N = hermite(xi, le)
        assert N[0] + N[2] == pytest.approx(1.0)          # rigid translation
        assert N[1] + N[3] + le * N[2] == pytest.approx(le * xi)  # rigid rotation: w = x


def test_band_cholesky_solves_spd_system():
    tm = TrackModel(TrackParams(n_sleepers=15), -4.2)
    A = tm.K + 1e6 * tm.M
    p = tm.half_bandwidth
    L = to_band(A, p)
    band_cholesky(L)
    n = A.shape[0]
    Lt = np.zeros((n + p, p + 1))
    Lt[:n] = L.T
    b = np.random.default_rng(0).standard_normal(n)
    x, r = np.zeros(n + p), np.zeros(n + p)
    band_solve(Lt, 1.0 / L[0], b, x, r)
    assert np.allclose(A @ x[:n], b, rtol=1e-9, atol=1e-9 * np.abs(b).max())


def test_winkler_limit_dense_soft_supports():
    """Dense, soft discrete supports -> beam on elastic foundation (Winkler).

    w(x) = Q beta / (2 k) exp(-beta |x|) (cos beta|x| + sin beta|x|),
    beta = (k / 4 EI)^(1/4), k the foundation modulus [N/m^2].
    """
    a, k_found = 0.1, 2.0e7
    p = TrackParams(sleeper_spacing_m=a, n_sleepers=241, elements_per_bay=1, pad_k_N_m=1e14,
                    ballast_k_N_m=k_found * a)
    tm = TrackModel(p, -12.0)
    Q = 100e3
    u, R = tm.static([(0, 0.0, Q), (1, 0.0, Q)])
    beta = (k_found / (4 * p.rail_EI)) ** 0.25
    x = tm.x_nodes
    w = u[tm.rail_dof[0, :, 0]]
    mask = np.abs(x) < 3.0
    wx = Q * beta / (2 * k_found) * np.exp(-beta * np.abs(x)) * (np.cos(beta * np.abs(x)) + np.sin(beta * np.abs(x)))
    assert w[np.argmin(np.abs(x))] == pytest.approx(wx[np.argmin(np.abs(x))], rel=0.02)
    assert np.max(np.abs(w[mask] - wx[mask])) < 0.02 * wx.max()
    assert R.sum() == pytest.approx(2 * Q, rel=1e-8)


@pytest.mark.parametrize("section", ["clean", "sandy"])
def test_presets_reproduce_table1(section):
    cfg = SynthConfig.preset(section, n_passages=1)
    tm, es, laws = build_track(cfg)
    sh = static_sharing(tm, laws)
    eq2 = np.array(sh["single_axle"]["by_sleeper"]["1"]["eq2_pct"])
    assert np.max(np.abs(eq2 - PAPER_TABLE1[section])) < 1.5
    # symmetric about the loaded sleeper, and the same above every instrumented sleeper
    assert eq2[0] == pytest.approx(eq2[4]) and eq2[1] == pytest.approx(eq2[3])
    assert np.allclose(sh["single_axle"]["mean_eq2_pct"], eq2, atol=1e-3)
    dual = np.array(sh["dual_axle"]["ratios_pct"])
    assert dual.sum() == pytest.approx(200.0, abs=0.01)
    assert dual[2] > dual[3] and dual[5] > dual[4]   # the paper's "M" shape


def test_static_equilibrium_with_voided_sleeper():
    cfg = SynthConfig.preset("clean", n_passages=1, effects=[{"effect": "voided_sleeper", "sleeper": "1",
                                                              "gap_mm": 0.3}])
    tm, es, laws = build_track(cfg)
    Q = 225.6e3
    _, R_lin = tm.static([(0, 0.0, Q / 2), (1, 0.0, Q / 2)])
    _, R = tm.static([(0, 0.0, Q / 2), (1, 0.0, Q / 2)], laws)
    i = tm.sleeper_index(0.0)
    assert R.sum() == pytest.approx(Q, rel=1e-9)
    assert 0 < R[i].sum() < 0.9 * R_lin[i].sum()
    # a gap larger than the deflection: the sleeper carries nothing
    law = {(i, s): SupportLaw(tm.ballast_k[i, s], 0.0, gap=5e-3) for s in (0, 1)}
    _, R0 = tm.static([(0, 0.0, Q / 2), (1, 0.0, Q / 2)], law)
    assert R0[i].sum() == pytest.approx(0.0, abs=1e-6) and R0.sum() == pytest.approx(Q, rel=1e-9)


def test_stiffening_support_law_matches_its_formula():
    law = SupportLaw(1e8, 0.0, w_ref=1e-3, n=2.0)
    f, df = law.force(0.5e-3, 0.0, 0.0)
    assert f == pytest.approx(1e8 * 0.5e-3 * (1 + 0.25))
    h = 1e-9
    assert df == pytest.approx((law.force(0.5e-3 + h, 0, 0)[0] - law.force(0.5e-3 - h, 0, 0)[0]) / (2 * h), rel=1e-5)


def _slow_passage(track_params, laws_fn=None, speed=2.0, dt=1e-3, left=0.6):
    tm = TrackModel(track_params, -0.6 * (track_params.n_sleepers // 2))
    laws = laws_fn(tm) if laws_fn else {}
    sim = PassageSimulator(tm, dt, laws)
    names, lay, loads, wh = train_wheels("C70E", True, left_fraction=left)
    rows = []
    for s in range(track_params.n_sleepers):
        for r in (0, 1):
            d, w = tm.seat(s, r)
            rows.append((f"P{s}{r}", d, w, (track_params.pad_k_N_m, track_params.pad_c_Ns_m, 0.0), None))
        for side in (0, 1):
            d, w = tm.half(s, side)
            rows.append((f"R{s}{side}", d, w, (tm.ballast_k[s, side], tm.ballast_c[s, side], 0.0),
                         sim.nl_index(s, side)))
    obs = Observables.build(rows)
    L = tm.x_nodes[-1] - tm.x_nodes[0]
    n = int((L + lay.offset_m[-1]) / speed / dt)
    out, it = sim.run(wh, speed, +1, tm.x_nodes[0], n, np.zeros((2, 4)), tm.x_nodes[0] - 1, 20.0, obs, ramp_len=1.0)
    t = (np.arange(n) + 1) * dt
    return tm, lay, wh, out, t


def test_static_equilibrium_per_rail_in_a_slow_passage():
    p = TrackParams(n_sleepers=21)
    tm, lay, wh, out, t = _slow_passage(p)
    speed = 2.0
    ns = p.n_sleepers
    pad = out[:, :ns * 4].reshape(len(t), ns, 4)[:, :, :2]
    reac = out[:, :ns * 4].reshape(len(t), ns, 4)[:, :, 2:]
    x_w = tm.x_nodes[0] + speed * t[:, None] - wh.offset_m[None, :]
    lo, hi = tm.x_nodes[0] + 1.0, tm.x_nodes[-1] - 1.0
    on = (x_w > lo) & (x_w < hi)
    # instants with every wheel either fully on (beyond the load ramp) or off the rail
    ok = ~np.any((x_w > tm.x_nodes[0]) & (x_w <= lo) | (x_w >= hi) & (x_w < tm.x_nodes[-1]), axis=1)
    ok &= on.any(axis=1)
    assert ok.sum() > 100
    for r in (0, 1):
        applied = (on * (wh.rail == r) * wh.load_N).sum(axis=1)
        assert np.allclose(pad[ok, :, r].sum(axis=1), applied[ok], rtol=2e-3)
    assert np.allclose(reac[ok].sum(axis=(1, 2)), (on * wh.load_N).sum(axis=1)[ok], rtol=2e-3)


def test_slow_passage_matches_statics_with_voided_sleeper():
    p = TrackParams(n_sleepers=21)
    i_void = 10
    laws_fn = lambda tm: {(i_void, s): SupportLaw(tm.ballast_k[i_void, s], tm.ballast_c[i_void, s], gap=0.4e-3)
                          for s in (0, 1)}
    tm, lay, wh, out, t = _slow_passage(p, laws_fn, left=0.5)
    x_w = tm.x_nodes[0] + 2.0 * t - wh.offset_m[0]
    k = np.argmin(np.abs(x_w - tm.x_sleepers[i_void]))   # first axle above the voided sleeper
    ns = p.n_sleepers
    reac = out[k, :ns * 4].reshape(ns, 4)[:, 2:]
    loads = [(int(r), float(tm.x_nodes[0] + 2.0 * t[k] - o), float(P)) for r, o, P in zip(wh.rail, wh.offset_m,
                                                                                         wh.load_N)
             if tm.x_nodes[0] + 1.0 < tm.x_nodes[0] + 2.0 * t[k] - o < tm.x_nodes[-1] - 1.0]
    _, R = tm.static(loads, laws_fn(tm))
    assert np.allclose(reac, R, atol=0.01 * np.abs(R).max())


def test_hertz_stiffness_order_of_magnitude():
    kh = hertz_stiffness(112.8e3, 0.84)
    assert 1.0e9 < kh < 2.0e9


def test_roughness_keeps_displacement_quasi_static_and_excites_ballast():
    """The dynamic part of the sleeper displacement stays at the noise level,
    while the ballast acceleration reaches the order of the paper's 0.7 g."""
    from loadshare.synth import generate
    kw = dict(n_passages=1, seed=3, consists=["DF4+C70E"], direction_mix=1.0, speed_kmh_range=(45.0, 45.0))
    rough = generate(SynthConfig.preset("sandy", **kw))
    smooth = generate(SynthConfig.preset("sandy", roughness_rms_um=0.0, **kw))
    d1 = rough.truth_arrays["sleeper_displacement"]
    d0 = smooth.truth_arrays["sleeper_displacement"]
    dyn_rms = np.sqrt(np.mean((d1 - d0)[np.abs(d0) > 2e-5] ** 2))
    assert dyn_rms < 3e-6                                  # m, below the 3 um transducer noise
    a1 = np.abs(rough.truth_arrays["ballast_acceleration"]).max() / 9.81
    a0 = np.abs(smooth.truth_arrays["ballast_acceleration"]).max() / 9.81
    assert a0 < 0.2 < 0.4 < a1 < 1.5
