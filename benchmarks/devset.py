"""The whole pipeline on the development set, scored against its truth: one table.

For every campaign ``dvNN/`` of the development set (default
``../shared/devset`` relative to the repository root; any folder in the same
layout may be given: campaign folders beside ``truth/<name>.json``) this runs
what a user runs::

    python -m loadshare.commands.cli ingest dvNN -o dvNN.nc     # passages found at ingest
    python -m loadshare.commands.cli share dvNN.nc --json share.json
    python -m loadshare.commands.cli loop dvNN.nc --json loop.json

and scores the results against ``truth/dvNN.json``.  Usage::

    python benchmarks/devset.py [DEVSET] [--only dv01,dv03] [--json OUT.json]
                                [--keep DIR] [--no-loop] [--crew | --no-crew]

``--crew`` (the default) ingests each campaign as it is, with its crew's
``passages.csv`` where it has one; ``--no-crew`` copies the campaign to a
scratch folder without ``passages.csv``, so the passages must come from the
data alone.  Scratch outputs go to a temporary folder, or to ``--keep DIR``
(``DIR/dvNN/``: the campaign file, both JSON results and each command's
output).  Progress goes to stderr, the table to stdout.

Scoring rules (the functions below are pure and take plain dicts)
-----------------------------------------------------------------

Passages (:func:`score_passages`).  A found passage is the window
``[t_start_s, t_end_s]`` of the campaign's ``/passages`` group with its
``consist``, ``direction``, ``speed_mps`` and ``axle_time_s`` above Sleeper 1.
Found and true passages are paired one to one by the overlap of their
windows, largest overlap first; a pair needs a positive overlap.  A paired
passage is *right* when

* its consist is the true one (compared vehicle by vehicle, so
  ``DF4*2+C70E*6`` and ``DF4+DF4+C70E*6`` are the same train),
* its direction is the true one (+1 toward increasing ``x_m``),
* its speed is within 1 % of the true speed, and
* every axle ``j`` (in train order, first axle first) is above Sleeper 1
  within 5 ms of the truth's ``axle_times_sleeper1_s[j]``.

Clock: the truth's times are on the true clock, the logs' on the logged
clock (``logged = true + offset_s``).  Found axle times are read on the
clock of the file that holds Sleeper 1's displacement, so each true
passage's window and axle times are shifted by that file's ``offset_s``
when the truth has a ``clock_offset`` effect for it (the file whose logged
time span covers the passage; the mean offset if Sleeper 1's channels sit
in several such files); with no such effect the shift is zero.
``missed`` counts true passages with no partner, ``extra`` found passages
with none.  The worst axle-time error is taken over the paired passages
whose consist is right (with a wrong consist the axles do not correspond);
the per-passage errors over the axles the two have in common are in the
JSON.

Ratios (:func:`score_ratios`, :func:`score_loop_ratios`).  Sleepers are
matched by label, never by position: ``share.json`` ``single`` against the
truth's ``shares_loaded_axle_225_6kN.single`` (five sleepers), ``dual``
against its ``bogie`` (eight); the error is ``max |found - true|`` in
percentage points over the truth's labels; a truth label the result lacks
makes the error undefined (shown as ``n/a``, listed in the JSON).  Labels
are compared as text after mapping the typographic primes to ``'``.  The
loop's corrected ratios are ``loop.json`` ``sharing.single_axle.by_sleeper
[k].corrected_pct`` over ``sharing.single_axle.labels``, written relative to
the loaded sleeper ``k`` (``1`` the loaded one, ``2`` the next label, ``2'``
the one before); for ``k = 1`` they are scored against the same truth
``single``, and for every ``k`` against ``shares_loaded_axle_by_sleeper[k]``
after turning the relative labels into physical ones (``n -> k+n-1``,
``n' -> k-n+1``; physical numbers below 1 are written ``2'``, ``3'``, ...).

Loop verdict (:func:`score_loop`).  Each true effect is named as loadshare
names it (:data:`EFFECT_NAMES`) and is *found* when an accepted effect of
that name sits at its place:

* ``voided_sleeper`` (and any effect whose truth names a sleeper): the
  accepted ``where.sleeper`` is that sleeper's label;
* ``channel_gain``, ``transducer_drift``: ``where.channel`` is the truth's
  channel;
* ``time_offset``: the loop's offsets are relative to the other clocks, so
  among the displacement log files concurrent with the truth's file the
  accepted offset must shift exactly the files that carry the truth's
  offset, with its sign, or exactly the other ones, with the opposite
  sign (with two clocks the two statements are the same); ``where.file``
  shifts that file, ``where.stream`` every file of the stream; without
  the campaign's file layout only ``where.file`` equal to the truth's file
  counts;
* ``support_stiffness`` from ``stiffness_wave`` or ``stiffness_gradient``
  (along the track): accepted along the track (``where`` empty) or at a
  sleeper the effect changes, i.e. an instrumented sleeper whose true
  ballast stiffness (truth ``model.kb_N_m_per_half``) differs by at least
  10 % from the median over the instrumented sleepers, or as a profile
  (``where.profile``) whose per-sleeper factors follow the true ballast
  stiffness (correlation at least 0.8); per-sleeper acceptances at other
  sleepers are spurious;
* ``nonlinear_support``: ``where`` empty, or the truth's sleeper when it
  names one (any place when it does not);
* ``lateral_imbalance``: any place.

Every accepted effect that finds no true effect is *spurious*.  A control
(no effect in the truth) is right when nothing is accepted.  Parameters are
listed beside the truth's in the JSON, not scored.

RMSE: ``rmse_before_mm``, ``rmse_after_effects_mm``, ``rmse_after_dynamic_load_mm``
(a transducer predicted with the dynamic wheel load estimated from the
others) and each divided by ``noise_floor_mm`` (all from ``loop.json``).  Times are the wall-clock
seconds of each command (ingest includes finding the passages).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
DEFAULT_DEVSET = REPO / ".." / "shared" / "devset"

#: the simulator's effect names -> loadshare's (development set README)
EFFECT_NAMES = {
    "gain_error": "channel_gain",
    "clock_offset": "time_offset",
    "thermal_drift": "transducer_drift",
    "voided_sleeper": "voided_sleeper",
    "stiffness_gradient": "support_stiffness",
    "stiffness_wave": "support_stiffness",
    "nonlinear_ballast": "nonlinear_support",
    "lateral_imbalance": "lateral_imbalance",
}
ALONG_TRACK = {"stiffness_gradient", "stiffness_wave"}

SPEED_TOL_REL = 0.01  #: speed right within 1 %
AXLE_TOL_S = 0.005  #: every axle time right within 5 ms
AFFECTED_REL = 0.10  #: a sleeper is changed by an along-track effect from 10 % on


# --------------------------------------------------------------------------- labels, paths, consists


def loadshare_name(sim_type: str) -> str:
    """loadshare's name of a simulator effect type (unknown names pass through)."""
    return EFFECT_NAMES.get(sim_type, sim_type)


