"""The report's tables as plain rows, shared by the HTML and the PDF.

Units at this boundary are the ones a track engineer reads: stiffnesses in
kN/mm (1 kN/mm = 1e6 N/m), the track modulus in kN/mm per metre of rail
(= MN/m²), bending stiffness in kN·m², loads in kN, displacements in mm,
ratios in %. A value the code holds in SI is converted by the unit its key
names (``k_support_N_m``, ``u_N_m2``, ``EI_Nm2``); no cell shows an exponent.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Interval:
    """A value with its 95 % interval, shown compactly on one line: ``34.30 (33.9–34.7)``."""

    value: float
    lo: float
    hi: float
    nd: int = 2

    @property
    def main(self) -> str:
        return num(self.value, self.nd)

    @property
    def range(self) -> str:
        return f"{num(self.lo, self.nd)}–{num(self.hi, self.nd)}"

    def __str__(self) -> str:
        return f"{self.main} ({self.range})"


def num(v, nd=2) -> str:
    """A number with ``nd`` decimals; "–" for NaN or a missing value; text as it is."""
    try:
        x = float(v)
    except (TypeError, ValueError):
        return "" if v is None else str(v)
    if not math.isfinite(x):
        return "–"
    return f"{x:.{nd}f}"


def sig(v, digits=4) -> str:
    """A number to ``digits`` significant figures, never in exponent form."""
    try:
        x = float(v)
    except (TypeError, ValueError):
        return str(v)
    if not math.isfinite(x):
        return "–"
    if x == 0:
        return "0"
    nd = max(0, digits - 1 - int(math.floor(math.log10(abs(x)))))
    return f"{x:,.{nd}f}" if abs(x) >= 1e4 else f"{x:.{nd}f}"


# ------------------------------------------------------------------- ratios

def ratio_table(blocks: dict):
    """Sharing ratios, one row per sleeper and one column per estimate (ratio [%]
    with its 95 % interval over passages), the reduced ratio last.

    ``blocks``: ``{estimate name: block}`` with ``sleepers``, ``ratio_pct``,
    ``ci95_pct`` and ``reduced`` as in the share JSON.
    """
    names = list(blocks)
    first = blocks[names[0]]
    header = ["sleeper"] + names
    rows = []
    for i, lab in enumerate(first["sleepers"]):
        row = [f"Sleeper {lab}"]
        for n in names:
            b = blocks[n]
            ci = b.get("ci95_pct") or [[np.nan, np.nan]] * len(b["ratio_pct"])
            row.append(Interval(b["ratio_pct"][i], ci[i][0], ci[i][1]) if i < len(b["ratio_pct"]) else "")
        rows.append(row)
    rows.append(["reduced"] + [blocks[n].get("reduced", "") for n in names])
    return header, rows


# ------------------------------------------------------------------- models

MODEL_NAMES = {"eq1_single": "Eq. 1 Gaussian, single axle", "eq3_single": "Eq. 3 Gaussian, single axle",
               "winkler": "Winkler beam (continuous support)", "discrete_beam": "discretely supported beam"}

#: key suffix -> (factor from the stored unit, unit shown); longest suffixes first
_UNITS = (("_kN_per_mm", 1.0, "kN/mm"), ("_kN_s_per_m", 1.0, "kN s/m"), ("_N_m2", 1e-6, "kN/mm per m"),
          ("_Nm2", 1e-3, "kN·m²"), ("_N_m", 1e-6, "kN/mm"), ("_1_m", 1.0, "1/m"), ("_kN", 1.0, "kN"),
          ("_N", 1e-3, "kN"), ("_mm", 1.0, "mm"), ("_pct", 1.0, "%"), ("_hz", 1.0, "Hz"), ("_m", 1.0, "m"))

#: units of keys that do not name theirs (Eq. 3's area: % of the load times metres)
_PLAIN_UNITS = {"a": "% m"}

_LABELS = {"sigma": "σ", "u": "track modulus u", "k_support": "support stiffness k", "beta": "β",
           "EI": "rail bending stiffness EI", "rmse": "RMSE", "r2": "R²", "a": "a (area)", "b": "b (width)",
           "x0": "x₀ (centre)", "c": "c (offset)"}


def _split_unit(key: str):
    for suffix, factor, unit in _UNITS:
        if key.endswith(suffix) and len(key) > len(suffix):
            return key[: -len(suffix)], suffix, factor, unit
    return key, "", 1.0, ""


def _stderr_of(m: dict, key: str):
    stem, suffix, _, _ = _split_unit(key)
    for k in (f"{key}_stderr", f"{stem}_stderr{suffix}"):
        if k in m:
            return m[k]
    return None


def model_table(models: dict):
    """Fitted track models, one row per parameter: model, parameter, value,
    standard error and unit (converted as the module says). A list
    parameter gives one row per sleeper. Returns (header, rows, notes) where
    notes are the models' equations and text settings, by model."""
    header = ["model", "parameter", "value", "± std. error", "unit"]
    rows, notes = [], {}
    for name, m in models.items():
        title = MODEL_NAMES.get(name, name.replace("_", " "))
        first = True
        labels = [str(s) for s in m.get("sleepers", [])]
        for key, v in m.items():
            if "_stderr" in key or key in ("sleepers",):
                continue
            if isinstance(v, str):
                notes.setdefault(title, []).append(v if key == "equation" else f"{key.replace('_', ' ')}: {v}")
                continue
            stem, _, factor, unit = _split_unit(key)
            unit = unit or _PLAIN_UNITS.get(key, "")
            label = _LABELS.get(stem, stem.replace("_", " "))
            se = _stderr_of(m, key)
            vals = v if isinstance(v, (list, tuple)) else [v]
            ses = se if isinstance(se, (list, tuple)) else [se] * len(vals)
            for i, x in enumerate(vals):
                lab = label if len(vals) == 1 else f"{label}, sleeper {labels[i] if i < len(labels) else i + 1}"
                if isinstance(x, bool) or not isinstance(x, (int, float, np.number)):
                    rows.append([title if first else "", lab, str(x), "", unit])
                else:
                    e = ses[i] if i < len(ses) else None
                    rows.append([title if first else "", lab, sig(float(x) * factor),
                                 "" if e is None else sig(float(e) * factor, 2), unit])
                first = False
    return header, rows, notes


