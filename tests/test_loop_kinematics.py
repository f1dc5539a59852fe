"""Axle positions of the loop from each axle's times over the instrumented
sleepers: a constant-speed passage keeps its closed form exactly, a train
that accelerates or brakes is followed as one rigid body."""
import numpy as np
import pytest

from loadshare.loop.data import TrainMotion, axle_positions

X_SLEEPERS = 0.6 * np.arange(7)
OFFSETS = np.array([0.0, 1.8, 3.6, 11.9, 13.7, 15.5, 19.0, 20.83, 28.21, 30.04])


def _times(v0, a, d, t0=5.0):
    """Exact times of each axle over each sleeper for ``X(t) = d (v0 t' + a t'^2 / 2)``,
    ``t' = t - t0``, the first axle at x = 0 at t0 and axle j ``OFFSETS[j]`` behind it."""
    out = np.empty((OFFSETS.size, X_SLEEPERS.size))
    for j, o in enumerate(OFFSETS):
        s = d * X_SLEEPERS + o  # distance the train must travel from t0
        with np.errstate(invalid="ignore"):  # NaN: a stopping train never gets there
            out[j] = t0 + (s / v0 if a == 0 else (-v0 + np.sqrt(v0**2 + 2 * a * s)) / a)
    return out


def _truth(t, v0, a, d, t0=5.0):
    tau = t - t0
    X = v0 * tau + 0.5 * a * tau**2
    return d * (X[:, None] - OFFSETS[None, :])


@pytest.mark.parametrize("d", [1, -1])
def test_constant_speed_keeps_the_closed_form(d):
    at = _times(12.0, 0.0, d)
    m = TrainMotion(at, X_SLEEPERS, d, 12.0)
    assert m.constant
    t = np.linspace(2.0, 12.0, 500)
    assert np.array_equal(m.positions(t), axle_positions(t, at[:, 0], 0.0, d, 12.0))


@pytest.mark.parametrize("v0,a,d", [(11.0, 0.4, 1), (13.0, -0.5, 1), (12.0, 0.25, -1)])
def test_accelerating_and_braking_trains_are_followed(v0, a, d):
    at = _times(v0, a, d)
    # timing noise of the axle detector: 0.3 ms
    at = at + np.random.default_rng(1).normal(0.0, 3e-4, at.shape)
    m = TrainMotion(at, X_SLEEPERS, d, float(np.mean([v0, v0 + a * 2.5])))
    assert not m.constant
    assert m.a == pytest.approx(a, abs=0.03)
    # while any axle is within 6 m of the instrumented zone
    t = np.linspace(4.0, 8.0, 400)
    xt = _truth(t, v0, a, d)
    x = m.positions(t)
    near = (xt > -6.0) & (xt < 9.6)
    assert np.max(np.abs(x - xt)[near]) < 1e-2  # 0.3 ms at 12 m/s is 4 mm
    # the constant speed of the passage would be off by decimetres
    const = axle_positions(t, at[:, 0], 0.0, d, float(np.mean(np.diff(X_SLEEPERS)) / np.mean(np.diff(at, axis=1))))
    assert np.max(np.abs(const - xt)[near]) > 0.1
    t_in, t_out = m.window(-6.0, 9.6, 1.0, 1.0)
    assert t_in < at.min() - 1.0 and t_out > at.max() + 1.0


def test_a_stopping_train_does_not_reverse():
    at = _times(6.0, -0.9, 1)
    m = TrainMotion(at, X_SLEEPERS, 1, 5.0)
    x = m.positions(np.linspace(0.0, 60.0, 2000))
    assert np.all(np.diff(x[:, 0]) >= 0)


def test_a_passage_timing_shift_and_stretch_are_profiled():
    """The residual is taken after each passage's timing nuisance: a record
    that runs 1.5 ms late and 0.04 % slow against the axle times (the
    finder's speed off by that much) gives back both, and leaves a residual
    twenty times smaller than the one it started from; a shift alone cannot."""
    from types import SimpleNamespace

    from loadshare.loop.model import LoopModel

    t = np.arange(0.0, 20.0, 0.01)
    # ten axles' influence lines at two transducers
    centres = np.linspace(2.0, 18.0, 10)

    def m(tt):
        g = np.exp(-0.5 * ((tt[:, None] - centres[None, :]) / 0.08) ** 2).sum(1)
        return 1e-3 * np.column_stack([g, 0.6 * g])

    tau, kappa = 1.5e-3, 4e-4
    y = m(t - tau - kappa * (t - t.mean()))
    r = y - m(t)
    p = SimpleNamespace(t=t)
    got_tau, got_kappa, dm = LoopModel.timing_fit(p, m(t), r)
    assert got_tau == pytest.approx(tau, rel=0.03)
    assert got_kappa == pytest.approx(kappa, rel=0.03)
    left = r + (got_tau + got_kappa * (t - t.mean()))[:, None] * dm
    # one linearised step: what is left is second order in the 5 ms at the ends
    assert np.sqrt(np.mean(left**2)) < 0.05 * np.sqrt(np.mean(r**2))
    # a shift alone leaves the stretch
    only, _ = LoopModel.timing_shift(p, m(t), r)
    shifted = r + only * dm
    assert np.sqrt(np.mean(shifted**2)) > 0.5 * np.sqrt(np.mean(r**2))