def norm_label(label) -> str:
    """A sleeper label as text, typographic primes written ``'``."""
    return str(label).strip().replace("\u2032", "'").replace("\u2019", "'")


def _norm_path(p) -> str:
    return Path(str(p).replace("\\", "/")).as_posix().removeprefix("./")


def expand_consist(text: str) -> list[str]:
    """The vehicles of a consist text, in order: ``DF4*2+C70E`` -> ``[DF4, DF4, C70E]``."""
    out = []
    for term in str(text).replace(" ", "").split("+"):
        if not term:
            continue
        m = re.fullmatch(r"(.+?)(?:\*(\d+))?", term)
        name, n = m.group(1), int(m.group(2) or 1)
        out += [name] * n
    return out


def _finite(x) -> bool:
    return x is not None and isinstance(x, (int, float)) and math.isfinite(x)


def _nanmax(values):
    vals = [v for v in values if _finite(v)]
    return max(vals) if vals else float("nan")


# --------------------------------------------------------------------------- passages


def sleeper1_offsets(truth: dict, layout: dict | None) -> dict:
    """True-to-logged clock shift (s) of Sleeper 1's displacement, per true passage.

    ``layout`` (from :func:`campaign_layout`) gives the files that hold
    Sleeper 1's displacement with their logged spans.  A ``clock_offset``
    effect on such a file shifts the passages whose window, shifted, lies
    in the file's span; several such files: the mean of their offsets.
    """
    offs = {_norm_path(e["file"]): float(e["offset_s"]) for e in truth.get("effects", [])
            if e.get("type") == "clock_offset" and "file" in e}
    out = {}
    for p in truth.get("passages", []):
        a, b = (float(v) for v in p["window_s"])
        hits = []
        for f in (layout or {}).get("sleeper1_files", []):
            o = offs.get(_norm_path(f["file"]))
            if o is None:
                continue
            t0, t1 = f.get("t_start_s", -math.inf), f.get("t_end_s", math.inf)
            if a + o < t1 and b + o > t0:
                hits.append(o)
        out[p["passage"]] = sum(hits) / len(hits) if hits else 0.0
    return out


def _pair_by_overlap(found_w, true_w):
    """One-to-one pairs (i_found, i_true) of windows, largest overlap first."""
    cand = []
    for i, (a, b) in enumerate(found_w):
        for j, (c, d) in enumerate(true_w):
            ov = min(b, d) - max(a, c)
            if ov > 0:
                cand.append((ov, i, j))
    cand.sort(reverse=True)
    used_f, used_t, pairs = set(), set(), []
    for ov, i, j in cand:
        if i not in used_f and j not in used_t:
            used_f.add(i)
            used_t.add(j)
            pairs.append((i, j))
    return sorted(pairs, key=lambda q: q[1])