# ------------------------------------------------------------------- places

def where_text(where: dict) -> str:
    """A loop place ``{"sleeper": "5", "side": "both"}`` as words: ``sleeper 5, side both``."""
    if not where:
        return "whole track"
    parts = []
    if "vehicle" in where:
        vt = where.get("vehicle_type")
        parts.append(f"vehicle {int(where['vehicle']) + 1}" + (f" ({vt})" if vt else ""))
    if "axle" in where:
        parts.append(f"axle {int(where['axle']) + 1}")
    for k, v in where.items():
        if k in ("vehicle", "vehicle_type", "axle"):
            continue
        if isinstance(v, (list, tuple)):
            v = ", ".join(str(x) for x in v)
        parts.append(f"{k.replace('_', ' ')} {v}")
    return ", ".join(parts)


def params_text(params: dict, intervals: dict) -> list:
    """``name = value (low–high)`` for each fitted parameter of a loop step."""
    out = []
    for k, v in params.items():
        lo, hi = intervals.get(k, (np.nan, np.nan))
        out.append(f"{k} = {sig(v)} ({sig(lo, 3)}–{sig(hi, 3)})")
    return out


# ------------------------------------------------------------------- data quality

#: what a kind of finding means, as a heading
QUALITY_KINDS = {
    "file_gap": "Gaps between log files (between triggered passages these are expected)",
    "gap": "Runs of missing samples in a channel",
    "dead": "Channels with no usable signal",
    "ignored_channel": "Columns of the logs that sensors.csv does not name (not read)",
    "unit_mismatch": "Units of a log that contradict sensors.csv",
    "unit_note": "Units converted from the log's own unit",
    "passage": "Notes on passages",
}


def quality_groups(tree, passages=()) -> list:
    """The data-quality findings grouped by kind, then by channel (or stream).

    Returns ``[{"kind", "title", "rows": [[where, findings, from, to, detail]]}]``
    in a fixed order of kinds (unknown kinds last). ``where`` names the
    channel or stream and the files; ``from``/``to`` span all its findings [s].
    """
    from loadshare.ingest import findings

    raw = []
    if "quality" in tree.children:
        q = tree["quality"].to_dataset()
        cols = [c for c in ("channel", "stream", "kind", "detail", "file") if c in q.variables]
        for i in range(q.sizes.get("finding", 0)):
            r = {c: str(q[c].values[i]) for c in cols}
            r["t0"], r["t1"] = float(q["t_start_s"].values[i]), float(q["t_end_s"].values[i])
            raw.append(r)
    spans = {}
    for r in raw:
        key = (r.get("kind", ""), r.get("channel", "") or "", "" if r.get("channel") else r.get("stream", ""))
        lo, hi = spans.get(key, (np.inf, -np.inf))
        spans[key] = (np.nanmin([lo, r["t0"]]), np.nanmax([hi, r["t1"]]))
    by_kind = {}
    for g in findings.group(raw):
        key = (g.kind, g.channel, "" if g.channel else g.stream)
        lo, hi = spans.get(key, (np.nan, np.nan))
        who = g.channel or f"stream {g.stream}"
        files = g.files_phrase()
        detail = g.details[0] if g.details else ""
        if len(g.details) > 1:
            detail += f" (and {len(g.details) - 1} more like it)"
        by_kind.setdefault(g.kind, []).append([who + (f" — {files}" if files else ""), g.count,
                                                num(lo, 1), num(hi, 1), detail])
    for p in passages:
        for n in p.notes:
            by_kind.setdefault("passage", []).append([f"passage {p.passage}", 1, num(p.t_start_s, 1),
                                                      num(p.t_end_s, 1), n])
    order = list(QUALITY_KINDS) + sorted(k for k in by_kind if k not in QUALITY_KINDS)
    return [{"kind": k, "title": QUALITY_KINDS.get(k, k.replace("_", " ")), "rows": by_kind[k]}
            for k in order if k in by_kind]


QUALITY_HEADER = ["where", "findings", "from [s]", "to [s]", "detail"]


def provenance_rows(tree) -> list:
    """``[file, format, bytes, sha256 (first 16 hex digits)]`` of each source file."""
    if "provenance" not in tree.children:
        return []
    pv = tree["provenance"].to_dataset()
    return [[str(pv["path"].values[i]), str(pv["format"].values[i]), f"{int(pv['size_bytes'].values[i]):,}",
             str(pv["sha256"].values[i])[:16] + "…"] for i in range(pv.sizes.get("source_file", 0))]


PROVENANCE_HEADER = ["file", "format", "bytes", "sha256"]
