"""One campaign -> one result, the unit of work of ``loadshare batch``.

:func:`run_campaign` runs on a worker: ingest (a folder only), passages,
sharing ratios, residual loop, report.  It never raises for a bad
campaign: the error becomes the result (``status = "failed"`` and the
one-line message), so one campaign cannot stop the others.  Every file is
written atomically into ``RESULTS_DIR/<name>/``, and ``result.json`` last,
so a campaign interrupted half way is simply not done.
"""
from __future__ import annotations

import hashlib
import json
import threading
import time
import traceback
import warnings
from dataclasses import asdict, dataclass
from pathlib import Path

from loadshare import __version__
from loadshare.errors import InputError

RESULT_FILE = "result.json"
_READ_BLOCK = 1 << 20


@dataclass
class BatchSettings:
    """The analysis choices shared by every campaign of a batch (part of the fingerprint)."""

    n_boot: int = 1000
    threshold_pct: float = 5.0
    lowpass_hz: float | None = 40.0
    seed: int = 0
    loop: bool = True
    loop_rate_hz: float = 100.0
    bic_threshold: float = 10.0

    def share_config(self):
        from loadshare.sharing.campaign_sharing import ShareConfig

        return ShareConfig(lowpass_hz=self.lowpass_hz or None, threshold_pct=self.threshold_pct,
                           n_boot=self.n_boot, seed=self.seed)


def _sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(_READ_BLOCK), b""):
            h.update(block)
    return h.hexdigest()


def input_digests(source) -> list[tuple[str, str]]:
    """``(relative path, sha256)`` of the raw inputs of a campaign.

    A folder: every file in it.  A campaign netCDF file: the raw files its
    ``/provenance`` lists (their sha256 at ingest), so re-finding passages
    in the file does not count as a change; a file without provenance is
    hashed itself.
    """
    source = Path(source)
    if source.is_dir():
        files = sorted(p for p in source.rglob("*") if p.is_file())
        return [(p.relative_to(source).as_posix(), _sha256_file(p)) for p in files]
    try:
        import xarray as xr

        with xr.open_dataset(source, group="provenance", engine="netcdf4") as prov:
            return sorted(zip((str(v) for v in prov["path"].values), (str(v) for v in prov["sha256"].values)))
    except (OSError, KeyError, ValueError):
        return [(source.name, _sha256_file(source))]


def fingerprint(source, settings: BatchSettings) -> str:
    """sha256 over the inputs' digests, the settings and the loadshare version."""
    h = hashlib.sha256()
    for rel, sha in input_digests(source):
        h.update(f"{rel}\0{sha}\n".encode())
    h.update(json.dumps(asdict(settings), sort_keys=True).encode())
    h.update(__version__.encode())
    return h.hexdigest()


def previous_result(out_dir: Path) -> dict | None:
    try:
        return json.loads((Path(out_dir) / RESULT_FILE).read_text())
    except (OSError, ValueError):
        return None


def is_done(out_dir: Path, fp: str) -> bool:
    """Done before, and with the same inputs and settings."""
    prev = previous_result(out_dir)
    return bool(prev) and prev.get("status") == "done" and prev.get("fingerprint") == fp


def one_line_error(exc: BaseException) -> str:
    if isinstance(exc, InputError):
        return exc.one_line()
    text = " ".join(str(exc).split()) or "no message"
    return f"{type(exc).__name__}: {text}"


def run_campaign(source, out_dir, name: str, settings: BatchSettings, fp: str | None = None) -> dict:
    """Analyse one campaign into ``out_dir``; returns (and writes) its result dict."""
    from loadshare.atomic import write_json

    source, out_dir = Path(source), Path(out_dir)
    t0 = time.perf_counter()
    result = {"campaign": name, "source": str(source), "fingerprint": fp, "loadshare_version": __version__}
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            if not source.exists():
                raise InputError("no such file or folder", file=source)
            out_dir.mkdir(parents=True, exist_ok=True)
            if fp is None:
                result["fingerprint"] = fingerprint(source, settings)
            result.update(_analyse(source, out_dir, settings))
            result["status"] = "done"
        except Exception as exc:  # a bad campaign is a result, not the end of the batch
            result.update(status="failed", error=one_line_error(exc),
                          traceback="".join(traceback.format_exception(exc)))
    result["warnings"] = sorted({str(w.message) for w in caught})
    result["elapsed_s"] = round(time.perf_counter() - t0, 3)
    write_json(out_dir / RESULT_FILE, result)
    return result


#: HDF5 (under netCDF4) is not thread-safe: campaigns that share a process (a
#: cluster of threaded workers) run one at a time; worker processes each have their own
_HDF5 = threading.Lock()


def campaign_task(source, out_dir, name: str, settings: BatchSettings) -> dict:
    """The task of one campaign: its previous result when done with unchanged inputs
    and settings (``skipped = True``), else :func:`run_campaign`."""
    with _HDF5:
        try:
            fp = fingerprint(source, settings)
        except OSError:
            fp = None  # unreadable input: run_campaign records the error
        if fp is not None and is_done(out_dir, fp):
            prev = previous_result(out_dir)
            prev["skipped"] = True
            return prev
        return run_campaign(source, out_dir, name, settings, fp)


def _analyse(source: Path, out_dir: Path, st: BatchSettings) -> dict:
    import data_schema

    from loadshare.atomic import write_json
    from loadshare.passages.finder import get_passages
    from loadshare.report.html import write_report
    from loadshare.sharing.campaign_sharing import compute_sharing

    if source.is_dir():
        from loadshare.ingest.campaign_writer import ingest_campaign
        from loadshare.passages.finder import annotate

        nc = out_dir / "campaign.nc"
        ingest_campaign(source, nc, progress=False)
        annotate(nc)
    else:
        nc = source
    try:
        tree = data_schema.open_campaign(nc, time_index=False)
    except data_schema.CampaignFileError as exc:
        raise InputError(str(exc).split(": ", 1)[-1], file=nc) from None
    try:
        passages = get_passages(tree)  # found once, for the sharing and the loop alike
        share = compute_sharing(tree, st.share_config(), passages=passages)
        share_json = share.to_json()
        write_json(out_dir / "share.json", share_json)
        out = {"share": {k: share_json[k] for k in ("single", "dual", "n_passages")}, "files": ["share.json"]}
        extra = []
        if st.loop:
            from loadshare.loop import LoopSettings, run_loop
            from loadshare.loop.data import from_tree
            from loadshare.report.loop_html import html_section

            ls = LoopSettings(rate_hz=st.loop_rate_hz, bic_threshold=st.bic_threshold)
            lr = run_loop(from_tree(tree, rate_hz=ls.rate_hz, passages=passages), ls)
            lj = lr.to_json()
            write_json(out_dir / "loop.json", lj)
            out["loop"] = {k: lj[k] for k in ("rmse_before_mm", "rmse_after_mm", "per_sleeper_rmse_before_mm",
                                              "per_sleeper_rmse_after_mm", "accepted", "verdict")}
            out["files"].append("loop.json")
            extra.append(html_section(lr))
        write_report(out_dir / "report.html", tree, share, extra)
        out["files"].append("report.html")
        out["report"] = "report.html"
    finally:
        tree.close()
    if source.is_dir():
        out["files"].append("campaign.nc")
    return out