def score_passages(found: list[dict], truth: dict, offsets_s: dict | None = None, *,
                   speed_tol_rel=SPEED_TOL_REL, axle_tol_s=AXLE_TOL_S) -> dict:
    """Found passages against the true ones.

    ``found``: dicts with ``passage``, ``t_start_s``, ``t_end_s`` [s],
    ``consist``, ``direction`` (+1/-1), ``speed_mps`` [m/s] and
    ``axle_times_s`` (axle above Sleeper 1 [s], train order).  ``truth``:
    the truth JSON (its ``passages``).  ``offsets_s``: true passage ->
    clock shift [s] added to its window and axle times (see
    :func:`sleeper1_offsets`); missing passages are not shifted.
    """
    offsets_s = offsets_s or {}
    tps = truth.get("passages", [])
    shift = [float(offsets_s.get(p["passage"], 0.0)) for p in tps]
    true_w = [(p["window_s"][0] + o, p["window_s"][1] + o) for p, o in zip(tps, shift)]
    found_w = [(float(f["t_start_s"]), float(f["t_end_s"])) for f in found]
    pairs = _pair_by_overlap(found_w, true_w)
    rows = []
    for i, j in pairs:
        f, p, o = found[i], tps[j], shift[j]
        consist_ok = expand_consist(f["consist"]) == expand_consist(p["consist"])
        dir_ok = int(f["direction"]) == int(p["direction"])
        v_true = float(p["speed_kmh"]) / 3.6
        v = float(f["speed_mps"]) if _finite(f.get("speed_mps")) else float("nan")
        speed_err = abs(v - v_true) / v_true if math.isfinite(v) else float("inf")
        ta = [float(t) + o for t in p["axle_times_sleeper1_s"]]
        fa = [float(t) for t in f.get("axle_times_s", [])]
        n = min(len(ta), len(fa))
        errs = [abs(fa[k] - ta[k]) if math.isfinite(fa[k]) else math.inf for k in range(n)]
        axle_err = max(errs) if errs else float("inf")
        axles_ok = len(fa) == len(ta) and axle_err <= axle_tol_s
        speed_ok = speed_err <= speed_tol_rel
        why = [w for w, ok in (("consist", consist_ok), ("direction", dir_ok), ("speed", speed_ok),
                               ("axle times", axles_ok)) if not ok]
        rows.append({"found": f["passage"], "true": p["passage"],
                     "consist": f["consist"], "true_consist": p["consist"],
                     "direction": int(f["direction"]), "true_direction": int(p["direction"]),
                     "speed_kmh": v * 3.6, "true_speed_kmh": v_true * 3.6, "speed_err_pct": 100 * speed_err,
                     "n_axles": len(fa), "true_n_axles": len(ta),
                     "axle_err_ms": 1e3 * axle_err, "clock_shift_ms": 1e3 * o,
                     "right": not why, "wrong": why})
    paired_f = {i for i, _ in pairs}
    paired_t = {j for _, j in pairs}
    return {
        "n_true": len(tps), "n_found": len(found),
        "n_right": sum(r["right"] for r in rows),
        "missed": [tps[j]["passage"] for j in range(len(tps)) if j not in paired_t],
        "extra": [found[i]["passage"] for i in range(len(found)) if i not in paired_f],
        "worst_axle_err_ms": _nanmax([r["axle_err_ms"] for r in rows if "consist" not in r["wrong"]]),
        "pairs": rows,
    }


# --------------------------------------------------------------------------- ratios


def _by_label(labels, values) -> dict:
    return {norm_label(k): float(v) for k, v in zip(labels, values)}


def compare_by_label(found_labels, found_pct, true_labels, true_pct) -> dict:
    """``max |found - true|`` [pp] over the true labels, matched by label."""
    fd = _by_label(found_labels, found_pct)
    rows, missing = {}, []
    for lab, tv in _by_label(true_labels, true_pct).items():
        if lab not in fd or not _finite(fd[lab]):
            missing.append(lab)
            continue
        rows[lab] = {"found_pct": fd[lab], "true_pct": tv, "err_pp": fd[lab] - tv}
    err = float("nan") if missing or not rows else max(abs(r["err_pp"]) for r in rows.values())
    return {"max_abs_err_pp": err, "by_label": rows, "missing": missing}


def score_ratios(share_json: dict, truth: dict) -> dict:
    """``share.json`` against the truth's loaded-axle shares (single: 5 sleepers, dual: 8)."""
    ts = truth["shares_loaded_axle_225_6kN"]
    out = {}
    for key, tkey in (("single", "single"), ("dual", "bogie")):
        blk, tb = share_json.get(key) or {}, ts[tkey]
        out[key] = compare_by_label(blk.get("sleepers", []), blk.get("ratio_pct", []),
                                    tb["sleepers"], tb["percent"])
        for sub in ("paper", "direct"):
            if isinstance(blk.get(sub), dict) and "ratio_pct" in blk[sub]:
                sb = blk[sub]
                out[f"{key}_{sub}"] = compare_by_label(sb.get("sleepers", blk.get("sleepers", [])),
                                                       sb["ratio_pct"], tb["sleepers"], tb["percent"])
    return out


