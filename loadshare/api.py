"""The public Python API: a campaign from a folder or file to its results.

::

    import loadshare

    camp = loadshare.open("site_A/")              # raw folder (ingested) or campaign .nc
    ps = loadshare.find_passages(camp)
    sh = loadshare.share(camp, n_boot=300)        # ShareConfig fields as keywords
    lp = loadshare.loop(camp, rate_hz=100.0)      # LoopSettings fields as keywords
    loadshare.report(camp, "report.html", sharing=sh)
    sh.to_dataframe()                             # one row per passage, axle, sleeper, quantity

Every function takes a path (a raw campaign folder or a campaign ``.nc``),
an opened :class:`Campaign`, or an ``xarray.DataTree`` of a campaign.  A
path is opened for the call and closed after it; an opened campaign is
left open.  Bad input raises :class:`~loadshare.errors.InputError` naming
the file, channel or keyword.
"""
from __future__ import annotations

import contextlib
import dataclasses
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterator, Sequence, Union

import numpy as np
import pandas as pd
import xarray as xr

from loadshare.errors import InputError
from loadshare.results import ResultMixin, plain, tidy_frame, tidy_row

__all__ = ["Campaign", "CampaignLike", "open", "find_passages", "share", "loop", "report",
           "Passages", "Sharing", "LoopOutcome", "ReportFiles"]


class Campaign:
    """An opened campaign: its canonical tree (:mod:`data_schema` layout) and where it came from.

    ``source`` is what was opened (folder or file); ``file`` the netCDF that
    holds the data (``None`` when it was ingested into memory).  Close it
    (or use it in a ``with`` block) to release the file.
    """

    def __init__(self, tree: xr.DataTree, source: Path | None = None, file: Path | None = None):
        self.tree = tree
        self.source = source
        self.file = file

    @property
    def attrs(self) -> dict[str, Any]:
        """The campaign's global attributes (id, section, track, start time ...)."""
        return dict(self.tree.attrs)

    @property
    def sensors(self) -> pd.DataFrame:
        """One row per channel: quantity, units, sleeper, position, side, status."""
        import data_schema

        return data_schema.sensors_frame(self.tree)

    def to_xarray(self) -> xr.DataTree:
        """The campaign tree itself."""
        return self.tree

    def close(self) -> None:
        close = getattr(self.tree, "close", None)
        if close is not None:
            close()

    def __enter__(self) -> "Campaign":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __repr__(self) -> str:
        where = self.file if self.file is not None else "memory"
        return f"<Campaign {self.tree.attrs.get('campaign_id', '?')!s} from {self.source} ({where})>"


CampaignLike = Union[Campaign, xr.DataTree, str, os.PathLike]


def _newest_input(folder: Path, cache: Path) -> float:
    files = [p for p in folder.rglob("*") if p.is_file() and p.resolve() != cache.resolve()]
    return max((p.stat().st_mtime for p in files), default=0.0)


def _ingest(folder: Path, nc: Path, format: str | None, reader_options: dict) -> None:
    from loadshare.ingest.campaign_writer import ingest_campaign
    from loadshare.passages.finder import annotate

    ingest_campaign(folder, nc, progress=False, format=format, reader_options=reader_options)
    annotate(nc)


def _loaded(nc: Path) -> xr.DataTree:
    import data_schema

    tree = data_schema.open_campaign(nc)
    try:
        return tree.load()
    finally:
        tree.close()


def open(path: str | os.PathLike, *, cache: str | os.PathLike | None = None, in_memory: bool = False,
         format: str | None = None, **reader_options: Any) -> Campaign:
    """Open a campaign: a campaign netCDF file, or a raw campaign folder.

    A folder is ingested (every log read, calibrated, put on one clock) and
    its passages found.  Without ``cache`` that happens in memory (a
    temporary file is read back whole and removed); with ``cache`` (a
    ``.nc`` path) the campaign file is written there and reused while it is
    newer than every file of the folder.  A campaign file is read lazily,
    or whole into memory with ``in_memory`` (the file is then closed at
    once; a file opened twice in one process is best not closed under
    the other).  ``format`` (``"csv"``,
    ``"tdms"``, or any registered reader) and ``reader_options`` (e.g.
    ``block_bytes``) go to the log readers
    (:func:`loadshare.ingest.readers.read_log`).
    """
    import data_schema

    src = Path(path)
    if not src.exists():
        raise InputError("no such file or folder", file=src)
    if src.is_dir():
        if cache is not None:
            nc = Path(cache)
            if not nc.exists() or nc.stat().st_mtime < _newest_input(src, nc):
                _ingest(src, nc, format, reader_options)
            return Campaign(_loaded(nc), src, None) if in_memory else Campaign(data_schema.open_campaign(nc), src, nc)
        with tempfile.TemporaryDirectory(prefix="loadshare-") as tmp:
            nc = Path(tmp) / "campaign.nc"
            _ingest(src, nc, format, reader_options)
            tree = _loaded(nc)
        return Campaign(tree, src, None)
    if format is not None or reader_options:
        raise InputError("format and reader options apply to raw campaign folders, not to a campaign file", file=src)
    try:
        if in_memory:
            return Campaign(_loaded(src), src, None)
        tree = data_schema.open_campaign(src)
    except (OSError, ValueError) as exc:
        raise InputError(f"not a readable campaign netCDF file ({exc})", file=src) from None
    return Campaign(tree, src, src)


