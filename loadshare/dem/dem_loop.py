"""The loop on the DEM: trace the residual against the measurement to what the bed lacks.

As the track loop does, each candidate is a physical element the DEM model
may lack, with parameters found from the data by a stated rule, accepted
when it lowers the error.  The error of a run is

    E = |e_u| + mean_w |d_w|                    (%, see :mod:`.validation`)

(peak sleeper displacement error plus the mean per-wheel acceleration peak
difference; both targets are 10 %).  A candidate is accepted when it
lowers ``E`` by more than ``min_gain`` points.  Candidates, in the order
they are tried:

``traffic_compaction``
    The bed has carried traffic before the campaign: the measured load
    history is passed ``cycles`` times (:func:`loading.traffic_preload`,
    each pass followed by a rest that settles the bed), then the measured
    passage is run on that bed.  A deposited bed's first loads rearrange
    stones for good; a track bed that has carried years of traffic answers
    the passage nearly elastically.
``subgrade_compliance``
    The measured displacement includes the subgrade's.  From the first
    wheel only (the calibration window; the others validate):
    ``k_s = dR_b / (A_b (u_test - u_DEM))`` at the peak, with ``dR_b`` the
    DEM's base force change there (N/m^3), and with it the ground's
    damping ``c_s`` from the grid of ``subgrade_damping`` (0 included): a
    ground that yields also radiates and damps, and the bed riding on an
    undamped spring would ring at its own frequency.
``subgrade_damping``
    A dashpot ``c_s`` beside the subgrade spring, the value of a log grid
    over 1e3-1e6 N s/m^3 with the lowest first-wheel error.
``bed_compaction``
    A denser bed (deposited without friction, the tamped state): stiffer
    skeleton, a rebuilt bed and a rerun.
``sand_content``
    Sand in the voids (Section 4.1 filling): a rebuilt bed and a rerun.

Never a factor on the output: every candidate changes the model and the
whole history is recomputed.
"""
from __future__ import annotations

import math

import numpy as np

from loadshare.dem.loading import with_subgrade
from loadshare.dem.validation import compare

CANDIDATES = ("traffic_compaction", "subgrade_compliance", "subgrade_damping", "bed_compaction", "sand_content")


def errors(c: dict) -> dict:
    """The figures of a :func:`compare` result the loop and the JSON use."""
    acc = [float(v) for v in c.get("acceleration_peak_diff_pct", [])]
    fin = [abs(v) for v in acc if math.isfinite(v)]
    return {"displacement_peak_error_pct": float(c.get("peak_displacement_error_pct", math.nan)),
            "acceleration_peak_error_pct": {"per_wheel": acc,
                                            "mean": float(np.mean(fin)) if fin else math.nan},
            "rmse_displacement_mm": float(c.get("displacement_rmse_mm", math.nan))}


def score(err: dict) -> float:
    return abs(err["displacement_peak_error_pct"]) + err["acceleration_peak_error_pct"]["mean"]


def _evaluate(run, measured, wheel_times, k_s, c_s):
    sim = with_subgrade(run, k_s, c_s)
    return sim, compare(measured, sim, wheel_times_s=wheel_times)


def _first_wheel(measured, wheel_times):
    """Measured history and wheel times cut to the first wheel's window."""
    wt = np.sort(np.asarray(wheel_times, float))
    end = 0.5 * (wt[0] + wt[1]) if len(wt) > 1 else float(measured["time"].values[-1])
    return measured.sel(time=slice(None, end)), wt[:1]


def fit_subgrade_stiffness(run, measured, wheel_times) -> float:
    """``k_s`` (N/m^3) that closes the first wheel's peak displacement gap."""
    m1, _ = _first_wheel(measured, wheel_times)
    t = m1["time"].values
    um = m1["sleeper_displacement_m"].values
    k = int(np.nanargmax(um))
    ud = float(np.interp(t[k], run["time"].values, run["sleeper_displacement_dem_m"].values))
    rb = float(np.interp(t[k], run["time"].values, run["base_force_N"].values))
    gap = float(um[k]) - ud
    if not (gap > 0 and rb > 0):
        return math.inf
    return rb / (float(run.attrs["base_area_m2"]) * gap)