def physical_label(k: int, relative: str) -> str:
    """Physical label of the sleeper written ``relative`` around loaded sleeper ``k``.

    ``"1"`` is ``k``, ``"n"`` is ``k+n-1``, ``"n'"`` is ``k-n+1``; physical
    numbers below 1 continue the primed labels before Sleeper 1 (0 -> ``2'``).
    """
    rel = norm_label(relative)
    n = int(rel.rstrip("'"))
    i = k - (n - 1) if rel.endswith("'") else k + (n - 1)
    return str(i) if i >= 1 else f"{2 - i}'"


def score_loop_ratios(loop_json: dict, truth: dict, key: str = "corrected_pct") -> dict:
    """The loop's single-axle ratios (``key`` of each ``by_sleeper`` entry) against the truth."""
    sh = (loop_json.get("sharing") or {}).get("single_axle") or {}
    labels = sh.get("labels", [])
    by = sh.get("by_sleeper") or {}
    out = {"sleeper_1": None, "by_sleeper": {}}
    if "1" in by:
        t = truth["shares_loaded_axle_225_6kN"]["single"]
        out["sleeper_1"] = compare_by_label(labels, by["1"].get(key, []), t["sleepers"], t["percent"])
    for k, tb in (truth.get("shares_loaded_axle_by_sleeper") or {}).items():
        ent = by.get(str(k))
        if ent is None:
            out["by_sleeper"][str(k)] = {"max_abs_err_pp": float("nan"), "by_label": {}, "missing": ["all"]}
            continue
        phys = [physical_label(int(k), lab) for lab in labels]
        out["by_sleeper"][str(k)] = compare_by_label(phys, ent.get(key, []), tb["sleepers"], tb["percent"])
    errs = [v["max_abs_err_pp"] for v in out["by_sleeper"].values()]
    out["by_sleeper_max_abs_err_pp"] = (float("nan") if not errs or any(not _finite(e) for e in errs)
                                        else max(errs))
    d = (loop_json.get("sharing") or {}).get("dual_axle") or {}
    if d and "bogie" in truth["shares_loaded_axle_225_6kN"]:
        tb = truth["shares_loaded_axle_225_6kN"]["bogie"]
        out["dual"] = compare_by_label(d.get("labels", []), d.get(key, []), tb["sleepers"], tb["percent"])
    return out


# --------------------------------------------------------------------------- loop verdict


