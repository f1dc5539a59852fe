"""``loadshare report CAMPAIGN(.nc or folder) -o report.html``"""
from __future__ import annotations

from loadshare.commands.share import config_from_args


def add_arguments(p):
    p.add_argument("campaign", help="campaign netCDF file or raw campaign folder")
    p.add_argument("-o", "--output", default="report.html", help="HTML file to write (default report.html)")
    p.add_argument("--pdf", metavar="OUT.pdf", help="also write the figures and tables as a PDF")
    p.add_argument("--threshold", type=float, default=5.0, help="main-sleeper threshold in %% (default 5)")
    p.add_argument("--n-boot", type=int, default=1000, help="bootstrap resamples over passages (default 1000)")
    p.add_argument("--lowpass", type=float, default=40.0, help="zero-phase low-pass cutoff in Hz; 0 disables")
    p.add_argument("--seed", type=int, default=0, help="bootstrap seed")


def run(args):
    from loadshare.ingest.campaign_file import opened_campaign
    from loadshare.report.html import write_report
    from loadshare.sharing.campaign_sharing import compute_sharing

    with opened_campaign(args.campaign) as tree:
        res = compute_sharing(tree, config_from_args(args))
        write_report(args.output, tree, res)
        if args.pdf:
            from loadshare.report.pdf import write_pdf

            write_pdf(args.pdf, tree, res)
    print(f"wrote {args.output}" + (f" and {args.pdf}" if args.pdf else ""))
    return 0