@contextlib.contextmanager
def opened(campaign: CampaignLike) -> Iterator[Campaign]:
    """``campaign`` as an opened :class:`Campaign`; one opened here is closed afterwards."""
    if isinstance(campaign, Campaign):
        yield campaign
    elif isinstance(campaign, xr.DataTree):
        yield Campaign(campaign)
    elif isinstance(campaign, (str, os.PathLike)):
        with open(campaign) as c:
            yield c
    else:
        raise InputError(f"expected a campaign path, a loadshare.Campaign or a DataTree, got {type(campaign).__name__}")


def _campaign_id(c: Campaign) -> str:
    return str(c.tree.attrs.get("campaign_id", c.source.name if c.source else ""))


def _config(cls, config: dict[str, Any], what: str):
    fields = {f.name for f in dataclasses.fields(cls)}
    bad = sorted(set(config) - fields)
    if bad:
        raise InputError(f"unknown {what} setting(s) {', '.join(bad)} (known: {', '.join(sorted(fields))})",
                         key=bad[0])
    return cls(**config)


# --------------------------------------------------------------------- passages
@dataclass(frozen=True)
class Passages(ResultMixin):
    """The train passages of a campaign (:class:`loadshare.passages.Passage`, SI units)."""

    campaign: str
    passages: tuple

    def __len__(self) -> int:
        return len(self.passages)

    def __iter__(self):
        return iter(self.passages)

    def __getitem__(self, i):
        return self.passages[i]

    def summary(self) -> pd.DataFrame:
        """One row per passage (window, direction, speed, consist, match)."""
        from loadshare.passages.finder import passages_table

        return passages_table(list(self.passages))

    def to_dict(self) -> dict[str, Any]:
        rows = self.summary().reset_index().to_dict(orient="records")
        for r, p in zip(rows, self.passages):
            r["axle_load_N"] = [float(v) for v in p.axle_load_N]
            r["axle_time_s"] = {s: [float(v) for v in p.axle_time_s[:, k]] for k, s in enumerate(p.sleepers)}
        return plain({"campaign": self.campaign, "passages": rows})

    def to_dataframe(self) -> pd.DataFrame:
        """Speed per passage; load and speed per axle; time per axle and sleeper."""
        rows = []
        for p in self.passages:
            rows.append(tidy_row("speed", p.speed_mps, "m s-1", passage=p.passage))
            rows.append(tidy_row("direction", p.direction, "1", passage=p.passage))
            v = p.axle_speeds()
            for a in range(p.layout.n_axles):
                rows.append(tidy_row("axle_load", p.axle_load_N[a], "N", passage=p.passage, axle=a))
                rows.append(tidy_row("axle_speed", v[a], "m s-1", passage=p.passage, axle=a))
                for k, s in enumerate(p.sleepers):
                    rows.append(tidy_row("axle_time", p.axle_time_s[a, k], "s", passage=p.passage, axle=a,
                                         sleeper=str(s)))
        return tidy_frame(rows)

    def to_xarray(self) -> xr.Dataset:
        """The campaign's ``/passages`` group for these passages."""
        from loadshare.passages.finder import passages_dataset

        return passages_dataset(list(self.passages))


def find_passages(campaign: CampaignLike, *, stored: bool = True, **options: Any) -> Passages:
    """The campaign's train passages.

    Those stored in the campaign (an opened folder has them) unless
    ``stored=False`` or finder ``options`` are given
    (:func:`loadshare.passages.find_passages`: ``speed_tolerance_kmh``, ...),
    then found from the data now.
    """
    from loadshare.passages.finder import find_passages as _find, passages_from_tree

    with opened(campaign) as c:
        ps = passages_from_tree(c.tree) if stored and not options else None
        if ps is None:
            ps = _find(c.tree, **options)
        return Passages(_campaign_id(c), tuple(ps))