def affected_sleepers(truth: dict, instrumented=None, rel=AFFECTED_REL) -> set:
    """Instrumented sleepers whose true ballast stiffness differs from the
    median over the instrumented ones by at least ``rel``."""
    kb = {norm_label(k): float(v) for k, v in ((truth.get("model") or {}).get("kb_N_m_per_half") or {}).items()}
    labs = [norm_label(s) for s in instrumented] if instrumented else \
        [k for k in kb if not k.endswith("'")]
    vals = sorted(kb[s] for s in labs if s in kb)
    if not vals:
        return set()
    n = len(vals)
    med = vals[n // 2] if n % 2 else 0.5 * (vals[n // 2 - 1] + vals[n // 2])
    return {s for s in labs if s in kb and abs(kb[s] / med - 1.0) >= rel}


def _clock_files(layout):
    """Displacement log files: path -> (t_start_s, t_end_s), and stream -> its files."""
    files, streams = {}, {}
    for name, st in (layout or {}).get("streams", {}).items():
        streams[name] = [_norm_path(f) for f in st["files"]]
        if st.get("displacement"):
            for f, a, b in zip(st["files"], st["t_start_s"], st["t_end_s"]):
                files[_norm_path(f)] = (float(a), float(b))
    return files, streams


def _time_offset_right(eff, acc, truth, layout) -> bool:
    where = acc.get("where") or {}
    f_true = _norm_path(eff["file"])
    o_true = float(eff.get("offset_s", 0.0))
    o_loop = (acc.get("params") or {}).get("offset_ms")
    sign_loop = 0 if not _finite(o_loop) else (1 if o_loop > 0 else -1 if o_loop < 0 else 0)
    sign_true = 1 if o_true > 0 else -1 if o_true < 0 else 0
    files, streams = _clock_files(layout)
    if not files:
        return "file" in where and _norm_path(where["file"]) == f_true and sign_loop in (0, sign_true)
    if "file" in where:
        shifted = {_norm_path(where["file"])}
    elif "stream" in where:
        shifted = set(streams.get(str(where["stream"]), []))
    else:
        return False
    if f_true not in files:
        return False
    a, b = files[f_true]
    group = {f for f, (c, d) in files.items() if c < b and d > a}
    offs = {_norm_path(e["file"]): float(e["offset_s"]) for e in truth.get("effects", [])
            if e.get("type") == "clock_offset" and "file" in e}
    same = {f for f in group if offs.get(f, 0.0) == o_true}
    shifted &= group
    if shifted == same:
        return sign_loop in (0, sign_true)
    if shifted and shifted == group - same:
        return sign_loop in (0, -sign_true)
    return False


def _profile_follows_truth(params: dict, truth: dict) -> bool:
    """A stiffness profile along the track is right when its per-sleeper factors follow the true
    ballast stiffness of the instrumented sleepers (correlation at least 0.8); a smooth profile
    without per-sleeper factors is right as an effect along the track."""
    kb = (truth.get("model") or {}).get("kb_N_m_per_half") or {}
    pairs = [(float(v), float(kb[k.rsplit("_", 1)[1]])) for k, v in params.items()
             if k.startswith("stiffness_ratio_") and k.rsplit("_", 1)[1] in kb]
    if len(pairs) < 3:
        return True
    a, b = np.array(pairs).T
    if np.std(a) == 0 or np.std(b) == 0:
        return False
    return float(np.corrcoef(a, b)[0, 1]) >= 0.8


def _right_place(eff: dict, acc: dict, truth: dict, layout: dict | None, instrumented) -> bool:
    where = acc.get("where") or {}
    t = eff.get("type", "")
    name = loadshare_name(t)
    if acc.get("effect") != name:
        return False
    if name == "time_offset" and "file" in eff:
        return _time_offset_right(eff, acc, truth, layout)
    if t in ALONG_TRACK:
        if not where:
            return True
        if "profile" in where:
            return _profile_follows_truth(acc.get("params") or {}, truth)
        return "sleeper" in where and norm_label(where["sleeper"]) in affected_sleepers(truth, instrumented)
    if name == "nonlinear_support" and not where:
        return True
    if name == "lateral_imbalance":
        return True
    for key in ("sleeper", "channel"):
        if key in eff:
            return key in where and norm_label(where[key]) == norm_label(eff[key])
    return True


def _describe_truth(eff: dict) -> str:
    name = loadshare_name(eff.get("type", "?"))
    for key in ("sleeper", "channel", "file"):
        if key in eff:
            return f"{name}@{eff[key]}"
    return f"{name}({eff.get('type')})" if name != eff.get("type") else name


def score_loop(loop_json: dict, truth: dict, layout: dict | None = None) -> dict:
    """The loop's accepted effects against the truth's (rules in the module docstring)."""
    accepted = loop_json.get("accepted") or []
    effects = truth.get("effects") or []
    instrumented = (layout or {}).get("sleepers") or list((loop_json.get("per_sleeper_rmse_before_mm") or {}))
    used, rows = set(), []
    for eff in effects:
        hits = [i for i, a in enumerate(accepted) if _right_place(eff, a, truth, layout, instrumented)]
        used |= set(hits)
        rows.append({"truth": eff, "as": _describe_truth(eff), "found": bool(hits),
                     "by": [{"effect": accepted[i]["effect"], "where": accepted[i].get("where"),
                             "params": accepted[i].get("params")} for i in hits]})
    spurious = [{"effect": a["effect"], "where": a.get("where"), "params": a.get("params")}
                for i, a in enumerate(accepted) if i not in used]
    return {
        "control": not effects,
        "n_effects": len(effects),
        "n_right": sum(r["found"] for r in rows),
        "n_spurious": len(spurious),
        "nothing_accepted": not accepted,
        "right": (not accepted) if not effects else (all(r["found"] for r in rows) and not spurious),
        "effects": rows,
        "spurious": spurious,
        "unexplained": loop_json.get("unexplained") or [],
    }


def score_rmse(loop_json: dict) -> dict:
    b, d, n = (loop_json.get(k) for k in ("rmse_before_mm", "rmse_after_dynamic_load_mm", "noise_floor_mm"))
    # after the effects alone (older results carry only rmse_after_mm)
    a = loop_json.get("rmse_after_effects_mm", loop_json.get("rmse_after_mm"))
    ok = _finite(n) and n > 0
    return {"rmse_before_mm": b, "rmse_after_mm": a, "rmse_after_dynamic_load_mm": d, "noise_floor_mm": n,
            "before_x_floor": b / n if ok and _finite(b) else float("nan"),
            "after_x_floor": a / n if ok and _finite(a) else float("nan"),
            "dynamic_x_floor": d / n if ok and _finite(d) else float("nan")}


# --------------------------------------------------------------------------- reading results


def found_passages(nc_path) -> list[dict]:
    """The passages of a campaign file's ``/passages`` group, axle times above Sleeper 1."""
    import numpy as np

    import data_schema

    tree = data_schema.open_campaign(nc_path)
    try:
        if "passages" not in tree.children:
            return []
        ds = tree["passages"].to_dataset()
        labels = [norm_label(v) for v in ds["sleeper_label"].values] if "sleeper_label" in ds.coords else []
        out = []
        for i, pid in enumerate(ds["passage"].values):
            at = []
            if "axle_time_s" in ds and "1" in labels:
                col = np.asarray(ds["axle_time_s"].values[i, :, labels.index("1")], float)
                if "axle_vehicle" in ds:  # the axles of this train; the rest is padding
                    n = sum(bool(str(v)) for v in ds["axle_vehicle"].values[i])
                else:
                    n = int(np.flatnonzero(np.isfinite(col)).max()) + 1 if np.isfinite(col).any() else 0
                at = [float(v) for v in col[:n]]
            sp = float(ds["speed_mps"].values[i]) if "speed_mps" in ds else float("nan")
            out.append({"passage": str(pid), "t_start_s": float(ds["t_start_s"].values[i]),
                        "t_end_s": float(ds["t_end_s"].values[i]), "consist": str(ds["consist"].values[i]),
                        "direction": int(ds["direction"].values[i]), "speed_mps": sp,
                        "source": str(ds["source"].values[i]) if "source" in ds else "",
                        "axle_times_s": at})
        return out
    finally:
        close = getattr(tree, "close", None)
        if close:
            close()


def campaign_layout(nc_path) -> dict:
    """Streams with their files and logged spans, and the files holding Sleeper 1's displacement."""
    import data_schema

    tree = data_schema.open_campaign(nc_path)
    try:
        sens = data_schema.sensors_frame(tree)
        disp = sens[sens["quantity"].astype(str) == "displacement"]
        disp_streams = {str(s) for s in disp["stream"]}
        streams = {}
        for name, node in tree["signals"].children.items():
            a = node.attrs
            files = [f for f in str(a.get("files", "")).split(",") if f]
            t0 = [float(v) for v in str(a.get("file_t_start_s", "")).split(",") if v]
            t1 = [float(v) for v in str(a.get("file_t_end_s", "")).split(",") if v]
            if len(t0) != len(files) or len(t1) != len(files):
                t0, t1 = [-math.inf] * len(files), [math.inf] * len(files)
            streams[str(name)] = {"files": files, "t_start_s": t0, "t_end_s": t1,
                                  "displacement": str(name) in disp_streams}
        s1 = {str(s) for s in disp[disp["sleeper"].astype(str).map(norm_label) == "1"]["stream"]}
        sleeper1 = [{"file": f, "t_start_s": a, "t_end_s": b} for s in sorted(s1)
                    for f, a, b in zip(streams[s]["files"], streams[s]["t_start_s"], streams[s]["t_end_s"])]
        labels = []
        for s in disp["sleeper"].astype(str).map(norm_label):
            if s not in labels:
                labels.append(s)
        return {"streams": streams, "sleeper1_files": sleeper1, "sleepers": labels}
    finally:
        close = getattr(tree, "close", None)
        if close:
            close()


# --------------------------------------------------------------------------- running


def _run(cmd, log: Path, env) -> tuple[int, float, str]:
    t0 = time.perf_counter()
    with open(log, "w") as fh:
        rc = subprocess.call(cmd, stdout=fh, stderr=subprocess.STDOUT, env=env, cwd=log.parent)
    dt = time.perf_counter() - t0
    lines = [ln for ln in log.read_text(errors="replace").splitlines() if ln.strip()]
    err = next((ln for ln in reversed(lines) if "error" in ln.lower()), lines[-1] if lines else "")
    return rc, dt, err


def campaigns(devset: Path) -> list[str]:
    """Campaign folders (with a campaign.toml) that have a truth file, sorted by name."""
    return sorted(p.name for p in devset.iterdir()
                  if p.is_dir() and (p / "campaign.toml").is_file() and (devset / "truth" / f"{p.name}.json").is_file())


def run_campaign(devset: Path, name: str, work: Path, *, crew=True, loop=True) -> dict:
    truth = json.loads((devset / "truth" / f"{name}.json").read_text())
    work.mkdir(parents=True, exist_ok=True)
    for stale in (f"{name}.nc", "share.json", "loop.json"):  # a kept folder may hold an earlier run's
        (work / stale).unlink(missing_ok=True)
    src = devset / name
    if not crew:
        src = work / name
        if src.exists():
            shutil.rmtree(src)
        shutil.copytree(devset / name, src, ignore=lambda d, names: ["passages.csv"] if Path(d) == devset / name else [])
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO)] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
    py = [sys.executable, "-m", "loadshare.commands.cli"]
    nc = work / f"{name}.nc"
    res = {"campaign": name, "section": truth.get("section"), "crew": crew,
           "has_passages_csv": (src / "passages.csv").is_file(),
           "truth_effects": [_describe_truth(e) for e in truth.get("effects", [])],
           "times_s": {}, "errors": {}}
    print(f"{name}: ingest ...", file=sys.stderr, flush=True)
    rc, dt, err = _run(py + ["ingest", str(src.resolve()), "-o", str(nc), "--quiet"], work / "ingest.log", env)
    res["times_s"]["ingest"] = dt
    if rc != 0 or not nc.is_file():
        res["errors"]["ingest"] = err
        return res
    layout = campaign_layout(nc)
    res["layout"] = layout
    found = found_passages(nc)
    res["passages"] = score_passages(found, truth, sleeper1_offsets(truth, layout))
    print(f"{name}: share ...", file=sys.stderr, flush=True)
    rc, dt, err = _run(py + ["share", str(nc), "--json", str(work / "share.json")], work / "share.log", env)
    res["times_s"]["share"] = dt
    if rc == 0 and (work / "share.json").is_file():
        res["ratios"] = score_ratios(json.loads((work / "share.json").read_text()), truth)
    else:
        res["errors"]["share"] = err
    if loop:
        print(f"{name}: loop ...", file=sys.stderr, flush=True)
        rc, dt, err = _run(py + ["loop", str(nc), "--json", str(work / "loop.json")], work / "loop.log", env)
        res["times_s"]["loop"] = dt
        if rc == 0 and (work / "loop.json").is_file():
            lj = json.loads((work / "loop.json").read_text())
            res["loop"] = score_loop(lj, truth, layout)
            res["loop_ratios"] = score_loop_ratios(lj, truth)
            res["loop_ratios_baseline"] = score_loop_ratios(lj, truth, "baseline_pct")
            res["rmse"] = score_rmse(lj)
            res["loop_verdict"] = lj.get("verdict")
        else:
            res["errors"]["loop"] = err
    return res


