"""``loadshare loop campaign.nc [--json loop.json] [--report loop.html]``"""
from __future__ import annotations


def add_arguments(p):
    p.add_argument("campaign", help="campaign netCDF file (from `loadshare ingest`) or a campaign folder")
    p.add_argument("--json", metavar="OUT.json",
                   help="write the loop's JSON result (accepted effects, residuals, corrected ratios) to this "
                        "file; '-' writes it to standard output")
    p.add_argument("--report", metavar="OUT.html",
                   help="write the loop's HTML report to this file; '-' writes it to standard output")
    p.add_argument("--rate", type=float, default=100.0,
                   help="analysis rate in Hz (block-averaged from the logs; default 100)")
    p.add_argument("--effects", default=None,
                   help="comma-separated effect names to consider (default: the whole library)")
    p.add_argument("--bic-threshold", type=float, default=10.0,
                   help="decrease of the Bayesian information criterion an effect must bring to be accepted "
                        "(default 10)")


def run(args):
    from loadshare.ingest.campaign_file import opened_campaign
    from loadshare.errors import InputError
    from loadshare.commands._output import Outputs
    from loadshare.loop import LoopSettings, run_loop
    from loadshare.report.loop_html import page

    st = LoopSettings(rate_hz=args.rate, bic_threshold=args.bic_threshold)
    if args.effects:
        names = tuple(n.strip() for n in args.effects.split(",") if n.strip())
        from loadshare.loop.effects import LIBRARY_NAMES

        bad = [n for n in names if n not in LIBRARY_NAMES]
        if bad:
            raise InputError(f"unknown effect(s) {', '.join(bad)} (known: {', '.join(LIBRARY_NAMES)})",
                             key="--effects")
        st.effects = names
    with Outputs(json=args.json, report=args.report) as out:
        with opened_campaign(args.campaign) as tree:
            res = run_loop(tree, st)
        j = res.to_json()
        print(res.verdict())
        print(f"loop took {res.elapsed_s:.1f} s over {j['n_passages']} passages")
        if args.json:
            out.json(args.json, j)
        if args.report:
            out.text(args.report, page(res))
    return 0
