"""Submit every campaign of a batch to a ``dask.distributed`` client and combine the results."""
from __future__ import annotations

import re
import sys
import time
from pathlib import Path

from loadshare.batch.index import write_index
from loadshare.batch.table import tidy_table, write_table
from loadshare.batch.tasks import BatchSettings, campaign_task


def campaign_names(sources) -> list[str]:
    """A results-folder name per campaign: the folder name or the file's stem, made unique."""
    names, seen = [], {}
    for src in sources:
        p = Path(src)
        base = re.sub(r"[^A-Za-z0-9._-]+", "_", (p.stem if p.suffix.lower() == ".nc" else p.name) or "campaign")
        k = seen.get(base, 0) + 1
        seen[base] = k
        names.append(base if k == 1 else f"{base}-{k}")
    return names


def _say(msg):
    print(msg, file=sys.stderr, flush=True)


def run_batch(sources, results_dir, client, settings: BatchSettings | None = None, say=_say) -> list[dict]:
    """One task per campaign on ``client``; the table and the index once all are back.

    Returns the result dicts in the order of ``sources``.  Progress goes to
    ``say`` as each campaign finishes, in the order they finish.
    """
    from distributed import as_completed

    settings = settings or BatchSettings()
    results_dir = Path(results_dir).resolve()
    results_dir.mkdir(parents=True, exist_ok=True)
    names = campaign_names(sources)
    futures = {}
    for src, name in zip(sources, names):
        fut = client.submit(campaign_task, str(Path(src).resolve()), str(results_dir / name), name, settings,
                            key=f"campaign-{name}-{time.time_ns()}", pure=False)
        futures[fut] = name
    results = {}
    t0 = time.perf_counter()
    for k, fut in enumerate(as_completed(futures), start=1):
        name = futures[fut]
        try:
            res = fut.result()
        except Exception as exc:  # the worker itself died: still one campaign's failure
            from loadshare.batch.tasks import one_line_error

            res = {"campaign": name, "status": "failed", "error": one_line_error(exc)}
        results[name] = res
        if res.get("skipped"):
            what = "skipped (done, inputs unchanged)"
        elif res.get("status") == "done":
            what = f"done in {res.get('elapsed_s', 0):.1f} s"
        else:
            what = f"failed: {res.get('error')}"
        say(f"loadshare: batch [{k}/{len(futures)}] {name}: {what} ({time.perf_counter() - t0:.0f} s)")
    ordered = [results[n] for n in names]
    write_table(tidy_table(ordered), results_dir / "table")
    write_index(results_dir / "index.html", ordered)
    return ordered