# --------------------------------------------------------------------------- table


def _f(v, fmt="{:.2f}"):
    return fmt.format(v) if _finite(v) else "n/a"


def _row(r) -> list[str]:
    p = r.get("passages")
    rat = r.get("ratios") or {}
    lp = r.get("loop")
    lr = r.get("loop_ratios") or {}
    rm = r.get("rmse") or {}
    t = r["times_s"]
    eff = ", ".join(r["truth_effects"]) or "none (control)"
    if p is None:
        cells = ["error"] * 4
    else:
        cells = [f"{p['n_right']}/{p['n_true']}", str(len(p["missed"])), str(len(p["extra"])),
                 _f(p["worst_axle_err_ms"], "{:.1f}")]
    cells += [_f((rat.get("single") or {}).get("max_abs_err_pp")), _f((rat.get("dual") or {}).get("max_abs_err_pp"))]
    if lr:
        cells += [_f((lr.get("sleeper_1") or {}).get("max_abs_err_pp")), _f(lr.get("by_sleeper_max_abs_err_pp"))]
    else:
        cells += ["-" if "loop" not in t else "error"] * 2
    if lp is None:
        cells += ["-" if "loop" not in t else "error", "-"]
    elif lp["control"]:
        cells += ["nothing accepted" if lp["nothing_accepted"] else f"{lp['n_spurious']} accepted", str(lp["n_spurious"])]
    else:
        cells += [f"{lp['n_right']}/{lp['n_effects']} right", str(lp["n_spurious"])]
    if rm:
        cells += [f"{_f(rm['rmse_before_mm'], '{:.3f}')} ({_f(rm['before_x_floor'], '{:.1f}')}x)",
                  f"{_f(rm['rmse_after_mm'], '{:.3f}')} ({_f(rm['after_x_floor'], '{:.1f}')}x)",
                  f"{_f(rm.get('rmse_after_dynamic_load_mm'), '{:.4f}')} "
                  f"({_f(rm.get('dynamic_x_floor'), '{:.2f}')}x)"]
    else:
        cells += ["-", "-", "-"]
    cells += [_f(t.get(k), "{:.0f}") if k in t else "-" for k in ("ingest", "share", "loop")]
    return [r["campaign"], eff] + cells


