"""``loadshare compare A.nc B.nc``: the paper's "Difference" rows (B - A)."""
from __future__ import annotations


def add_arguments(p):
    p.add_argument("a", help="first campaign (e.g. the clean section): netCDF or folder")
    p.add_argument("b", help="second campaign (e.g. the sandy section): netCDF or folder")
    p.add_argument("--json", metavar="OUT.json", help="write both results and their differences as JSON to this file; '-' writes it to "
                        "standard output")
    p.add_argument("--n-boot", type=int, default=1000, help="bootstrap resamples over passages for the intervals (default 1000)")


def run(args):
    from loadshare.commands._output import Outputs
    from loadshare.ingest.campaign_file import opened_campaign
    from loadshare.sharing.campaign_sharing import ShareConfig, compare, compute_sharing
    from loadshare.report.summary import print_compare

    cfg = ShareConfig(n_boot=args.n_boot)
    with Outputs(json=args.json) as out:
        results = []
        for path in (args.a, args.b):
            with opened_campaign(path) as tree:
                results.append(compute_sharing(tree, cfg))
        diff = compare(results[0], results[1])
        js = {"a": results[0].to_json(), "b": results[1].to_json(), "difference": diff}
        print_compare(js, args.a, args.b)
        if args.json:
            out.json(args.json, js)
    return 0
