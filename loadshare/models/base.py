"""The estimator shape shared by every track model.

``fit(X, y) -> self``, ``predict(X) -> ndarray``, ``score(X, y) -> R²`` (the
scikit-learn convention: ``1 - SS_res / SS_tot`` over every finite measured
value) and ``rmse(X, y)`` in the units of ``y`` (metres for displacements,
percent for ratios).  Constructor arguments are the settings; what ``fit``
learns ends in ``_``.
"""
from __future__ import annotations

import numpy as np

from loadshare.sharing.ratios import RatioInputError

__all__ = ["TrackEstimator", "check_positive", "NotFittedError"]


class NotFittedError(RatioInputError):
    """``predict``/``score`` called before ``fit`` (and no parameters given)."""


def check_positive(name: str, value, allow_zero: bool = False) -> np.ndarray:
    """``value`` as a float array, or a one-line error naming ``name``."""
    arr = np.asarray(value, dtype=float)
    bad = ~np.isfinite(arr) | ((arr < 0) if allow_zero else (arr <= 0))
    if np.any(bad):
        rule = ">= 0" if allow_zero else "> 0"
        raise RatioInputError(f"{name} must be finite and {rule}, got {value!r}")
    return arr


class TrackEstimator:
    """Mixin giving ``score`` and ``rmse`` from ``predict``."""

    def _targets(self, X, y) -> np.ndarray:
        """``y`` laid out as ``predict(X)`` is (subclasses with lists override)."""
        return np.asarray(y, dtype=float)

    def _check_fitted(self, attr: str):
        if not hasattr(self, attr):
            raise NotFittedError(f"{type(self).__name__} is not fitted: call fit(X, y) first")

    def _residuals(self, X, y) -> tuple[np.ndarray, np.ndarray]:
        pred = np.asarray(self.predict(X), dtype=float)
        meas = self._targets(X, y)
        if meas.shape != pred.shape:
            raise RatioInputError(f"measured values have shape {meas.shape}, the model predicts {pred.shape}")
        ok = np.isfinite(meas)
        return meas[ok], pred[ok]

    def score(self, X, y) -> float:
        """Coefficient of determination R² of ``predict(X)`` against ``y``."""
        meas, pred = self._residuals(X, y)
        ss_res = float(np.sum((meas - pred) ** 2))
        ss_tot = float(np.sum((meas - meas.mean()) ** 2))
        return 1.0 - ss_res / ss_tot if ss_tot > 0 else (1.0 if ss_res == 0 else 0.0)

    def rmse(self, X, y) -> float:
        """Root-mean-square residual, in the units of ``y``."""
        meas, pred = self._residuals(X, y)
        return float(np.sqrt(np.mean((meas - pred) ** 2)))