# --------------------------------------------------------------------- sharing
_BLOCK_ESTIMATES = (("", "influence_line"), ("paper", "paper"), ("direct", "direct"))


@dataclass(frozen=True)
class Sharing(ResultMixin):
    """Sleeper load-sharing ratios of a campaign with their intervals, the
    rail-seat check and the track models; ``result`` is the full
    :class:`~loadshare.sharing.campaign_sharing.ShareResult` (for figures)."""

    campaign: str
    result: Any

    @property
    def single(self) -> dict:
        return self.result.single

    @property
    def dual(self) -> dict:
        return self.result.dual

    @property
    def models(self) -> dict:
        return self.result.models

    def to_dict(self) -> dict[str, Any]:
        """The documented JSON of ``loadshare share --json``, with the campaign and the chain."""
        out = {"campaign": self.campaign, **self.result.to_json()}
        if self.result.chain is not None:
            out["chain"] = self.result.chain.describe()
        return plain(out)

    def to_dataframe(self) -> pd.DataFrame:
        """Ratios and their 95 % bounds per sleeper (by estimate), fitted axle
        loads per passage and axle, the rail-seat check per sleeper."""
        rows = []
        for case in ("single", "dual"):
            top = getattr(self.result, case)
            for sub, estimate in _BLOCK_ESTIMATES:
                blk = top.get(sub) if sub else top
                if not blk or "ratio_pct" not in blk:
                    continue
                for s, r, (lo, hi) in zip(blk["sleepers"], blk["ratio_pct"], blk["ci95_pct"]):
                    for q, v in (("ratio", r), ("ratio_ci95_low", lo), ("ratio_ci95_high", hi)):
                        rows.append(tidy_row(f"{case}_{q}", v, "%", sleeper=s, estimate=estimate))
        line = self.result.influence
        for p, loads in zip(self.result.passages, getattr(line, "loads_N", [])):
            for a, q in enumerate(np.asarray(loads, float)):
                rows.append(tidy_row("axle_load", q, "N", passage=p.passage, axle=a, estimate="influence_line"))
        for rs in self.result.rail_seat:
            for q in ("share_direct_pct", "share_from_displacement_pct", "difference_pct"):
                rows.append(tidy_row(f"rail_seat_{q[:-4]}", rs[q], "%", sleeper=rs["sleeper"],
                                     estimate=f"channel {rs['channel']}"))
        return tidy_frame(rows)

    def to_xarray(self) -> xr.Dataset:
        """Ratios on sleeper dimensions (``sleeper_single``, ``sleeper_dual``)
        with their bounds, and the influence line ``g(xi)`` [m per N]."""
        ds = xr.Dataset()
        for case in ("single", "dual"):
            blk = getattr(self.result, case)
            if "ratio_pct" not in blk:
                continue
            dim = f"sleeper_{case}"
            ds = ds.assign_coords({dim: (dim, list(blk["sleepers"]))})
            ds[f"{case}_x_m"] = (dim, np.asarray(blk["x_m"]), {"units": "m", "long_name": "offset from the loaded sleeper"})
            ds[f"{case}_ratio_pct"] = (dim, np.asarray(blk["ratio_pct"]),
                                       {"units": "percent", "long_name": f"{case} axle sharing ratio",
                                        "method": blk.get("method", ""), "reduced": blk.get("reduced", "")})
            ci = np.asarray(blk["ci95_pct"], float)
            ds[f"{case}_ci95_low_pct"] = (dim, ci[:, 0], {"units": "percent"})
            ds[f"{case}_ci95_high_pct"] = (dim, ci[:, 1], {"units": "percent"})
        line = self.result.influence
        if line is not None:
            ds = ds.assign_coords(xi_m=("xi_m", np.asarray(line.nodes_m), {"units": "m"}))
            ds["influence_m_per_N"] = ("xi_m", np.asarray(line.g),
                                       {"units": "m N-1", "long_name": "sleeper displacement per unit axle load"})
        ds.attrs["campaign"] = self.campaign
        return ds


_STEP_KEYS = ("zero_filter", "influence", "ratios", "rail_seat", "models")


