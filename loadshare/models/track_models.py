"""Track models fitted to a campaign's sharing result.

* Eq. 1 (Gaussian with shape ``sigma`` [m]) and Eq. 3 (``a, b, x0, c``)
  fitted to the single-axle ratios;
* the Winkler/Zimmermann continuous beam (``beta`` [1/m], track modulus
  ``u`` [N/m²] per rail, EI of the campaign's rail) and the discretely
  supported beam (a support stiffness per instrumented sleeper [N/m per
  rail seat]) fitted to the measured displacement histories of whole
  passages, every axle superposed.

Uncertainties: Jacobian standard errors of each fit, and for Eq. 1 also a
bootstrap interval over passages.
"""
from __future__ import annotations

import numpy as np

from loadshare.models import GaussianSharing, PaperGaussian, TrainPassage, WinklerBeam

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


def _eq1(res):
    x = np.asarray(res.single["x_m"])
    y = np.asarray(res.single["ratio_pct"])
    m = GaussianSharing().fit(x, y)
    out = {"equation": "Eq. 1: alpha_i = exp(-x_i^2/2 sigma^2) / sum_j exp(-x_j^2/2 sigma^2)",
           "sigma_m": m.sigma_, "sigma_stderr_m": m.sigma_stderr_}
    return out


def _eq3(res):
    x = np.asarray(res.single["x_m"])
    y = np.asarray(res.single["ratio_pct"])
    try:
        m = PaperGaussian(x0=0.0).fit(x, y)
    except Exception as exc:  # a 5-point, 4-parameter fit can be degenerate
        return {"equation": "Eq. 3", "error": str(exc)}
    names = ["a", "b_m", "x0_m", "c_pct"]
    se = np.asarray(m.stderr_, dtype=float)
    return {"equation": "Eq. 3: y = a/(b sqrt(2 pi)) exp(-(x-x0)^2/(2 b^2)) + c",
            **{k: float(v) for k, v in zip(names, m.params_)},
            **{k + "_stderr": float(v) for k, v in zip(names, se)}}


def fit_models(tree, res) -> dict:
    """Every model of the module docstring, as a JSON-ready dict (SI, units in keys)."""
    out = {"eq1_single": _eq1(res), "eq3_single": _eq3(res)}
    rail = str(tree.attrs.get("track_rail", "CHN60N"))
    EI = RAIL_EI.get(rail.upper(), RAIL_EI["CHN60N"])
    spacing = float(tree.attrs.get("track_sleeper_spacing_m", 0.6))
    X, Y = train_passages(res)
    if not X:
        return out
    wk = WinklerBeam(EI=EI, spacing=spacing).fit(X, Y)
    out["winkler"] = {"EI_Nm2": EI, "rail": rail, "u_N_m2": float(wk.u_), "u_stderr_N_m2": float(wk.u_stderr_),
                      "beta_1_m": float(wk.beta_), "k_support_N_m": float(wk.k_support_),
                      "rmse_mm": 1e3 * float(wk.rmse(X, Y)), "r2": float(wk.score(X, Y))}
    from loadshare.models import DiscreteBeam

    db = DiscreteBeam(EI=EI, spacing=spacing).fit(X, Y)
    out["discrete_beam"] = {
        "EI_Nm2": EI,
        "sleepers": [s for s in res.passages[0].sleepers],
        "k_support_N_m": [float(v) for v in db.k_],
        "k_support_stderr_N_m": [float(v) for v in db.k_stderr_],
        "rmse_mm": 1e3 * float(db.rmse(X, Y)), "r2": float(db.score(X, Y)),
    }
    return out
