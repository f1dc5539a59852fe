"""The report's figures and ratio tables as a multi-page PDF (matplotlib's PdfPages)."""
from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.backends.backend_pdf import PdfPages  # noqa: E402

from loadshare.report import figures as F  # noqa: E402
from loadshare.atomic import atomic_path  # noqa: E402


def _table_page(pdf, title, block):
    fig, ax = plt.subplots(figsize=(8.3, 2.2))
    ax.axis("off")
    ax.set_title(title, fontsize=10)
    cells = [[f"{r:.2f}" for r in block["ratio_pct"]],
             [f"[{c[0]:.1f}, {c[1]:.1f}]" for c in block["ci95_pct"]]]
    ax.table(cellText=cells, rowLabels=["ratio %", "95 % CI"], colLabels=[f"S{s}" for s in block["sleepers"]],
             loc="center")
    ax.text(0.0, -0.1, f"reduced: {block['reduced']}", transform=ax.transAxes)
    pdf.savefig(fig, bbox_inches="tight")
    plt.close(fig)


def write_pdf(path, tree, res):
    with atomic_path(path, suffix=".pdf") as tmp:
        with PdfPages(tmp) as pdf:
            for fig in (F.displacement_histories(res), F.influence_line(res), F.single_ratios(res)):
                pdf.savefig(fig, bbox_inches="tight")
                plt.close(fig)
            _table_page(pdf, "Single axle (Table 1 style)", res.single)
            if "ratio_pct" in res.dual:
                fig = F.dual_ratios(res)
                pdf.savefig(fig, bbox_inches="tight")
                plt.close(fig)
                _table_page(pdf, "Dual axle (Table 2 style)", res.dual)
    return path
