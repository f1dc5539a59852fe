"""``loadshare batch CAMPAIGN... -o RESULTS_DIR [--scheduler ADDRESS] [--workers N]``

Each campaign is one task on a ``dask.distributed`` cluster: a local one
by default (worker processes with one thread each, since the numba
kernels and BLAS already use the cores), or an existing one given by
``--scheduler`` (its workers must see the campaign and results paths).
Exit code 0 when every campaign is done, 1 when any failed (the others are
still done, and the failures listed in the index with their error).
"""
from __future__ import annotations

import sys
from pathlib import Path

from loadshare.errors import InputError


def add_arguments(p):
    p.add_argument("campaigns", nargs="+", type=Path, help="campaign folders (field format) or campaign .nc files")
    p.add_argument("-o", "--output", type=Path, required=True, metavar="RESULTS_DIR",
                   help="results folder: one subfolder per campaign, table.csv, table.nc, index.html")
    p.add_argument("--scheduler", metavar="ADDRESS", help="address of a running dask scheduler (tcp://host:8786)")
    p.add_argument("--workers", type=int, default=None,
                   help="worker processes of the local cluster (default: one per core)")
    p.add_argument("--threshold", type=float, default=5.0, help="main-sleeper threshold in %% (default 5)")
    p.add_argument("--n-boot", type=int, default=1000, help="bootstrap resamples over passages (default 1000)")
    p.add_argument("--lowpass", type=float, default=40.0, help="zero-phase low-pass cutoff in Hz; 0 disables")
    p.add_argument("--seed", type=int, default=0, help="bootstrap seed (default 0)")
    p.add_argument("--no-loop", action="store_true", help="skip the residual loop")
    p.add_argument("--loop-rate", type=float, default=100.0, help="analysis rate of the loop in Hz (default 100)")


def settings_from_args(args):
    from loadshare.batch.tasks import BatchSettings

    return BatchSettings(n_boot=args.n_boot, threshold_pct=args.threshold, lowpass_hz=args.lowpass or None,
                         seed=args.seed, loop=not args.no_loop, loop_rate_hz=args.loop_rate)


def dashboard_link(client):
    """The dashboard's address, or None when the scheduler serves none (bokeh missing)."""
    try:
        if "dashboard" not in client.scheduler_info().get("services", {}):
            return None
        return client.dashboard_link
    except Exception:
        return None


def start_client(scheduler=None, workers=None, processes=True):
    """A client of the cluster at ``scheduler``, or of a new local cluster."""
    import logging

    from distributed import Client, LocalCluster

    if scheduler:
        try:
            return Client(scheduler, timeout="20s")
        except (OSError, TimeoutError) as exc:
            raise InputError(f"cannot reach the dask scheduler ({exc})", key="--scheduler") from None
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=processes,
                           silence_logs=logging.ERROR, dashboard_address=":0")
    return Client(cluster)


def run(args):
    from loadshare.batch.runner import run_batch

    if args.workers is not None and args.workers < 1:
        raise InputError(f"{args.workers} workers: at least one is needed", key="--workers")
    if args.output.exists() and not args.output.is_dir():
        raise InputError("results folder is a file", file=args.output)
    settings = settings_from_args(args)
    client = start_client(args.scheduler, args.workers)
    try:
        link = dashboard_link(client)
        n = len(client.scheduler_info().get("workers", {}))
        print(f"loadshare: batch of {len(args.campaigns)} campaign(s) on {n} worker(s)"
              + (f"; dashboard {link}" if link else ""), file=sys.stderr, flush=True)
        results = run_batch(args.campaigns, args.output, client, settings)
    finally:
        cluster = getattr(client, "cluster", None)
        client.close()
        if cluster is not None and not args.scheduler:
            cluster.close()
    done = sum(r.get("status") == "done" for r in results)
    print(f"{done} of {len(results)} campaign(s) done; wrote {args.output}/index.html, table.csv, table.nc")
    return 0 if done == len(results) else 1
