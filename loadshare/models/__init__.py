"""Track models as estimators: ``fit(X, y) / predict(X) / score(X, y)``.

* :class:`GaussianSharing` — Eq. (1), normalised Gaussian sharing ratios (σ).
* :class:`PaperGaussian` — Eq. (3), the paper's four-parameter Gaussian fit.
* :class:`WinklerSharing` — sharing ratios of a rail on a Winkler foundation (Zimmermann).
* :class:`WinklerBeam` — displacement histories of that rail under whole passages.
* :class:`DiscreteBeam` — rail on discrete sleeper springs, fitted to passages.

Passage-level models take ``X`` as a list of :class:`TrainPassage`.
"""
from loadshare.models.base import NotFittedError, TrackEstimator, clone
from loadshare.models.discrete import DiscreteBeam, DiscreteRail, hermite_load, passage_load_matrix, superpose
from loadshare.models.gaussian import GaussianSharing, PaperGaussian, gaussian_sharing, paper_gaussian
from loadshare.models.passage import TrainPassage, as_passages, stack_measurements
from loadshare.models.support import GapSupport, LinearSupport, series_stiffness
from loadshare.models.winkler import (CHN60N_EI, WinklerBeam, WinklerSharing, winkler_beta, winkler_deflection,
                                      winkler_modulus, winkler_reactions)

__all__ = [
    "TrackEstimator", "NotFittedError", "clone", "TrainPassage", "as_passages", "stack_measurements",
    "GaussianSharing", "PaperGaussian", "gaussian_sharing", "paper_gaussian",
    "CHN60N_EI", "WinklerBeam", "WinklerSharing", "winkler_beta", "winkler_modulus", "winkler_deflection", "winkler_reactions",
    "DiscreteRail", "DiscreteBeam", "hermite_load", "passage_load_matrix", "superpose",
    "LinearSupport", "GapSupport", "series_stiffness",
]
