"""Track models: the paper's Gaussians, the Winkler beam and the discretely supported rail."""
import importlib.util
import pathlib
import time

import numpy as np
import pytest
from scipy.integrate import quad

from loadshare.errors import InputError
from loadshare.models import (CHN60N_EI, DiscreteBeam, DiscreteRail, GapSupport, GaussianSharing, LinearSupport,
                              PaperGaussian, TrainPassage, WinklerBeam, WinklerSharing, gaussian_sharing, paper_gaussian,
                              series_stiffness, winkler_beta, winkler_deflection, winkler_reactions)

_spec = importlib.util.spec_from_file_location(
    "paper_tables", pathlib.Path(__file__).parent / "fixtures" / "paper_tables.py")
T = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(T)

A = T.SLEEPER_SPACING_M
X5 = np.array([-2, -1, 0, 1, 2]) * A  # Table 1 sleepers relative to the wheel
XS7 = -A * np.arange(7)  # instrumented sleepers 1..7
Q_WHEEL = 112.8e3  # half a 225.6 kN axle, N


def bogie_train(n_wagons=2):
    """Axle offsets of a DF4 and C70E wagons behind the first axle, m."""
    offs = [0.0, 1.8, 3.6, 11.9, 13.7, 15.5]
    base = 20.5 + 1.468
    for _ in range(n_wagons):
        offs += [base + o for o in (0.0, 1.83, 9.21, 11.04)]
        base += 13.976
    return np.asarray(offs)


def passage(offs, loads=None, direction=-1, v=12.5, fs=400.0, x_m=None, name="p"):
    x_m = np.repeat(XS7, 3) if x_m is None else x_m
    lead = 12.0
    t = np.arange(0.0, (offs[-1] + 2 * lead + 4.0) / v, 1.0 / fs)
    x0 = (XS7.max() + lead) if direction == -1 else (XS7.min() - lead)
    loads = np.full(offs.size, Q_WHEEL) if loads is None else loads
    return TrainPassage(time_s=t, x_front0_m=x0, speed_mps=v, direction=direction, axle_offsets_m=offs,
                        axle_loads_N=loads, x_m=x_m, name=name)


# ------------------------------------------------------------------ Eq. 1

@pytest.mark.parametrize("section", ["clean", "sandy"])
def test_eq1_sigma_of_table1(section):
    m = GaussianSharing().fit(X5, T.TABLE1[section])
    assert m.sigma_ == pytest.approx(T.SIGMA_REFERENCE_M[section], abs=0.005)
    assert 0 < m.sigma_stderr_ < 0.05
    assert m.score(X5, T.TABLE1[section]) > 0.99
    assert np.isclose(m.predict(X5).sum(), 100.0)


def test_eq1_recovers_sigma_between_sleepers():
    x6 = (np.arange(6) - 2.5) * A  # wheel between sleepers: n = 6
    rng = np.random.default_rng(0)
    y = gaussian_sharing(x6, 0.55) + rng.normal(0, 0.3, (8, 6))
    m = GaussianSharing().fit(x6, y)
    assert abs(m.sigma_ - 0.55) < 4 * m.sigma_stderr_ + 1e-3
    assert m.rmse(x6, y) == pytest.approx(0.3, rel=0.35)


def test_eq1_sigma_bootstrap_over_passages():
    from loadshare.sharing.ratios import bootstrap_ci

    rng = np.random.default_rng(4)
    rows = gaussian_sharing(X5, 0.62) * (1 + 0.05 * rng.standard_normal((12, 5)))
    r = bootstrap_ci(rows, lambda R: GaussianSharing().fit(X5, np.mean(R, axis=0)).sigma_, n_boot=200, seed=3)
    assert r.low < 0.62 < r.high and r.high - r.low < 0.1


# ------------------------------------------------------------------ Eq. 3

def test_eq3_decays_away_from_wheel():
    y = paper_gaussian(np.array([0.0, 0.6, 1.2, 5.0]), 60.0, 0.6, 0.0, 1.0)
    assert np.all(np.diff(y) < 0) and y[-1] == pytest.approx(1.0, abs=1e-6)


