"""Track models fitted to a campaign's sharing result.

* Eq. 1 (Gaussian with shape ``sigma`` [m]) and Eq. 3 (``a, b, x0, c``)
  fitted to the single-axle ratios;
* the Winkler/Zimmermann continuous beam (``beta`` [1/m], track modulus
  ``u`` [N/m²] per rail, EI of the campaign's rail) and the discretely
  supported beam (a support stiffness per instrumented sleeper [N/m per
  rail seat]) fitted to the measured displacement histories of whole
  passages, every axle superposed.

Uncertainties: Jacobian standard errors of each fit.

:func:`fit_models` fits a list of estimators (default
:func:`default_estimators`); each estimator says what it is fitted to by
its ``fits_on`` (``"ratios"``: the single-axle ratios at their positions;
``"passages"``: the displacement histories).  A parameter set to
:data:`FROM_CAMPAIGN` (``EI``, ``spacing``) takes the campaign's value.
"""
from __future__ import annotations

import re

import numpy as np

from loadshare.errors import InputError
from loadshare.models.base import clone
from loadshare.models.discrete import DiscreteBeam
from loadshare.models.gaussian import GaussianSharing, PaperGaussian
from loadshare.models.passage import TrainPassage
from loadshare.models.winkler import WinklerBeam

#: a parameter value meaning "the campaign's": its rail's EI, its sleeper spacing
FROM_CAMPAIGN = "campaign"

#: rail bending stiffness of one rail [N m²] by rail name (E = 2.06e11 Pa)
RAIL_EI = {"CHN60N": 2.06e11 * 3217e-8, "CHN60": 2.06e11 * 3217e-8, "UIC60": 2.1e11 * 3055e-8,
           "60E1": 2.1e11 * 3038e-8}


def train_passages(res, decimate_to_hz: float = 100.0):
    """The passages of a sharing result as model inputs: (list of TrainPassage, list of y [m]).

    Each passage is put on the clock of its first sleeper; the wheel load
    on one rail is half the axle load found from the data.
    """
    X, Y = [], []
    for d, loads in zip(res.data, res.influence.loads_N):
        p = d.passage
        t0 = d.t[0]
        if t0.size < 10:
            continue
        fs = 1.0 / float(np.median(np.diff(t0)))
        step = max(1, int(round(fs / decimate_to_hz)))
        t = t0[::step]
        cols = [np.interp(t, tk, wk, left=np.nan, right=np.nan) if tk.size else np.full(t.size, np.nan)
                for tk, wk in zip(d.t, d.w)]
        y = np.column_stack(cols)
        keep = np.isfinite(y).all(axis=1)
        if keep.sum() < 10:
            continue
        X.append(TrainPassage(time_s=t[keep], x_front0_m=float(p.sleeper_x_m[0]), speed_mps=p.speed_mps,
                              direction=p.direction, axle_offsets_m=p.layout.relative_to_first_axle(),
                              axle_loads_N=np.clip(np.asarray(loads, float), 0, None) / 2.0,
                              x_m=p.sleeper_x_m, t_ref_s=float(p.axle_time_s[0, 0]), name=p.passage))
        Y.append(y[keep])
    return X, Y


def default_estimators() -> list:
    """Eq. 1, Eq. 3 (centred), the Winkler beam and the discretely supported beam."""
    return [GaussianSharing(), PaperGaussian(x0=0.0),
            WinklerBeam(EI=FROM_CAMPAIGN, spacing=FROM_CAMPAIGN),
            DiscreteBeam(EI=FROM_CAMPAIGN, spacing=FROM_CAMPAIGN)]


def _eq1(m, X, Y, ctx):
    return {"equation": "Eq. 1: alpha_i = exp(-x_i^2/2 sigma^2) / sum_j exp(-x_j^2/2 sigma^2)",
            "sigma_m": m.sigma_, "sigma_stderr_m": m.sigma_stderr_}


def _eq3(m, X, Y, ctx):
    names = ["a", "b_m", "x0_m", "c_pct"]
    se = np.asarray(m.stderr_, dtype=float)
    return {"equation": "Eq. 3: y = a/(b sqrt(2 pi)) exp(-(x-x0)^2/(2 b^2)) + c",
            **{k: float(v) for k, v in zip(names, m.params_)},
            **{k + "_stderr": float(v) for k, v in zip(names, se)}}


