"""The residual loop as a person reads it: figures, the HTML section, the standalone page.

Takes a :class:`loadshare.loop.LoopResult` and gives base64 PNG figures
(:func:`figures`; mm and Hz at this boundary), the section
``templates/loop.html.j2`` (:func:`html_section`, also placed in the
campaign report) and a page of its own (:func:`page`, :func:`write_html`).
"""
from __future__ import annotations

import numpy as np

from loadshare.report import tables as T
from loadshare.report.figures import to_png_base64
from loadshare.report.templating import page as _page, render

MM = 1e3


def sharing_sleeper(result) -> str:
    """The sleeper whose single-axle ratios to show: the first accepted
    sleeper effect's, else Sleeper 1."""
    for st in result.steps:
        lab = st.effect.where.get("sleeper")
        if lab in result.data.sleeper_labels:
            return lab
    return "1" if "1" in result.data.sleeper_labels else result.data.sleeper_labels[0]


def figures(result) -> dict:
    """Base64 PNG figures of the loop (before/after diagnostics)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    d = result.data
    out = {}
    # per sleeper RMSE after each step
    fig, ax = plt.subplots(figsize=(7, 3))
    labs = d.sleeper_labels
    series = [("baseline", result.diagnostics_before["per_sleeper_rmse_mm"])]
    series += [(f"+ {s.effect.label()}", s.per_sleeper_rmse_mm) for s in result.steps]
    wbar = 0.8 / len(series)
    for i, (name, vals) in enumerate(series):
        ax.bar(np.arange(len(labs)) + i * wbar, [vals[lab] for lab in labs], wbar, label=name)
    ax.axhline(result.noise_floor_m * MM, color="k", ls="--", lw=1, label="noise floor")
    ax.set_xticks(np.arange(len(labs)) + 0.4 - wbar / 2, labs)
    ax.set_xlabel("sleeper")
    ax.set_ylabel("residual RMSE [mm]")
    ax.legend(fontsize=7)
    out["rmse_per_sleeper"] = to_png_base64(fig)
    # worst channel, one passage, before/after
    pc = result.diagnostics_before["per_channel_rmse_mm"]
    worst = max(pc, key=lambda k: pc[k])
    ci = d.channel_names.index(worst)
    fig, axs = plt.subplots(2, 1, figsize=(7, 4.5), sharex=True)
    p = d.passages[0]
    pred = result.predictions_after[0][:, ci]
    axs[0].plot(p.t, p.y[:, ci] * MM, lw=0.6, label="measured")
    axs[0].plot(p.t, (pred + np.nanmean(p.y[:, ci] - pred)) * MM, lw=0.8, label="model after")
    axs[0].set_ylabel(f"{worst} [mm]")
    axs[0].legend(fontsize=7)
    axs[1].plot(p.t, result.residuals_before[0][:, ci] * MM, lw=0.6, label="residual before")
    axs[1].plot(p.t, result.residuals_after[0][:, ci] * MM, lw=0.6, label="residual after")
    axs[1].set_xlabel("time [s]")
    axs[1].set_ylabel("residual [mm]")
    axs[1].legend(fontsize=7)
    out["worst_channel"] = to_png_base64(fig)
    # axle-locked residual
    fig, ax = plt.subplots(figsize=(7, 3))
    for name, dg in (("before", result.diagnostics_before), ("after", result.diagnostics_after)):
        al = dg["axle_locked"]
        ax.plot(al["distance_m"], al["mean_residual_mm"], label=name)
    ax.set_xlabel("distance of the nearest axle past the sensor [m]")
    ax.set_ylabel("mean residual [mm]")
    ax.legend(fontsize=7)
    out["axle_locked"] = to_png_base64(fig)
    # spectra
    fig, ax = plt.subplots(figsize=(7, 3))
    for name, R in (("before", result.residuals_before), ("after", result.residuals_after)):
        acc, n = None, 512
        for r in R:
            for c in range(r.shape[1]):
                x = r[:, c]
                x = x[np.isfinite(x)]
                for a in range(0, x.size - n + 1, n):
                    f = np.abs(np.fft.rfft((x[a:a + n] - x[a:a + n].mean()) * np.hanning(n))) ** 2
                    acc = f if acc is None else acc + f
        if acc is not None:
            ax.semilogy(np.fft.rfftfreq(n, 1 / d.rate_hz), acc, label=name)
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("residual power [a.u.]")
    ax.legend(fontsize=7)
    out["spectrum"] = to_png_base64(fig)
    # sharing
    sh = result.sharing["single_axle"]
    key = sharing_sleeper(result)
    b = sh["by_sleeper"][key]
    fig, ax = plt.subplots(figsize=(6, 3))
    xx = np.arange(5)
    ax.bar(xx - 0.27, b["baseline_pct"], 0.27, label="baseline")
    ax.bar(xx, b["corrected_pct"], 0.27, label="corrected (reactions)")
    ax.bar(xx + 0.27, b["displacement_pct"], 0.27, label="from displacements")
    ax.set_xticks(xx, b.get("sleepers", sh["labels"]))
    ax.set_title(f"single axle above sleeper {key}", fontsize=9)
    ax.set_ylabel("sharing ratio [%]")
    ax.legend(fontsize=7)
    out["sharing"] = to_png_base64(fig)
    return out


#: diagnostics shown before and after: key, row name, digits
DIAGNOSTICS = (("rmse_mm", "RMSE [mm]", 4), ("lr_asymmetry", "L/R gain asymmetry", 3),
               ("ljung_box_fraction_rejected", "Ljung-Box: fraction of series not white (p < 0.01)", 3),
               ("correlation_length_samples", "residual correlation length [samples]", 3),
               ("loaded_rmse_mm", "RMSE near loaded axles [mm]", 4), ("light_rmse_mm", "RMSE near light axles [mm]", 4))


def context(result) -> dict:
    """What ``templates/loop.html.j2`` shows, as plain rows."""
    j = result.to_json()
    b, fb = j["baseline"], j.get("final_baseline") or {}
    steps = [["baseline", "whole track",
              f"k = {T.sig(b['k_kN_per_mm'])} kN/mm, pad {T.sig(b['k_pad_kN_per_mm'])} kN/mm, "
              f"c = {T.sig(b['c_kN_s_per_m'])} kN s/m"
              + (f", EI = {T.sig(b['EI_MN_m2'])} MN m² (the rail section's)" if "EI_MN_m2" in b else ""),
              "", T.num(j["rmse_before_mm"], 4), "", ""]]
    for a in j["accepted"]:
        steps.append([a["effect"], T.where_text(a["where"]), "; ".join(T.params_text(a["params"], a["interval_95"])),
                      T.num(a["delta_bic"], 1), T.num(a["rmse_after_mm"], 4),
                      f"{T.num(a['heldout_rmse_before_mm'], 4)} → {T.num(a['heldout_rmse_after_mm'], 4)}",
                      f"{T.num(100 * a['cv_gain'], 1)} %"])
    if fb.get("EI_fitted"):
        lo, hi = fb["EI_factor_interval_95"]
        steps.append(["rail bending stiffness", "whole track",
                      f"EI = {T.sig(fb['EI_MN_m2'])} MN m², {T.num(fb['EI_factor'], 4)} × the section's "
                      f"({T.num(lo, 4)}-{T.num(hi, 4)}); pad {T.sig(fb['k_pad_kN_per_mm'])} kN/mm",
                      "", "", "", ""])
    d0, d1 = result.diagnostics_before, result.diagnostics_after
    diag = [[name, T.sig(d0[k], nd), T.sig(d1[k], nd)] for k, name, nd in DIAGNOSTICS]
    diag.append(["spectral lines [Hz]", ", ".join(T.num(f, 2) for f, _ in d0["spectral_lines_hz"]) or "none",
                 ", ".join(T.num(f, 2) for f, _ in d1["spectral_lines_hz"]) or "none"])
    sleeper = sharing_sleeper(result)
    sh = j["sharing"]["single_axle"]
    by = sh["by_sleeper"][sleeper]
    share_rows = [[lab, T.num(x), T.num(y), T.num(z)] for lab, x, y, z in
                  zip(by.get("sleepers", sh["labels"]), by["baseline_pct"], by["corrected_pct"], by["displacement_pct"])]
    clocks = j.get("clocks")
    clock_rows = []
    if clocks:
        for f in clocks["files"]:
            clock_rows.append([f["file"], T.num(f["fitted_offset_ms"], 2), T.num(f["offset_ms"], 2),
                               f"{T.num(f['range_ms'][0], 2)} to {T.num(f['range_ms'][1], 2)}",
                               "yes" if f["significant"] else "no"])
    dl = j.get("dynamic_wheel_load")
    dyn_rows = []
    if dl:
        dyn_rows = [["prior SD of the fluctuation (cross-validated)", f"{T.num(100 * dl['sigma_relative'], 2)} %"],
                    ["RMS in the axle / between its wheels", f"{T.num(100 * dl['rms_b'], 2)} % / "
                                                             f"{T.num(100 * dl['rms_e'], 2)} %"],
                    ["share repeated by every axle at the same place", f"{T.num(100 * dl['fixed_in_space_share'], 0)} %"],
                    ["RMSE before [mm]", T.num(dl["rmse_before_mm"], 4)],
                    ["RMSE fitted [mm] (pure noise would leave)", f"{T.num(dl['rmse_fitted_mm'], 4)} "
                                                                   f"({T.num(dl['rmse_noise_only_mm'], 4)})"],
                    ["RMSE of a transducer left out [mm]", f"{T.num(dl['rmse_heldout_channel_mm'], 4)} "
                                                           f"({T.num(dl['heldout_over_floor'], 2)} x the floor)"]]
        for c in dl.get("rail_seat_check") or []:
            dyn_rows.append([f"rail-seat load {c['channel']}: departure from the static model [kN]",
                             f"{T.num(c['rms_static_residual_kN'], 3)} → {T.num(c['rms_with_dynamic_load_kN'], 3)} "
                             f"({T.num(100 * c['explained_share'], 0)} % explained)"])
    return {"verdict": result.verdict(), "steps": steps, "dyn_rows": dyn_rows, "noise_floor": T.num(j["noise_floor_mm"], 4),
            "clock_rows": clock_rows,
            "clock_reference": ", ".join(clocks["reference"]["channels"]) if clocks else "",
            "clock_damping": T.num(clocks["damping_delay_ms"], 2) if clocks else "",
            "n_passages": j["n_passages"], "rate": T.num(j["rate_hz"], 0),
            "unexplained": [{"where": T.where_text(u["where"]), "what": u["what"]} for u in j["unexplained"]],
            "diagnostics": diag, "sharing_sleeper": sleeper, "sharing_rows": share_rows}


def html_section(result) -> str:
    """The loop's section: a self-contained HTML fragment (figures embedded as base64 PNG)."""
    return str(render("loop.html.j2", fig=figures(result), **context(result)))


def page(result) -> str:
    """The loop's section as a page of its own, with the reports' stylesheet and contents."""
    camp = getattr(result.data, "source", "") or ""
    return _page(f"Residual loop{': ' + camp if camp else ''}", html_section(result))


def write_html(result, path):
    """:func:`page`, written atomically."""
    from loadshare.atomic import write_text

    return write_text(path, page(result))