def _summary(results) -> list[str]:
    ps = [r["passages"] for r in results if r.get("passages")]
    n_right = sum(p["n_right"] for p in ps)
    n_true = sum(p["n_true"] for p in ps)
    cells = [f"{n_right}/{n_true}", str(sum(len(p["missed"]) for p in ps)), str(sum(len(p["extra"]) for p in ps)),
             _f(_nanmax([p["worst_axle_err_ms"] for p in ps]), "{:.1f}")]

    def worst(get):
        vals = [get(r) for r in results]
        return "n/a" if any(not _finite(v) for v in vals) or not vals else _f(max(vals))

    cells += [worst(lambda r: ((r.get("ratios") or {}).get("single") or {}).get("max_abs_err_pp")),
              worst(lambda r: ((r.get("ratios") or {}).get("dual") or {}).get("max_abs_err_pp"))]
    loops = [r for r in results if r.get("loop")]
    if loops:
        cells += [worst(lambda r: ((r.get("loop_ratios") or {}).get("sleeper_1") or {}).get("max_abs_err_pp")),
                  worst(lambda r: (r.get("loop_ratios") or {}).get("by_sleeper_max_abs_err_pp"))]
        eff = [r["loop"] for r in loops if not r["loop"]["control"]]
        ctl = [r["loop"] for r in loops if r["loop"]["control"]]
        cells += [f"{sum(e['n_right'] for e in eff)}/{sum(e['n_effects'] for e in eff)} right, "
                  f"{sum(c['nothing_accepted'] for c in ctl)}/{len(ctl)} controls clean",
                  str(sum(r["loop"]["n_spurious"] for r in loops))]
        med = []
        for key in ("before_x_floor", "after_x_floor", "dynamic_x_floor"):
            v = sorted(r["rmse"].get(key) for r in loops if _finite(r["rmse"].get(key)))
            med.append(f"median {v[len(v) // 2]:.1f}x" if v else "n/a")
        cells += med
    else:
        cells += ["-"] * 7
    for k in ("ingest", "share", "loop"):
        v = [r["times_s"][k] for r in results if k in r["times_s"]]
        cells.append(f"{sum(v):.0f}" if v else "-")
    return ["all", ""] + cells


