"""The estimator shape shared by every track model.

``fit(X, y) -> self``, ``predict(X) -> ndarray``, ``score(X, y) -> R²`` (the
scikit-learn convention: ``1 - SS_res / SS_tot`` over every finite measured
value) and ``rmse(X, y)`` in the units of ``y`` (metres for displacements,
percent for ratios).  Constructor arguments are the settings, stored under
their own names (so :meth:`TrackEstimator.get_params` and :func:`clone`
can read them back); what ``fit`` learns ends in ``_``.
"""
from __future__ import annotations

import copy
import inspect
from typing import Any, TypeVar

import numpy as np

from loadshare.sharing.ratios import RatioInputError

__all__ = ["TrackEstimator", "check_positive", "NotFittedError", "clone"]

E = TypeVar("E", bound="TrackEstimator")


class NotFittedError(RatioInputError, AttributeError):
    """A fitted quantity asked of an estimator before ``fit`` (and no
    parameters given to stand for it).  A ``ValueError`` and an
    ``AttributeError``, as in scikit-learn, and an ``InputError`` for the
    command line."""


def check_positive(name: str, value, allow_zero: bool = False) -> np.ndarray:
    """``value`` as a float array, or a one-line error naming ``name``."""
    arr = np.asarray(value, dtype=float)
    bad = ~np.isfinite(arr) | ((arr < 0) if allow_zero else (arr <= 0))
    if np.any(bad):
        rule = ">= 0" if allow_zero else "> 0"
        raise RatioInputError(f"{name} must be finite and {rule}, got {value!r}")
    return arr


def _same(a, b) -> bool:
    try:
        return bool(np.array_equal(np.asarray(a, dtype=object), np.asarray(b, dtype=object))) \
            if isinstance(a, (list, tuple, np.ndarray)) or isinstance(b, (list, tuple, np.ndarray)) else a == b
    except Exception:  # parameters that do not compare (objects) count as set
        return a is b


class TrackEstimator:
    """Mixin giving ``get_params``/``set_params``, ``__repr__``, ``score`` and
    ``rmse`` from the constructor and ``predict``."""

    @classmethod
    def _param_names(cls) -> list[str]:
        sig = inspect.signature(cls.__init__)
        return [n for n, p in sig.parameters.items()
                if n != "self" and p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)]

    def get_params(self) -> dict[str, Any]:
        """The constructor arguments as they are set now."""
        return {n: getattr(self, n) for n in self._param_names()}

    def set_params(self: E, **params: Any) -> E:
        """Change constructor arguments (not what ``fit`` learned); returns ``self``."""
        known = self._param_names()
        for k, v in params.items():
            if k not in known:
                raise RatioInputError(f"{type(self).__name__} has no parameter {k!r} (it has {', '.join(known)})")
            setattr(self, k, v)
        return self

    def __repr__(self) -> str:
        sig = inspect.signature(type(self).__init__)
        args = [f"{n}={v!r}" for n, v in self.get_params().items()
                if sig.parameters[n].default is inspect.Parameter.empty or not _same(v, sig.parameters[n].default)]
        return f"{type(self).__name__}({', '.join(args)})"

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


def clone(estimator: E) -> E:
    """A new, unfitted estimator with the same parameters (deep-copied)."""
    if not hasattr(estimator, "get_params"):
        raise RatioInputError(f"cannot clone {estimator!r}: it has no get_params()")
    return type(estimator)(**copy.deepcopy(estimator.get_params()))