def _winkler(wk, X, Y, ctx):
    return {"EI_Nm2": wk.EI, "rail": ctx["rail"], "u_N_m2": float(wk.u_), "u_stderr_N_m2": float(wk.u_stderr_),
            "beta_1_m": float(wk.beta_), "k_support_N_m": float(wk.k_support_),
            "rmse_mm": 1e3 * float(wk.rmse(X, Y)), "r2": float(wk.score(X, Y))}


def _discrete(db, X, Y, ctx):
    return {"EI_Nm2": db.EI, "sleepers": list(ctx["sleepers"]),
            "k_support_N_m": [float(v) for v in db.k_],
            "k_support_stderr_N_m": [float(v) for v in db.k_stderr_],
            "rmse_mm": 1e3 * float(db.rmse(X, Y)), "r2": float(db.score(X, Y))}


def _generic(m, X, Y, ctx):
    """Any other estimator: its parameters, what it learned (scalars and short arrays), its fit."""
    out = {"model": repr(m)}
    for k, v in vars(m).items():
        if k.endswith("_") and not k.startswith("_"):
            a = np.asarray(v) if isinstance(v, (int, float, np.ndarray, list, tuple)) else None
            if a is not None and a.dtype.kind in "fiu" and a.size <= 64:
                out[k.rstrip("_")] = a.tolist() if a.ndim else float(a)
    scale, unit = (1e3, "mm") if getattr(m, "fits_on", "ratios") == "passages" else (1.0, "pct")
    out[f"rmse_{unit}"] = scale * float(m.rmse(X, Y))
    out["r2"] = float(m.score(X, Y))
    return out


#: JSON key and block of the estimators the package reports (others: snake-cased class name, :func:`_generic`)
SUMMARIES = {GaussianSharing: ("eq1_single", _eq1), PaperGaussian: ("eq3_single", _eq3),
             WinklerBeam: ("winkler", _winkler), DiscreteBeam: ("discrete_beam", _discrete)}


def _summary(est):
    if type(est) in SUMMARIES:
        return SUMMARIES[type(est)]
    return re.sub(r"(?<!^)(?=[A-Z])", "_", type(est).__name__).lower(), _generic


def fit_models(tree, res, estimators=None) -> dict:
    """The estimators fitted to the sharing result, as a JSON-ready dict (SI, units in keys).

    ``estimators``: a list (keys from :data:`SUMMARIES`, else the class
    name) or a dict ``{key: estimator}``; ``None`` for
    :func:`default_estimators`.  Each is cloned before it is fitted, so
    the ones given stay unfitted.  Passage estimators are left out when no
    passage has enough samples; a ratio fit that fails (a 5-point,
    4-parameter fit can be degenerate) gives ``{"equation"/"model", "error"}``.
    """
    if estimators is None:
        estimators = default_estimators()
    items = list(estimators.items()) if isinstance(estimators, dict) else [(None, e) for e in estimators]
    rail = str(tree.attrs.get("track_rail", "CHN60N"))
    ctx = {"rail": rail, "EI": RAIL_EI.get(rail.upper(), RAIL_EI["CHN60N"]),
           "spacing": float(tree.attrs.get("track_sleeper_spacing_m", 0.6)),
           "sleepers": [s for s in res.passages[0].sleepers]}
    ratios = (np.asarray(res.single["x_m"]), np.asarray(res.single["ratio_pct"]))
    passages = None
    out = {}
    for key, est in items:
        if not (hasattr(est, "fit") and hasattr(est, "get_params")):
            raise InputError(f"{est!r} is not an estimator (it needs fit and get_params)", key="estimators")
        default_key, block = _summary(est)
        key = key or default_key
        m = clone(est)
        m.set_params(**{k: ctx[k] for k, v in m.get_params().items() if k in ("EI", "spacing") and
                        isinstance(v, str) and v == FROM_CAMPAIGN})
        if getattr(m, "fits_on", "ratios") == "passages":
            if passages is None:
                passages = train_passages(res)
            X, Y = passages
            if not X:
                continue
            out[key] = block(m.fit(X, Y), X, Y, ctx)
            continue
        X, Y = ratios
        try:
            m.fit(X, Y)
        except Exception as exc:  # a 5-point, 4-parameter fit can be degenerate
            if isinstance(m, PaperGaussian):
                out[key] = {"equation": "Eq. 3", "error": str(exc)}
                continue
            raise
        out[key] = block(m, X, Y, ctx)
    return out
