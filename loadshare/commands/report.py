"""``loadshare report CAMPAIGN(.nc or folder) -o report.html [--pdf report.pdf]``"""
from __future__ import annotations

from loadshare.commands.share import add_config_arguments, config_from_args


def add_arguments(p):
    p.add_argument("campaign", help="campaign netCDF file or raw campaign folder")
    p.add_argument("-o", "--output", default="report.html",
                   help="HTML file to write; '-' writes the page to standard output (default report.html)")
    p.add_argument("--pdf", metavar="OUT.pdf",
                   help="also write the report as a PDF (title page, figures with their tables and captions); "
                        "'-' writes it to standard output")
    add_config_arguments(p)


def run(args):
    from loadshare.commands._output import Outputs
    from loadshare.ingest.campaign_file import opened_campaign
    from loadshare.report.html import build_report
    from loadshare.sharing.campaign_sharing import compute_sharing

    with Outputs(output=args.output, pdf=args.pdf) as out:
        with opened_campaign(args.campaign) as tree:
            res = compute_sharing(tree, config_from_args(args))
            out.text(args.output, build_report(tree, res))
            if args.pdf:
                from loadshare.report.pdf import write_pdf

                out.file(args.pdf, lambda path: write_pdf(path, tree, res), suffix=".pdf")
    return 0
