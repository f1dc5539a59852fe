"""``loadshare share campaign.nc --json out.json``"""
from __future__ import annotations


def add_arguments(p):
    p.add_argument("campaign", help="campaign netCDF file (from `loadshare ingest`) or a campaign folder")
    p.add_argument("--json", metavar="OUT.json",
                   help="write the documented JSON result to this file; '-' writes it to standard output "
                        "(the summary then goes to standard error)")
    add_config_arguments(p)


def add_config_arguments(p):
    """The options of the sharing analysis, shared by ``share`` and ``report``."""
    p.add_argument("--threshold", type=float, default=5.0,
                   help="a sleeper carrying at least this share (%%) counts as a main sleeper in the reduced "
                        "ratio (default 5)")
    p.add_argument("--n-boot", type=int, default=1000, help="bootstrap resamples over passages (default 1000)")
    p.add_argument("--lowpass", type=float, default=40.0,
                   help="zero-phase low-pass cutoff in Hz before sampling; 0 disables (default 40)")
    p.add_argument("--seed", type=int, default=0,
                   help="seed of the bootstrap resampling, for reproducible intervals (default 0)")


def config_from_args(args):
    from loadshare.sharing.campaign_sharing import ShareConfig

    return ShareConfig(lowpass_hz=args.lowpass or None, threshold_pct=args.threshold,
                       n_boot=args.n_boot, seed=args.seed)


def run(args):
    from loadshare.commands._output import Outputs
    from loadshare.ingest.campaign_file import opened_campaign
    from loadshare.sharing.campaign_sharing import compute_sharing
    from loadshare.report.summary import print_share

    with Outputs(json=args.json) as out:
        with opened_campaign(args.campaign) as tree:
            res = compute_sharing(tree, config_from_args(args))
        js = res.to_json()
        print_share(js)
        if args.json:
            out.json(args.json, js)
    return 0
