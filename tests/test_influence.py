"""The influence-line deconvolution recovers a known line from overlapping axles."""
import numpy as np
import pytest

from loadshare.sharing.influence import PassageSamples, fit_influence, hat_weights, lowpass_zero_phase


def zimmermann(x, beta=1.2):
    bx = beta * np.abs(x)
    return np.exp(-bx) * (np.cos(bx) + np.sin(bx))


def make_passage(name, offsets, loads, sensors_x, v, rng, noise=0.0, g=zimmermann):
    t = np.arange(0, (offsets[-1] + 20) / v, 1 / 250.0)
    xi_l, y_l = [], []
    t_first = 8.0 / v
    for xs in sensors_x:
        tjk = t_first + (xs + offsets) / v
        xi = v * (t[:, None] - tjk[None, :])
        y = (g(xi) * loads[None, :]).sum(axis=1) * 1e-8 + noise * rng.standard_normal(t.size)
        xi_l.append(xi)
        y_l.append(y)
    first = np.zeros(offsets.size, bool)
    first[:4] = True
    return PassageSamples(name, xi_l, y_l, loads.copy(), first, np.full(offsets.size, loads[0]))


def test_recovers_line_from_close_axles():
    rng = np.random.default_rng(1)
    offsets = np.array([0.0, 1.83, 9.21, 11.04, 13.98, 15.81, 23.19, 25.02])
    loads = np.full(offsets.size, 2.256e5)
    ps = [make_passage(f"P{i}", offsets, loads, -0.6 * np.arange(7), 12.5, rng, noise=2e-6) for i in range(5)]
    line = fit_influence(ps, fit_loads=False)
    x = np.array([-1.2, -0.6, 0, 0.6, 1.2])
    est = line(x)
    true = zimmermann(x) * 1e-8
    assert np.max(np.abs(est - true)) < 0.01 * true.max()


def test_fitted_loads_separate_empty_wagons():
    rng = np.random.default_rng(2)
    offsets = np.array([0.0, 1.8, 3.6, 11.9, 13.7, 15.5, 20.0, 21.83, 29.21, 31.04])
    true_loads = np.array([2.256e5] * 6 + [0.58e5] * 4)
    p = make_passage("P", offsets, true_loads, -0.6 * np.arange(7), 12.0, rng, noise=1e-6)
    p.loads_N[:] = 2.256e5  # nominal: all loaded
    p.nominal_N[:] = 2.256e5
    p.first_vehicle[:] = np.arange(10) < 6
    line = fit_influence([p, make_passage("Q", offsets, true_loads, -0.6 * np.arange(7), 12.0, rng, 1e-6)],
                         n_iter=4)
    assert line.loads_N[0][-1] == pytest.approx(0.58e5, rel=0.03)
    assert line.loads_N[0][0] == pytest.approx(2.256e5, rel=0.03)


def test_hat_weights_outside_grid():
    nodes = np.linspace(-1, 1, 5)
    i0, w0, w1 = hat_weights(np.array([-2.0, 0.25, 3.0]), nodes)
    assert i0[0] == -1 and i0[2] == -1
    assert w0[1] + w1[1] == pytest.approx(1.0)


def test_zero_phase_lowpass_keeps_peak_time():
    fs = 1000.0
    t = np.arange(0, 2, 1 / fs)
    y = np.exp(-0.5 * ((t - 1.0) / 0.05) ** 2)
    f = lowpass_zero_phase(y + 0.01 * np.sin(2 * np.pi * 200 * t), fs, 40.0)
    assert abs(t[np.argmax(f)] - 1.0) < 1.5 / fs
