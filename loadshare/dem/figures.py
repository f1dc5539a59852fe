"""Figures of the Section 4.3 analyses (Figs. 17-22) and the ParaView
contact-force field.

Each ``fig_*`` function takes the analysis results of one or more runs
(``{label: ...}``) and returns a matplotlib figure; forces in N (kN where
the label says so), displacements in mm, energy in J.
"""
from __future__ import annotations

import numpy as np

from .load_stages import POINTS


def write_force_chains(path, contacts: dict, *, format: str = "binary"):
    """The contact-force field of one snapshot as VTK polydata (Fig. 17):
    one line per contact between the two centres (to the contact point for
    a boundary), with cell data ``fn``, ``fs`` (normal and tangential
    magnitudes, N), ``force`` = F_n + F_s, ``normal_force``,
    ``tangential_force`` (vectors on ``i``, N) and ``boundary`` (1 when
    ``j`` is a wall or the sleeper).  In ParaView: Tube, scaled and
    coloured by ``fn``."""
    from dem_core.vtk import write_contacts

    fn = np.asarray(contacts["normal_force"], dtype=float).reshape(-1, 3)
    fs = np.asarray(contacts["shear_force"], dtype=float).reshape(-1, 3)
    return write_contacts(path, contacts["position"], contacts["i"], contacts["j"], fn,
                          point=contacts["point"], fs=fs, force=fn + fs,
                          cell_data={"normal_force": fn, "tangential_force": fs,
                                     "boundary": (np.asarray(contacts["j"]) < 0).astype(np.uint8)},
                          format=format)


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def fig_force_chains(chains: dict):
    """Fig. 17: contact forces projected on the x-z plane, one panel per
    run; ``chains[label] = (a, b, f)``: line ends (m, 3) and force (N)."""
    plt = _plt()
    from matplotlib.collections import LineCollection

    fig, axes = plt.subplots(1, len(chains), figsize=(4.6 * len(chains), 4), squeeze=False)
    fmax = max((float(np.max(f)) for _, _, f in chains.values() if len(f)), default=1.0)
    for ax, (label, (a, b, f)) in zip(axes[0], chains.items()):
        seg = np.stack([a[:, [0, 2]], b[:, [0, 2]]], axis=1) * 1e3
        order = np.argsort(f)
        lc = LineCollection(seg[order], array=f[order], cmap="inferno_r", clim=(0, fmax),
                            linewidths=0.4 + 3.0 * f[order] / fmax)
        ax.add_collection(lc)
        ax.autoscale()
        ax.set_aspect("equal")
        ax.set_title(f"{label}: max {f.max():.0f} N" if len(f) else label)
        ax.set_xlabel("x (mm)")
        ax.set_ylabel("z (mm)")
    fig.colorbar(lc, ax=axes[0].tolist(), label="contact force |F| (N)", shrink=0.8)
    return fig