def test_eq3_recovers_parameters_with_consistent_stderr():
    truth = np.array([60.0, 0.55, 0.05, 1.5])
    x = np.linspace(-1.5, 1.5, 31)
    hits, n = np.zeros(4), 40
    for seed in range(n):
        rng = np.random.default_rng(seed)
        y = paper_gaussian(x, *truth) + rng.normal(0, 0.8, x.size)
        m = PaperGaussian().fit(x, y)
        z = np.abs(m.params_ - truth) / m.stderr_
        assert np.all(z < 5)
        hits += z < 1.96
    coverage = hits / n
    assert np.all((coverage >= 0.8) & (coverage <= 1.0)), coverage
    assert m.cov_.shape == (4, 4) and np.allclose(m.cov_, m.cov_.T)


def test_eq3_table1_trends_of_the_paper():
    clean = PaperGaussian(x0=0.0).fit(X5, T.TABLE1["clean"])
    sandy = PaperGaussian(x0=0.0).fit(X5, T.TABLE1["sandy"])
    a_c, b_c, x0_c, c_c = clean.params_
    a_s, b_s, x0_s, c_s = sandy.params_
    # paper: sand raises a, lowers b and c, so a/b grows
    assert a_s > a_c and b_s < b_c and c_s < c_c and a_s / b_s > a_c / b_c
    assert x0_c == 0.0 and clean.stderr_[2] == 0.0
    assert np.allclose(clean.predict(X5), T.TABLE1["clean"], atol=1e-6)


def test_gaussian_bad_input():
    with pytest.raises(ValueError, match="one ratio per position"):
        GaussianSharing().fit(X5, [1.0, 2.0])
    with pytest.raises(InputError, match="sigma"):
        gaussian_sharing(X5, -1.0)
    with pytest.raises(ValueError, match="not fitted"):
        PaperGaussian().predict(X5)
    with pytest.raises(ValueError, match="free parameters"):
        PaperGaussian().fit(X5[:3], [1.0, 2.0, 1.0])


# ------------------------------------------------------------------ Winkler

def test_winkler_equilibrium_and_symmetry():
    u, Q = 8.0e7, Q_WHEEL
    b = float(winkler_beta(u))
    total, _ = quad(lambda x: u * winkler_deflection(x, Q, u), -40 / b, 40 / b, points=[0.0], limit=400)
    assert total == pytest.approx(Q, rel=1e-8)
    x = np.linspace(0.05, 5, 50)
    assert np.allclose(winkler_deflection(x, Q, u), winkler_deflection(-x, Q, u))
    assert winkler_deflection(0.0, Q, u) == pytest.approx(Q * b / (2 * u))
    # beta given instead of u
    assert winkler_deflection(0.3, Q, beta=b) == pytest.approx(winkler_deflection(0.3, Q, u))
    # Zimmermann reactions on 0.6 m sleepers carry the load (discrete sum of a smooth line)
    xs = A * np.arange(-40, 41)
    R = winkler_reactions(xs, [0.0, 1.8], [Q, Q], u, A)
    assert R.sum() == pytest.approx(2 * Q, rel=0.01)


def test_winkler_ratio_fit_recovers_beta():
    truth = WinklerSharing(u=6.0e7, axle_x_m=(0.0, -1.8), total=200.0)
    x8 = np.array([2, 1, 0, -1, -2, -3, -4, -5]) * A
    y = truth.predict(x8)
    assert y.sum() == pytest.approx(200.0)
    m = WinklerSharing(u=2e8, axle_x_m=(0.0, -1.8), total=200.0).fit(x8, y)
    assert m.u_ == pytest.approx(6.0e7, rel=1e-6)
    assert m.beta_ == pytest.approx(float(winkler_beta(6.0e7, CHN60N_EI)))
    assert m.k_support_ == pytest.approx(6.0e7 * A)