def _first_wheel_damping(run, measured, wheel_times, k_s, zero=False) -> float:
    """The subgrade dashpot ``c_s`` (N s/m^3) of a log grid over 1e3-1e6 (and
    0 with ``zero``) with the lowest first-wheel error."""
    m1, w1 = _first_wheel(measured, wheel_times)
    grid = np.concatenate([[0.0] if zero else [], np.geomspace(1e3, 1e6, 13)])
    e1 = [score(errors(_evaluate(run, m1, w1, k_s, g)[1])) for g in grid]
    return float(grid[int(np.nanargmin(e1))])


def run_dem_loop(run, measured, wheel_times, *, rerun=None, candidates=CANDIDATES,
                 min_gain: float = 1.0, say=None) -> dict:
    """The loop over ``candidates`` on one load run (see the module doc).

    ``run``: :func:`loading.run_load` output; ``measured``: the field
    histories on the same clock; ``rerun(effect, accepted) -> (run, params)``
    builds the changed bed (keeping the bed changes among the ``accepted``
    effects' names) and reruns the load (``None``: the bed candidates are
    skipped).
    Returns ``{"before": errors, "steps": [...], "tried": [...], "final":
    errors, "k_s", "c_s", "run", "simulated", "comparison"}``.
    """
    say = say or (lambda msg: None)
    k_s, c_s = math.inf, 0.0
    sim, c = _evaluate(run, measured, wheel_times, k_s, c_s)
    best = errors(c)
    out = {"before": best, "steps": [], "tried": []}
    for name in candidates:
        params, new_run = None, run
        if name == "subgrade_compliance":
            k = fit_subgrade_stiffness(run, measured, wheel_times)
            if math.isfinite(k):
                params = {"k_s_N_m3": k, "c_s_Ns_m3": _first_wheel_damping(run, measured, wheel_times, k, zero=True)}
        elif name == "subgrade_damping" and math.isfinite(k_s):
            params = {"c_s_Ns_m3": _first_wheel_damping(run, measured, wheel_times, k_s)}
        elif name in ("traffic_compaction", "bed_compaction", "sand_content") and rerun is not None:
            new_run, params = rerun(name, [st["effect"] for st in out["steps"]])
            if math.isfinite(k_s):
                # the subgrade is the same ground: refit its spring under the new bed
                k_new = fit_subgrade_stiffness(new_run, measured, wheel_times)
                if math.isfinite(k_new):
                    params = dict(params, k_s_N_m3=k_new)
        if params is None:
            out["tried"].append({"effect": name, "accepted": False, "why": "not applicable"})
            continue
        k_try = params.get("k_s_N_m3", k_s)
        c_try = params.get("c_s_Ns_m3", c_s)
        s_try, c_new = _evaluate(new_run, measured, wheel_times, k_try, c_try)
        e_new = errors(c_new)
        gain = score(best) - score(e_new)
        accepted = bool(gain > min_gain)
        say(f"  {name}: {params} -> displacement {e_new['displacement_peak_error_pct']:+.1f} %, "
            f"acceleration mean {e_new['acceleration_peak_error_pct']['mean']:.1f} % "
            f"({'accepted' if accepted else 'rejected'})")
        out["tried"].append({"effect": name, "params": params, "accepted": accepted, **e_new})
        if accepted:
            run, k_s, c_s, best, sim, c = new_run, k_try, c_try, e_new, s_try, c_new
            out["steps"].append({"effect": name, "params": params, **e_new})
    out.update({"final": best, "k_s": k_s, "c_s": c_s, "run": run, "simulated": sim,
                "comparison": c})
    return out
