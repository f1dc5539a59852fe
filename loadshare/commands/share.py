"""``loadshare share campaign.nc --json out.json``"""
from __future__ import annotations

from pathlib import Path

from loadshare.errors import InputError


def add_arguments(p):
    p.add_argument("campaign", help="campaign netCDF file (from `loadshare ingest`) or a campaign folder")
    p.add_argument("--json", metavar="OUT.json", help="write the documented JSON result here")
    p.add_argument("--threshold", type=float, default=5.0, help="main-sleeper threshold in %% (default 5)")
    p.add_argument("--n-boot", type=int, default=1000, help="bootstrap resamples over passages (default 1000)")
    p.add_argument("--lowpass", type=float, default=40.0,
                   help="zero-phase low-pass cutoff in Hz before sampling; 0 disables (default 40)")
    p.add_argument("--seed", type=int, default=0, help="bootstrap seed (default 0)")


def config_from_args(args):
    from loadshare.sharing.campaign_sharing import ShareConfig

    return ShareConfig(lowpass_hz=args.lowpass or None, threshold_pct=args.threshold,
                       n_boot=args.n_boot, seed=args.seed)


def run(args):
    from loadshare.atomic import write_json
    from loadshare.ingest.campaign_file import opened_campaign
    from loadshare.sharing.campaign_sharing import compute_sharing
    from loadshare.report.summary import print_share

    with opened_campaign(args.campaign) as tree:
        res = compute_sharing(tree, config_from_args(args))
    print_share(res.to_json())
    if args.json:
        write_json(args.json, res.to_json())
        print(f"wrote {args.json}")
    return 0