def test_winkler_displacement_fit_with_unknown_load():
    rng = np.random.default_rng(2)
    offs = bogie_train(1)
    ps = [passage(offs, fs=200.0, name=str(i)) for i in range(2)]
    truth = WinklerBeam(u=7.0e7)
    Y = [y * 0.9 + rng.normal(0, 5e-6, y.shape) for y in truth.predict_passages(ps)]  # loads 10 % lower
    m = WinklerBeam(u=3e7, fit_load=True).fit(ps, Y)
    assert m.u_ == pytest.approx(7.0e7, rel=0.01)
    assert m.load_factor_ == pytest.approx(0.9, rel=0.01)
    assert abs(m.load_factor_ - 0.9) < 5 * m.load_factor_stderr_ + 1e-4
    assert m.rmse(ps, Y) == pytest.approx(5e-6, rel=0.1)
    assert m.score(ps, Y) > 0.99


# ------------------------------------------------------------------ discrete rail

def rail(k=5e7, n=41, spacing=A):
    x = spacing * (np.arange(n) - n // 2)
    return DiscreteRail(x, CHN60N_EI, np.broadcast_to(k, (n,)).astype(float))


def test_discrete_reactions_sum_to_load():
    r = rail(k=np.linspace(3e7, 9e7, 41))
    w, R = r.static(np.array([[0.13, -1.70, 4.01], [-3.3, -1.47, 2.2]]), [1e5, 1.2e5, 0.8e5])
    assert np.allclose(R.sum(axis=-1), 3.0e5, rtol=1e-10)
    assert np.all(w[:, 20] > 0)


def test_discrete_maxwell_betti():
    r = rail(k=np.random.default_rng(4).uniform(2e7, 1e8, 41))
    G = r.influence_displacement(r.x_nodes)  # G[i, j]: w_j for a unit load at node i
    assert np.allclose(G, G.T, rtol=1e-9, atol=1e-12 * G.max())
    # load between sleepers: w_j(x) equals the deflection at x for a unit load at j
    x = np.array([0.17, -2.05, 3.3])
    wj = r.influence_displacement(x, nodes=[10, 20, 25])
    u = r.solve(r.load_vectors(r.x_nodes[[10, 20, 25]]))  # unit loads at the nodes
    e, xi, L, on = r.locate(x)
    from loadshare.models import hermite_load
    N = hermite_load(xi, L)  # for an unloaded element the Hermite cubic is the exact deflection
    back = np.array([[N[i] @ u[j, 2 * e[i]:2 * e[i] + 4] for j in range(3)] for i in range(3)])
    assert np.allclose(wj, back, rtol=1e-9)


def test_discrete_tends_to_winkler_for_dense_soft_supports():
    u, spacing = 5.0e7, 0.05
    r = rail(k=u * spacing, n=801, spacing=spacing)
    x = r.x_nodes[380:421]
    w = r.influence_displacement([0.0])[0, 380:421]
    ww = winkler_deflection(x, 1.0, u)
    assert np.max(np.abs(w - ww)) / ww.max() < 0.02
    # at real sleeper spacing Zimmermann's equivalence u = k/a stays within a few %
    r6 = rail(k=u * A)
    w6 = r6.influence_displacement([0.0])[0, 20]
    assert w6 == pytest.approx(winkler_deflection(0.0, 1.0, u), rel=0.05)


def test_gap_support():
    k = np.full(41, 5e7)
    lin = DiscreteRail(rail().x_nodes, CHN60N_EI, LinearSupport(k))
    g0 = DiscreteRail(lin.x_nodes, CHN60N_EI, GapSupport(k, 0.0))
    xa = np.array([[0.2, -1.63]])
    assert np.allclose(g0.static(xa, [1e5, 1e5])[1], lin.static(xa, [1e5, 1e5])[1], rtol=1e-8)
    gap = np.zeros(41)
    gap[20] = 0.05  # a 50 mm void never closes
    gv = DiscreteRail(lin.x_nodes, CHN60N_EI, GapSupport(k, gap))
    w, R = gv.static(xa, [1e5, 1e5])
    assert R[0, 20] == 0.0 and R.sum() == pytest.approx(2e5, rel=1e-9)
    k_off = k.copy()
    k_off[20] = 1e-6
    w_off, _ = DiscreteRail(lin.x_nodes, CHN60N_EI, k_off).static(xa, [1e5, 1e5])
    assert np.allclose(w, w_off, rtol=1e-6)
    # a small void closes under load and then carries a share
    gap[20] = 2e-4
    w, R = DiscreteRail(lin.x_nodes, CHN60N_EI, GapSupport(k, gap)).static(xa, [1e5, 1e5])
    assert w[0, 20] > 2e-4 and R[0, 20] == pytest.approx(5e7 * (w[0, 20] - 2e-4))


def test_discrete_superposition_linearity():
    offs = bogie_train(1)
    q1 = np.where(np.arange(offs.size) % 2 == 0, Q_WHEEL, 0.0)
    q2 = np.full(offs.size, Q_WHEEL) - q1
    m = DiscreteBeam(k_support=np.linspace(4e7, 7e7, 7))
    y = m.predict(passage(offs))
    y1 = m.predict(passage(offs, q1))
    y2 = m.predict(passage(offs, q2))
    assert np.allclose(y, y1 + y2, rtol=1e-12, atol=1e-15)
    assert np.allclose(m.predict(passage(offs, 2 * q1)), 2 * y1)
    # a +1 train over the same sleepers at the same speed sees the same peaks
    yp = m.predict(passage(offs, direction=+1))
    assert yp.max(axis=0) == pytest.approx(y.max(axis=0), rel=1e-3)


def _synthetic_campaign(k_true, n_pass, rng, noise=3e-6):
    offs = bogie_train(2)
    ps = [passage(offs, v=rng.uniform(11, 14), fs=300.0, name=f"P{i}") for i in range(n_pass)]
    truth = DiscreteBeam(k_support=k_true)
    Y = [y + rng.normal(0, noise, y.shape) for y in truth.predict_passages(ps)]
    return ps, Y


def test_discrete_recovers_per_sleeper_stiffness():
    rng = np.random.default_rng(7)
    k_true = np.array([6.0e7, 5.5e7, 6.5e7, 3.0e7, 6.0e7, 5.8e7, 6.2e7])  # Sleeper 4 50 % softer
    ps, Y = _synthetic_campaign(k_true, 3, rng)
    m = DiscreteBeam(k_support=4e7).fit(ps, Y)
    # k_ follows the channels' order of sleepers: 1 ... 7
    assert np.allclose(m.sleeper_x_, XS7)
    k_fit = m.k_
    assert np.allclose(k_fit, k_true, rtol=0.02)
    z = np.abs(k_fit - k_true) / m.k_stderr_
    assert np.all(z < 5), z
    assert np.argmin(k_fit) == 3 and m.factors_[3] == pytest.approx(3.0e7 / np.mean(k_true), rel=0.03)
    assert m.k_background_ == pytest.approx(np.mean(k_true), rel=0.02)
    assert m.rmse(ps, Y) == pytest.approx(3e-6, rel=0.05)
    assert m.score(ps, Y) > 0.999
    reac = m.reactions_passages(ps[:1])[0]
    assert reac.shape == (ps[0].n_samples, 7) and reac.max() < Q_WHEEL


def test_discrete_common_stiffness_and_series_springs():
    rng = np.random.default_rng(9)
    ps, Y = _synthetic_campaign(np.full(7, 5e7), 2, rng)
    m = DiscreteBeam(k_support=2e7, stiffness="common").fit(ps[:1], Y[:1])
    assert np.allclose(m.k_, 5e7, rtol=0.01)
    assert m.k_stderr_[0] > 0
    kp = 2.0e8
    kb = 1.0 / (1.0 / 5e7 - 1.0 / kp)
    assert series_stiffness(kp, kb) == pytest.approx(5e7)
    m2 = DiscreteBeam(k_pad=kp, stiffness="common").fit(ps[:1], Y[:1])
    assert np.allclose(m2.k_ballast_, kb, rtol=0.02)
    y_given = DiscreteBeam(k_pad=kp, k_ballast=kb).predict(ps[:1])
    assert np.allclose(y_given, DiscreteBeam(k_support=5e7).predict(ps[:1]))


def test_discrete_prediction_is_fast():
    offs = bogie_train(20)  # DF4 + 20 C70E: 86 axles
    ps = [passage(offs, fs=2000.0, name=str(i)) for i in range(10)]
    m = DiscreteBeam(k_support=5e7)
    m.predict(ps[:1])  # compile the kernel once
    t0 = time.perf_counter()
    y = m.predict_passages(ps)
    dt = time.perf_counter() - t0
    assert sum(v.size for v in y) > 10 * 40000 * 21
    assert dt < 1.5  # about 0.15 s measured on an idle core; generous for a shared machine


def test_discrete_bad_input():
    offs = bogie_train(1)
    p = passage(offs)
    with pytest.raises(ValueError, match="k_support"):
        DiscreteBeam(k_support=-5e7).predict(p)
    with pytest.raises(InputError, match="support stiffness"):
        DiscreteRail([0.0, 0.6, 1.2], CHN60N_EI, [5e7, -1.0, 5e7])
    with pytest.raises(ValueError, match="shape"):
        DiscreteBeam().fit(p, np.zeros((p.n_samples, 5)))
    with pytest.raises(ValueError, match="2 measured arrays for 1 passages"):
        DiscreteBeam().fit([p], [np.zeros((p.n_samples, 21))] * 2)
    with pytest.raises(ValueError, match="stiffnesses for 7"):
        DiscreteBeam(k_support=[5e7, 5e7]).predict(p)
    with pytest.raises(ValueError, match="axle offsets but"):
        TrainPassage(time_s=[0.0, 1.0], x_front0_m=0.0, speed_mps=10.0, direction=1,
                     axle_offsets_m=[0.0, 1.8], axle_loads_N=[1e5], x_m=[0.0])
    with pytest.raises(ValueError, match="direction"):
        TrainPassage(time_s=[0.0, 1.0], x_front0_m=0.0, speed_mps=10.0, direction=0,
                     axle_offsets_m=[0.0], axle_loads_N=[1e5], x_m=[0.0])
    with pytest.raises(ValueError, match="strictly increasing"):
        TrainPassage(time_s=[0.0, 0.0], x_front0_m=0.0, speed_mps=10.0, direction=1,
                     axle_offsets_m=[0.0], axle_loads_N=[1e5], x_m=[0.0])
    with pytest.raises(ValueError, match="other channel positions"):
        DiscreteBeam().fit([p, passage(offs, x_m=XS7)], [np.zeros((p.n_samples, 21)), np.zeros((p.n_samples, 7))])
    with pytest.raises(ValueError, match="track modulus"):
        WinklerBeam(u=-1.0).predict(X5)


class _VoidedSleeper(DiscreteBeam):
    """A subclass placing a 0.5 mm void under Sleeper 4: the extension point of the residual loop."""

    def make_support(self, k_nodes, node_x):
        gap = np.where(np.abs(node_x - XS7[3]) < 1e-6, 0.5e-3, 0.0)
        return GapSupport(k_nodes, gap)


def test_discrete_nonlinear_support_extension_fits():
    offs = bogie_train(0)
    p = passage(offs, fs=80.0, x_m=XS7)
    y = _VoidedSleeper(k_support=5e7).predict(p)
    lin = DiscreteBeam(k_support=5e7).predict(p)
    # the voided sleeper deflects more, its neighbours too, far sleepers hardly
    assert y[:, 3].max() > 1.15 * lin[:, 3].max() and y[:, 0].max() == pytest.approx(lin[:, 0].max(), rel=0.01)
    yn = y + np.random.default_rng(1).normal(0, 2e-6, y.shape)
    m = _VoidedSleeper(k_support=3e7, stiffness="common").fit(p, yn)
    assert m.k_[0] == pytest.approx(5e7, rel=0.01)
    assert abs(m.k_[0] - 5e7) < 5 * m.k_stderr_[0]
    assert m.rmse(p, yn) == pytest.approx(2e-6, rel=0.15)