def share(campaign: CampaignLike, *, passages: Sequence[Any] | Passages | None = None,
          estimators: Sequence[Any] | dict | None = None,
          zero_filter: str | Callable = "default", influence: str | Callable = "default",
          ratios: str | Callable = "default", rail_seat: str | Callable = "default",
          models: str | Callable = "default", **config: Any) -> Sharing:
    """Sleeper load-sharing ratios (the paper's Section 3) with bootstrap intervals.

    ``config``: fields of :class:`~loadshare.sharing.ShareConfig`
    (``lowpass_hz``, ``n_boot``, ``threshold_pct``, ``seed`` ...).  The
    steps (``zero_filter``, ``influence``, ``ratios``, ``rail_seat``,
    ``models``) may each be replaced by a registered name or a callable
    (:mod:`loadshare.sharing.chain`); ``estimators`` replaces the models
    step's track models (a list, or ``{key: estimator}``).  ``passages``
    restricts the analysis to those passages.
    """
    from loadshare.sharing.campaign_sharing import ShareConfig, compute_sharing
    from loadshare.sharing.chain import ShareChain

    cfg = _config(ShareConfig, config, "sharing")
    chain = ShareChain(zero_filter=zero_filter, influence=influence, ratios=ratios, rail_seat=rail_seat,
                       models=models, estimators=None if estimators is None else
                       (dict(estimators) if isinstance(estimators, dict) else tuple(estimators)))
    ps = list(passages.passages if isinstance(passages, Passages) else passages) if passages is not None else None
    with opened(campaign) as c:
        return Sharing(_campaign_id(c), compute_sharing(c.tree, cfg, passages=ps, chain=chain))


# --------------------------------------------------------------------- loop
@dataclass(frozen=True)
class LoopOutcome(ResultMixin):
    """What the residual loop found; ``result`` is the full
    :class:`~loadshare.loop.LoopResult` (for the loop's report)."""

    campaign: str
    result: Any

    @property
    def verdict(self) -> str:
        return self.result.verdict()

    def to_dict(self) -> dict[str, Any]:
        """The JSON of ``loadshare loop --json``."""
        return plain(self.result.to_json())

    def to_dataframe(self) -> pd.DataFrame:
        """RMSE per sleeper before and after; each accepted effect's parameters at its place."""
        j = self.to_dict()
        rows = []
        for when in ("before", "after"):
            for s, v in (j.get(f"per_sleeper_rmse_{when}_mm") or {}).items():
                rows.append(tidy_row(f"rmse_{when}", v, "mm", sleeper=str(s)))
        for step in j["accepted"]:
            where = step["where"]
            for k, v in step["params"].items():
                if isinstance(v, (int, float)) or v is None:
                    rows.append(tidy_row(f"{step['effect']}.{k}", v, k.rsplit("_", 1)[-1] if "_" in k else "",
                                         sleeper=where.get("sleeper"), estimate="loop"))
        for k, v in j["baseline"].items():
            if isinstance(v, (int, float)):
                rows.append(tidy_row(f"baseline.{k}", v, "", estimate="loop"))
        return tidy_frame(rows)


def loop(campaign: CampaignLike, **config: Any) -> LoopOutcome:
    """The residual loop: the baseline track model, then the effects the
    data justify (:mod:`loadshare.loop`).

    ``config``: fields of :class:`~loadshare.loop.LoopSettings`
    (``rate_hz``, ``bic_threshold``, ``effects`` (names of registered
    effects) ...).
    """
    from loadshare.loop import LoopSettings, run_loop
    from loadshare.loop.effects import effect_names

    st = _config(LoopSettings, config, "loop")
    if st.effects is not None:
        names = tuple([st.effects] if isinstance(st.effects, str) else st.effects)
        bad = [n for n in names if n not in effect_names()]
        if bad:
            raise InputError(f"unknown effect(s) {', '.join(bad)} (known: {', '.join(effect_names())})", key="effects")
        st.effects = names
    with opened(campaign) as c:
        return LoopOutcome(_campaign_id(c), run_loop(c.tree, st))


# --------------------------------------------------------------------- report
@dataclass(frozen=True)
class ReportFiles(ResultMixin):
    """The files a report wrote."""

    html: Path
    pdf: Path | None = None

    def to_dict(self) -> dict[str, Any]:
        return {"html": str(self.html), "pdf": None if self.pdf is None else str(self.pdf)}

    def to_dataframe(self) -> pd.DataFrame:
        return tidy_frame([])


def report(campaign: CampaignLike, output: str | os.PathLike = "report.html", *,
           pdf: str | os.PathLike | None = None, sharing: Sharing | None = None, **config: Any) -> ReportFiles:
    """The campaign's HTML report (and with ``pdf`` the PDF), from ``sharing``
    or from :func:`share` run now with ``config``."""
    from loadshare.report.html import write_report

    with opened(campaign) as c:
        res = (sharing if sharing is not None else share(c, **config)).result
        write_report(output, c.tree, res)
        if pdf is not None:
            from loadshare.report.pdf import write_pdf

            write_pdf(pdf, c.tree, res)
    return ReportFiles(Path(output), None if pdf is None else Path(pdf))

