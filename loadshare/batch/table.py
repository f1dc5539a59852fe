"""The tidy table of a batch: one row per campaign, sleeper and quantity.

Columns: ``campaign``, ``sleeper`` (label as in the paper, ``3'`` .. ``6``;
empty for a campaign-wide quantity), ``quantity``, ``value``,
``ci95_low``, ``ci95_high`` (NaN where there is no interval), ``unit``,
``detail`` (text: the accepted effect's parameters, the method).

Quantities:

* ``single_ratio_pct``, ``dual_ratio_pct``: Eq. 2 sharing ratios [%] from
  the influence line with their 95 % bootstrap interval over passages
  (``single_paper_ratio_pct``, ``dual_paper_ratio_pct``: the paper's
  Sec. 3.1 / 3.2 procedure where the campaign allows it);
* ``rmse_before_mm``, ``rmse_after_mm``: the residual loop's RMSE [mm] of
  the baseline and of the final model, per sleeper and campaign-wide
  (sleeper empty; campaign-wide, the final model includes the dynamic wheel
  load and its RMSE is that of a transducer left out, ``loop.json``
  ``rmse_after_mm``);
* ``accepted_effect``: one row per effect the loop accepted, ``value`` the
  RMSE after it [mm], ``detail`` its name, place and parameters.
"""
from __future__ import annotations

import json

import numpy as np
import pandas as pd

COLUMNS = ["campaign", "sleeper", "quantity", "value", "ci95_low", "ci95_high", "unit", "detail"]
_NAN = float("nan")


def _num(v):
    return _NAN if v is None else float(v)


def _ratio_rows(name, block, quantity, detail=""):
    rows = []
    if not block or "ratio_pct" not in block:
        return rows
    for lab, v, ci in zip(block["sleepers"], block["ratio_pct"], block["ci95_pct"]):
        lo, hi = ci if ci else (None, None)
        rows.append((name, str(lab), quantity, _num(v), _num(lo), _num(hi), "%", detail or block.get("method", "")))
    return rows


def campaign_rows(result: dict) -> list[tuple]:
    """The table rows of one done campaign's result (see :mod:`loadshare.batch.tasks`)."""
    name = result["campaign"]
    rows = []
    share = result.get("share", {})
    for key in ("single", "dual"):
        block = share.get(key, {})
        rows += _ratio_rows(name, block, f"{key}_ratio_pct")
        rows += _ratio_rows(name, block.get("paper"), f"{key}_paper_ratio_pct")
    loop = result.get("loop")
    if loop:
        for when in ("before", "after"):
            q = f"rmse_{when}_mm"
            rows.append((name, "", q, _num(loop[q]), _NAN, _NAN, "mm", ""))
            for lab, v in loop.get(f"per_sleeper_rmse_{when}_mm", {}).items():
                rows.append((name, str(lab), q, _num(v), _NAN, _NAN, "mm", ""))
        for step in loop.get("accepted", []):
            where = step.get("where", {})
            detail = json.dumps({"effect": step["effect"], "where": where, "params": step.get("params")},
                                sort_keys=True)
            rows.append((name, str(where.get("sleeper", "")), "accepted_effect", _num(step.get("rmse_after_mm")),
                         _NAN, _NAN, "mm", detail))
    return rows


def tidy_table(results: list[dict]) -> pd.DataFrame:
    """Rows of every done campaign, in the order given."""
    rows = [r for res in results if res.get("status") == "done" for r in campaign_rows(res)]
    return pd.DataFrame(rows, columns=COLUMNS)


def to_dataset(df: pd.DataFrame):
    """The table as an ``xarray.Dataset`` along dimension ``row`` (text as netCDF strings)."""
    import xarray as xr

    data = {}
    for c in COLUMNS:
        col = df[c].to_numpy()
        data[c] = ("row", col.astype(float) if c in ("value", "ci95_low", "ci95_high") else col.astype(object))
    ds = xr.Dataset(data, coords={"row": np.arange(len(df))})
    ds.attrs["title"] = "loadshare batch: sharing ratios and residual loop of every campaign"
    ds.attrs["columns"] = ", ".join(COLUMNS)
    return ds


def write_table(df: pd.DataFrame, stem) -> list:
    """``stem.csv`` and ``stem.nc``, each written atomically."""
    from pathlib import Path

    from loadshare.atomic import atomic_path

    stem = Path(stem)
    out = []
    with atomic_path(stem.with_suffix(".csv")) as tmp:
        df.to_csv(tmp, index=False)
    out.append(stem.with_suffix(".csv"))
    with atomic_path(stem.with_suffix(".nc")) as tmp:
        to_dataset(df).to_netcdf(tmp, engine="netcdf4")
    out.append(stem.with_suffix(".nc"))
    return out
