"""Matplotlib figures of a sharing analysis (mm, %, g and kN at this boundary)."""
from __future__ import annotations

import base64
import io

import matplotlib

matplotlib.use("Agg")
import matplotlib.cm  # noqa: E402
import matplotlib.colors  # noqa: E402
import matplotlib.lines  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import loadshare.sharing  # noqa: E402,F401  (sharing first: models and sharing import each other)
from loadshare.models import paper_gaussian, winkler_deflection  # noqa: E402


def to_png_base64(fig) -> str:
    """Encode a figure as base64 PNG and close it."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    return base64.b64encode(buf.getvalue()).decode("ascii")


def _axes(ax, figsize):
    """A new figure and axes, or the figure of the axes given (a PDF page draws into its own)."""
    if ax is None:
        return plt.subplots(figsize=figsize)
    return ax.figure, ax


def displacement_histories(res, passage_index=-1, ax=None):
    """Sleeper displacement around the last axle above Sleeper 1 (like the paper's Figs. 7 and 9)."""
    d = res.data[passage_index]
    p = d.passage
    fig, ax = _axes(ax, (7.5, 3.6))
    t_last = p.axle_time_s[-1, 0]
    for k, lab in enumerate(p.sleepers):
        t, w = d.t[k], d.w[k]
        if t.size == 0:
            continue
        pos = p.direction * p.speed_mps * (t - t_last)  # last axle position past sleeper column 0 [m]
        m = (pos > -12) & (pos < 6)
        ax.plot(pos[m], 1e3 * w[m], lw=1, label=f"Sleeper {lab}")
    ax.axvline(0, color="k", lw=0.6, ls=":")
    ax.set_xlabel(f"position of the last axle past Sleeper {p.sleepers[0]} [m]")
    ax.set_ylabel("displacement [mm] (down +)")
    ax.set_title(f"Passage {p.passage}: {p.consist}, {p.speed_kmh:.1f} km/h, direction {p.direction:+d}")
    ax.legend(ncol=4, fontsize=7)
    ax.grid(alpha=0.3)
    return fig


def _bars(ax, block, color, label):
    x = np.arange(len(block["sleepers"]))
    r = np.array(block["ratio_pct"], dtype=float)
    ci = np.array(block["ci95_pct"], dtype=float)
    ax.bar(x, r, color=color, alpha=0.75, label=label)
    ax.errorbar(x, r, yerr=[r - ci[:, 0], ci[:, 1] - r], fmt="none", ecolor="k", capsize=3, lw=1)
    ax.set_xticks(x, [f"S{lab}" for lab in block["sleepers"]])
    return x


def single_ratios(res, ax=None):
    """Single-axle ratios with 95 % intervals and the fitted Eq. 1 and Eq. 3 (paper's Fig. 8)."""
    js = res.single
    fig, ax = _axes(ax, (6, 3.6))
    x = _bars(ax, js, "tab:blue", "every axle (influence line)")
    if "paper" in js:
        ax.plot(x, js["paper"]["ratio_pct"], "o", color="tab:red", label="paper's procedure")
    xm = np.asarray(js["x_m"])
    xx = np.linspace(xm.min(), xm.max(), 200)
    to_idx = np.interp(xx, xm, x)
    m1 = res.models.get("eq1_single")
    if m1 and np.isfinite(m1.get("sigma_m", np.nan)):
        # Eq. 1 is discrete; draw it through the sleepers as a curve of the same normalisation
        scale = 100.0 / np.exp(-xm ** 2 / (2 * m1["sigma_m"] ** 2)).sum()
        ax.plot(to_idx, scale * np.exp(-xx ** 2 / (2 * m1["sigma_m"] ** 2)), "k-", lw=1,
                label=f"Eq. 1, sigma = {m1['sigma_m']:.3f} m")
    m3 = res.models.get("eq3_single")
    if m3 and "a" in m3:
        ax.plot(to_idx, paper_gaussian(xx, m3["a"], m3["b_m"], m3["x0_m"], m3["c_pct"]), "g--", lw=1,
                label="Eq. 3")
    return _finish_ratios(fig, ax, "load sharing ratio [%]",
                          f"Single axle: {js['reduced']} ({', '.join(js['reduced_sleepers'])})")


def _finish_ratios(fig, ax, ylabel, title):
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.legend(fontsize=7, loc="upper right")
    ax.grid(alpha=0.3, axis="y")
    return fig


def dual_ratios(res, ax=None):
    """Dual-axle ratios with 95 % intervals (paper's Fig. 10)."""
    js = res.dual
    fig, ax = _axes(ax, (7, 3.6))
    x = _bars(ax, js, "tab:orange", "bogie superposed (influence line)")
    for key, mk, col in (("paper", "o", "tab:red"), ("direct", "s", "tab:purple")):
        if key in js:
            ax.plot(x, js[key]["ratio_pct"], mk, color=col, label=js[key]["method"], ms=5)
    # headroom above the bars for the legend, which would otherwise cover them
    ax.set_ylim(0, 1.5 * np.nanmax(np.asarray(js["ci95_pct"], dtype=float)))
    return _finish_ratios(fig, ax, "load sharing ratio [%] (200 % total)", f"Dual axle: {js['reduced']}")


def influence_line(res, ax=None):
    """The deconvolved influence line per 100 kN of axle load, with the Winkler fit."""
    line = res.influence
    fig, ax = _axes(ax, (6, 3.2))
    ax.plot(line.nodes_m, 1e3 * 1e5 * line.g, "b-", label="deconvolved from all axles")
    w = res.models.get("winkler")
    if w:
        # one rail carries half of the axle
        z = winkler_deflection(line.nodes_m, Q=0.5e5, u=w["u_N_m2"], EI=w["EI_Nm2"])
        ax.plot(line.nodes_m, 1e3 * z, "k--", lw=1, label=f"Winkler, u = {w['u_N_m2'] / 1e6:.0f} kN/mm per m")
    ax.set_xlabel("distance of the sleeper behind the axle [m]")
    ax.set_ylabel("displacement per 100 kN [mm]")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    return fig


#: line styles that tell the channels of a per-wheel plot apart when colour tells the passages
_CHANNEL_STYLES = ("-", "--", ":", "-.")


def per_wheel_peaks(df, title, ax=None):
    """Per-wheel peaks of every passage (paper's Fig. 16b for acceleration, Fig. 15 for load).

    Up to 8 lines each get a legend entry. Beyond that a legend of one entry
    per line would hide the plot, so colour tells the passage (with a colour
    bar naming them) and the line style and marker the channel (a legend of
    the channels only).
    """
    fig, ax = _axes(ax, (7, 3.2))
    groups = list(df.groupby(["passage", "channel"], sort=False))
    ax.set_xlabel("axle (wheel) number in the train")
    ax.set_ylabel(f"peak [{df.attrs.get('unit', '')}]")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    if len(groups) <= 8:
        for (pid, ch), g in groups:
            ax.plot(g["axle"] + 1, g["peak"], ".-", lw=0.6, ms=3, label=f"{pid} {ch}")
        ax.legend(fontsize=6, ncol=2 if len(groups) > 4 else 1, loc="best")
        return fig
    passages = list(dict.fromkeys(pid for (pid, _), _ in groups))
    channels = list(dict.fromkeys(ch for (_, ch), _ in groups))
    cmap = plt.get_cmap("viridis", len(passages))
    markers = ".^sv"
    for (pid, ch), g in groups:
        k = channels.index(ch)
        ax.plot(g["axle"] + 1, g["peak"], ls=_CHANNEL_STYLES[k % len(_CHANNEL_STYLES)],
                marker=markers[k % len(markers)], lw=0.7, ms=3, color=cmap(passages.index(pid)))
    handles = [matplotlib.lines.Line2D([], [], color="0.3", ls=_CHANNEL_STYLES[k % len(_CHANNEL_STYLES)],
                                       marker=markers[k % len(markers)], ms=3, label=ch)
               for k, ch in enumerate(channels)]
    ax.legend(handles=handles, title="channel", fontsize=6, title_fontsize=6, loc="best")
    sm = matplotlib.cm.ScalarMappable(cmap=cmap, norm=matplotlib.colors.Normalize(-0.5, len(passages) - 0.5))
    cb = fig.colorbar(sm, ax=ax, pad=0.01, fraction=0.04)
    step = max(1, len(passages) // 12)
    cb.set_ticks(range(0, len(passages), step), labels=passages[::step], fontsize=6)
    cb.set_label("passage", fontsize=7)
    return fig


def signal_history(tree, channel, p, unit_scale, unit, ax=None):
    """One channel over one passage (e.g. rail-seat load, the paper's Fig. 15)."""
    from loadshare.passages.sleepers import window

    t, y = window(tree, channel, p.t_start_s, p.t_end_s)
    fig, ax = _axes(ax, (7, 3))
    ax.plot(t - t[0], y * unit_scale, lw=0.7)
    ax.set_xlabel(f"time from {t[0]:.1f} s [s]")
    ax.set_ylabel(f"{channel} [{unit}]")
    ax.set_title(f"{channel}, passage {p.passage}")
    ax.grid(alpha=0.3)
    return fig


def spectrum(spec, ax=None):
    """Power spectral density of the ballast acceleration, one line per channel."""
    fig, ax = _axes(ax, (6, 3))
    for ch, (f, pxx) in spec.items():
        ax.semilogy(f, pxx, lw=0.8, label=ch)
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("PSD [(m/s²)²/Hz]")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    return fig
