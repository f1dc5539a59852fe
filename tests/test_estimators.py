"""Every track model is an estimator: parameters read back, cloned, shown,
and one error for a model asked before it is fitted."""
import numpy as np
import pytest

from loadshare.models import (DiscreteBeam, GaussianSharing, NotFittedError, PaperGaussian, WinklerBeam,
                              WinklerSharing, clone)

ESTIMATORS = [GaussianSharing(sigma=0.7), PaperGaussian(x0=0.0), WinklerSharing(u=6e7, total=200.0),
              WinklerBeam(fit_load=True), DiscreteBeam(k_support=[4e7, 5e7], stiffness="common")]
X5 = np.array([-2, -1, 0, 1, 2]) * 0.6


@pytest.mark.parametrize("est", ESTIMATORS, ids=lambda e: type(e).__name__)
def test_params_clone_and_repr(est):
    params = est.get_params()
    twin = clone(est)
    assert type(twin) is type(est) and twin is not est
    assert repr(twin) == repr(est)
    for k, v in params.items():
        assert np.array_equal(np.asarray(twin.get_params()[k], dtype=object), np.asarray(v, dtype=object))
    # the clone owns its parameters
    if isinstance(params.get("k_support"), list):
        twin.get_params()["k_support"][0] = 1.0
        assert est.k_support[0] == 4e7
    assert repr(est).startswith(type(est).__name__ + "(")


def test_repr_shows_what_differs_from_the_defaults():
    assert repr(GaussianSharing()) == "GaussianSharing()"
    assert repr(GaussianSharing(sigma=0.7)) == "GaussianSharing(sigma=0.7)"


def test_set_params_and_clone_is_unfitted():
    y = 100 * np.exp(-X5 ** 2 / (2 * 0.6 ** 2)) / np.exp(-X5 ** 2 / (2 * 0.6 ** 2)).sum()
    m = GaussianSharing(sigma=0.3).fit(X5, y)
    assert m.sigma_ == pytest.approx(0.6, rel=1e-6)
    c = clone(m)
    assert not hasattr(c, "sigma_") and c.sigma == 0.3
    assert c.set_params(sigma=0.5) is c and c.sigma == 0.5
    with pytest.raises(ValueError, match="no parameter 'sgima'"):
        c.set_params(sgima=1.0)


def test_one_not_fitted_error():
    with pytest.raises(NotFittedError, match="PaperGaussian is not fitted"):
        PaperGaussian().predict(X5)
    with pytest.raises(NotFittedError):
        DiscreteBeam().influence_lines([0.0])
    # sklearn's convention: both a ValueError and an AttributeError
    assert issubclass(NotFittedError, ValueError) and issubclass(NotFittedError, AttributeError)


def test_winkler_jobs_are_split():
    with pytest.raises(ValueError, match="use WinklerSharing"):
        WinklerBeam().predict(X5)
    r = WinklerSharing(total=100.0).predict(X5)
    assert r.sum() == pytest.approx(100.0)
