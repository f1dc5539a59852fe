"""Stage 7, report: an analysed campaign -> what a person reads.

Takes a campaign and its sharing result (and, where run, the loop and the
track models) and gives a self-contained HTML report
(:mod:`~loadshare.report.html`), a PDF (:mod:`~loadshare.report.pdf`),
matplotlib figures (:mod:`~loadshare.report.figures`; mm, %, g and kN at
this boundary) and terminal summaries (:mod:`~loadshare.report.summary`).
"""
from loadshare.report.html import build_report, write_report

__all__ = ["build_report", "write_report"]

from loadshare._callable import make_callable  # noqa: E402

make_callable(__name__)  # loadshare.report(campaign, ...) is loadshare.api.report