HEADER = ["campaign", "undeclared effects (truth)", "passages right", "missed", "extra", "worst axle [ms]",
          "single [pp]", "dual [pp]", "loop single [pp]", "loop k=1..7 [pp]", "loop verdict", "spurious",
          "RMSE before [mm]", "RMSE after [mm]",
          "with dynamic load, held out [mm]", "ingest [s]", "share [s]", "loop [s]"]


def table(results) -> str:
    rows = [HEADER] + [_row(r) for r in results] + ([_summary(results)] if results else [])
    widths = [max(len(row[i]) for row in rows) for i in range(len(HEADER))]

    def line(row):
        return "| " + " | ".join(c.ljust(w) for c, w in zip(row, widths)) + " |"

    out = [line(rows[0]), "|" + "|".join("-" * (w + 2) for w in widths) + "|"]
    out += [line(r) for r in rows[1:]]
    return "\n".join(out)


def _json_safe(obj):
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {str(k): _json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_json_safe(v) for v in obj]
    return obj


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("devset", nargs="?", type=Path, default=DEFAULT_DEVSET,
                    help="development set folder: campaign folders and truth/<name>.json "
                         "(default: ../shared/devset from the repository root)")
    ap.add_argument("--only", default=None, help="comma-separated campaign names, e.g. dv01,dv03")
    ap.add_argument("--json", type=Path, default=None, help="write every score here (JSON)")
    ap.add_argument("--keep", type=Path, default=None, help="keep the campaign files and results in DIR/<name>/")
    ap.add_argument("--no-loop", action="store_true", help="skip the residual loop (passages and sharing only)")
    ap.add_argument("--crew", action=argparse.BooleanOptionalAction, default=True,
                    help="use the campaign's passages.csv as it is (default); --no-crew hides it")
    a = ap.parse_args(argv)
    devset = a.devset.resolve()
    if not (devset / "truth").is_dir():
        print(f"devset.py: error: {devset}: no truth/ folder; not a development set", file=sys.stderr)
        return 2
    names = campaigns(devset)
    if not names:
        print(f"devset.py: error: {devset}: no campaign folder with a truth file", file=sys.stderr)
        return 2
    if a.only:
        only = [s.strip() for s in a.only.split(",") if s.strip()]
        unknown = [n for n in only if n not in names]
        if unknown:
            print(f"devset.py: error: --only: no campaign {', '.join(unknown)} in {devset} "
                  f"(known: {', '.join(names)})", file=sys.stderr)
            return 2
        names = [n for n in names if n in only]
    t_all = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="devset-") as tmp:
        base = a.keep if a.keep is not None else Path(tmp)
        results = []
        for n in names:
            results.append(run_campaign(devset, n, (base / n).resolve(), crew=a.crew, loop=not a.no_loop))
    elapsed = time.perf_counter() - t_all
    mode = "crew passages.csv used where present" if a.crew else "passages.csv hidden (--no-crew)"
    print(f"development set {a.devset}: {len(names)} campaigns, {mode}"
          f"{', loop skipped' if a.no_loop else ''}; {elapsed:.0f} s in all")
    print(table(results))
    errs = [f"{r['campaign']} {k}: {v}" for r in results for k, v in r["errors"].items()]
    for e in errs:
        print(f"failed: {e}")
    if a.json:
        a.json.parent.mkdir(parents=True, exist_ok=True)
        tmpj = a.json.with_name(f".{a.json.name}.tmp")
        tmpj.write_text(json.dumps(_json_safe({"devset": str(a.devset), "crew": a.crew, "loop": not a.no_loop,
                                               "elapsed_s": elapsed, "campaigns": results}), indent=1))
        os.replace(tmpj, a.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