def fig_force_pdfs(pdfs: dict):
    """Fig. 18a: PDFs of normal and tangential contact forces per run;
    ``pdfs[label] = (normal_pdf, tangential_pdf)`` from ``force_pdf``."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(5.5, 4))
    for k, (label, (pn, ps)) in enumerate(pdfs.items()):
        ax.stairs(pn["density"], pn["edges"], color=f"C{k}", label=f"{label} normal")
        ax.stairs(ps["density"], ps["edges"], color=f"C{k}", ls="--", label=f"{label} tangential")
    ax.set_xlabel("contact force (N)")
    ax.set_ylabel("probability density (1/N)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def fig_coordination(stats: dict):
    """Fig. 18b: distribution of the coordination number per run."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(5.5, 4))
    w = 0.8 / max(1, len(stats))
    for k, (label, s) in enumerate(stats.items()):
        ax.bar(s["values"] + (k - 0.5 * (len(stats) - 1)) * w, s["fraction"], width=w,
               color=f"C{k}", label=f"{label}: mean {s['mean']:.2f}, var {s['variance']:.2f}, "
                                    f"max {s['max']}")
    ax.set_xlabel("coordination number")
    ax.set_ylabel("fraction of particles")
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def fig_sections(sections: list, title: str, *, vertical_only: bool = False):
    """Figs. 19-20 for one run: in each section, particles at their
    in-plane position (mm) coloured by displacement amplitude (or the
    vertical displacement), with arrows for the in-plane direction."""
    plt = _plt()
    n = max(1, len(sections))
    cols = min(3, n)
    rows = int(np.ceil(n / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(3.8 * cols, 3.2 * rows), squeeze=False)
    vals = [s["vertical" if vertical_only else "amplitude"] for s in sections if s["n"]]
    vmax = max((float(np.max(np.abs(v))) for v in vals), default=1e-6) * 1e3 or 1e-3
    sc = None
    for ax, s in zip(axes.flat, sections):
        ax.set_title(f"at {1e3 * s['centre'] + 0.0:.0f} mm ({s['n']} particles)", fontsize=9)
        if not s["n"]:
            ax.text(0.5, 0.5, "outside the model", ha="center", transform=ax.transAxes)
            continue
        h, z = 1e3 * s["h"], 1e3 * s["z"]
        if vertical_only:
            sc = ax.scatter(h, z, c=1e3 * s["vertical"], cmap="coolwarm", vmin=-vmax, vmax=vmax, s=30)
        else:
            sc = ax.scatter(h, z, c=1e3 * s["amplitude"], cmap="viridis", vmin=0, vmax=vmax, s=30)
            ang = np.radians(s["angle_deg"])
            ax.quiver(h, z, np.sin(ang), -np.cos(ang), angles="xy", scale=25, width=0.004)
        ax.set_aspect("equal")
        ax.set_xlabel("in-plane horizontal (mm)", fontsize=8)
        ax.set_ylabel("z (mm)", fontsize=8)
    for ax in list(axes.flat)[len(sections):]:
        ax.axis("off")
    if sc is not None:
        fig.colorbar(sc, ax=axes.ravel().tolist(), shrink=0.8,
                     label="vertical displacement (mm, up +)" if vertical_only
                     else "displacement amplitude (mm)")
    fig.suptitle(title, fontsize=10)
    return fig


def fig_stages(runs: dict):
    """Fig. 21: the load history with the points A-G per run;
    ``runs[label] = (t, load_N, LoadStages)``."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.5, 3.6))
    for k, (label, (t, p, st)) in enumerate(runs.items()):
        ax.plot(t, 1e-3 * np.asarray(p), color=f"C{k}", label=label)
        pts = 1e-3 * np.interp(st.time, t, p)
        ax.plot(st.time, pts, "o", color=f"C{k}")
        for name, tt, pp in zip(POINTS, st.time, pts):
            ax.annotate(name, (tt, pp), textcoords="offset points", xytext=(3, 4), fontsize=8)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("rail-seat load (kN)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def fig_energy(runs: dict, terms: dict):
    """Fig. 22: energy terms against time with the stage points;
    ``runs[label] = (t, {name: J array}, LoadStages)``; ``terms`` maps a
    term name to its axis title."""
    plt = _plt()
    names = list(terms)
    cols = 2
    rows = int(np.ceil(len(names) / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(10, 2.6 * rows), squeeze=False, sharex=True)
    for ax, name in zip(axes.flat, names):
        for k, (label, (t, e, st)) in enumerate(runs.items()):
            if name in e:
                ax.plot(t, e[name], color=f"C{k}", label=label)
                for tt in st.time[1:-1]:
                    ax.axvline(tt, color=f"C{k}", lw=0.4, ls=":")
        ax.set_title(terms[name], fontsize=9)
        ax.set_ylabel("J")
    for ax in list(axes.flat)[len(names):]:
        ax.axis("off")
    axes.flat[0].legend(fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("time (s)")
    fig.tight_layout()
    return fig
