"""What the loop reports: remaining structure and corrected sharing ratios.

(Its figures and HTML are in :mod:`loadshare.report.loop_html`, with the
other reports.)

Unexplained structure.  After the last accepted effect the residual is
compared with the noise floor ``sigma_n``.  Structure is reported where the
residual RMSE exceeds ``ratio * sigma_n``: on a channel, on one axle of the
train in every passage (a defective wheel), on one passage, or everywhere.
It is located, described, and never attributed to a cause.

Corrected sharing ratios (paper Eq. 2 with the support reactions in place
of the displacements): the fitted model's support reactions ``R_i`` under a
static single axle above Sleeper 1, ``beta_i = R_i / sum R`` over the five
sleepers 3', 2', 1, 2, 3, and under the paper's dual axle (wheel A above
Sleeper 1, wheel B one C70E wheelbase, 1.83 m, behind it) over 3' ... 6.
The displacement-based ratios of the same model are given beside them: a
voided sleeper moves more than the load it carries.
"""
from __future__ import annotations

import numpy as np

MM = 1e3
C70E_WHEELBASE_M = 1.83


def unexplained_structure(data, diag, noise_m, ratio=2.0, peer_ratio=2.0, dynamic_diag=None) -> list:
    """Located residual structure that no accepted effect explains.

    A place is reported when its residual RMSE exceeds ``1.5`` times the
    noise floor and ``peer_ratio`` times the median of its peers (the other
    channels, axles or passages); the record as a whole when its RMSE exceeds
    ``ratio`` times the noise floor.  ``dynamic_diag``, where given, is the
    diagnosis of what the dynamic wheel load leaves (:mod:`.dynamic_load`),
    which the axles and the whole record are judged on: a wheel-borne force
    it carries is no longer unexplained (impacts are judged on the
    accelerometers); the channels, sleepers and passages are judged on
    ``diag``, where a track or sensor effect would show."""
    nf = noise_m * MM
    if not np.isfinite(nf) or nf <= 0:
        return []
    lim = 1.5 * nf
    out = []
    per_ch = diag["per_channel_rmse_mm"]
    per_ax = (dynamic_diag or diag)["per_axle_rmse_mm"]
    vals = np.array([v for v in per_ax.values() if np.isfinite(v)])
    if vals.size >= 4:
        med = float(np.median(vals))
        for key, v in per_ax.items():
            if v > lim and v > max(peer_ratio, 2.5) * med:
                veh, ax = key.split(":")
                names = data.passages[0].vehicle_names if data.passages else []
                vname = names[int(veh)] if int(veh) < len(names) else veh
                out.append({"where": {"vehicle": int(veh), "vehicle_type": vname, "axle": int(ax)},
                            "what": (f"residual near axle {int(ax) + 1} of vehicle {int(veh) + 1} ({vname}) is "
                                     f"{v:.4f} mm RMS, {v / med:.1f} times that of the other axles, in the passages "
                                     f"of this train: a wheel- or axle-borne disturbance the track model does not hold")})
    for item in impact_axles(data):
        same = [u for u in out if u["where"] == item["where"]]
        if same:
            same[0]["what"] += "; " + item["what"]
            same[0]["impacts"] = item["impacts"]
        else:
            out.append(item)
    flagged_axles = bool(out)
    # channels: group by sleeper when all its channels stand out
    sleepers = {}
    med_ch = float(np.nanmedian(list(per_ch.values()))) if per_ch else np.nan
    for c in data.channels:
        v = per_ch.get(c.name, np.nan)
        if np.isfinite(v) and v > lim and v > peer_ratio * med_ch:
            sleepers.setdefault(c.sleeper, []).append((c.name, v))
    for lab, lst in sleepers.items():
        n_all = sum(1 for c in data.channels if c.sleeper == lab)
        if flagged_axles and max(v for _, v in lst) < 1.5 * med_ch:
            continue
        if len(lst) == n_all and n_all > 1:
            v = max(v for _, v in lst)
            out.append({"where": {"sleeper": lab},
                        "what": f"residual at sleeper {lab} is up to {v:.4f} mm RMS ({v / nf:.1f} x the noise floor)"})
        else:
            for name, v in lst:
                out.append({"where": {"channel": name},
                            "what": f"residual on channel {name} is {v:.4f} mm RMS ({v / nf:.1f} x the noise floor)"})
    per_p = diag["per_passage_rmse_mm"]
    pv = np.array(list(per_p.values()))
    if pv.size >= 3:
        med = float(np.median(pv))
        for name, v in per_p.items():
            if v > lim and v > peer_ratio * med:
                out.append({"where": {"passage": name},
                            "what": f"passage {name} leaves {v:.4f} mm RMS, {v / med:.1f} times the median passage"})
    rec = (dynamic_diag or diag)["rmse_mm"]
    if not out and rec > ratio * nf:
        out.append({"where": {}, "what": (f"residual of {rec:.4f} mm RMS is {rec / nf:.2f} x "
                                          f"the noise floor over the whole record")})
    return out


def impact_axles(data, share=0.8, min_passages=0.5) -> list:
    """Axles that the impacts on the accelerometers and rail-seat loads point to.

    Per passage, the impacts of every auxiliary channel
    (:func:`loadshare.loop.data.axle_impacts`) are credited to each axle
    slot (vehicle, axle in vehicle) within reach when they happened; a slot
    is reported when it was within reach of at least ``share`` of all the
    impact energy of the campaign, and impacts were seen in at least
    ``min_passages`` of the passages: a wheel- or axle-borne impact (a
    wheel flat strikes once a wheel circumference)."""
    acc, tot, seen, n_p = {}, 0.0, 0, 0
    names = []
    for p in data.passages:
        imp = p.impact
        if imp is None:
            continue
        n_p += 1
        names = p.vehicle_names or names
        t = float(np.sum(imp["total"]))
        if t <= 0:
            continue
        seen += 1
        tot += t
        e = imp["energy"].sum(axis=1)
        for j, v in enumerate(e):
            key = (int(p.axle_vehicle[j]), int(p.axle_in_vehicle[j]))
            acc[key] = acc.get(key, 0.0) + float(v)
    if n_p == 0 or tot <= 0 or seen < max(2, min_passages * n_p):
        return []
    out = []
    for (veh, ax), v in sorted(acc.items()):
        if v >= share * tot:
            vname = names[veh] if veh < len(names) else str(veh)
            out.append({"where": {"vehicle": veh, "vehicle_type": vname, "axle": ax},
                        "impacts": {"share_of_impact_energy": float(v / tot), "passages_with_impacts": seen,
                                    "passages": n_p},
                        "what": (f"impacts on the accelerometers and rail-seat loads in {seen} of {n_p} passages, "
                                 f"{100 * v / tot:.0f} % of their energy with axle {ax + 1} of vehicle {veh + 1} "
                                 f"({vname}) within reach: a wheel- or axle-borne impact (a wheel flat strikes once "
                                 f"a wheel circumference) that the quasi-static track model does not hold")})
    # of slots within reach of every impact (a bogie's two axles may both be),
    # keep those the displacement residual does not contradict: all of them
    return out


def _eq2(v):
    v = np.asarray(v, float)
    return list(100.0 * v / v.sum())


def label_axis(data):
    """Direction of increasing sleeper labels along ``x`` (+1 or -1) and the
    number of every instrumented label (``None`` where a label is not a
    plain number)."""
    num = {}
    for lab in data.sleeper_labels:
        try:
            num[lab] = int(str(lab))
        except ValueError:
            num[lab] = None
    pts = [(num[lab], x) for lab, x in zip(data.sleeper_labels, data.sleeper_x_m) if num[lab] is not None]
    if len(pts) >= 2:
        a, b = np.asarray(pts, float).T
        u = 1.0 if np.polyfit(a, b, 1)[0] >= 0 else -1.0
    else:
        u = -1.0
    return u, num


def physical_label(number: int) -> str:
    """The paper's name of the sleeper numbered ``number`` along the labels:
    ``1, 2, ...`` from Sleeper 1 on, ``2', 3', ...`` for ``0, -1, ...`` (the
    sleepers on the other side of Sleeper 1)."""
    return str(number) if number >= 1 else f"{2 - number}'"


def corrected_sharing(model, base_fit, final_fit, effects, axle_load_N=225.6e3) -> dict:
    """Sharing ratios [%] from the support reactions of the baseline and of the
    fitted model, beside the displacement-based ones of the fitted model.

    Single axle above each instrumented sleeper ``k``: the five physical
    sleepers ``k-2 .. k+2`` around it, in label order (for ``k = 1``:
    ``3', 2', 1, 2, 3``; primes are the sleepers on the far side of Sleeper 1),
    normalised over the five (Eq. 2).  Each entry names its ``sleepers`` and
    gives ``x_m`` as the share JSON does (offset from the loaded sleeper [m],
    positive toward higher labels, i.e. behind the load in the paper's
    set-up) and ``x_track_m``, the campaign's own ``x`` of each.
    Dual axle (C70E bogie, 1.83 m), the paper's set-up with the train moving
    from Sleeper 2 toward Sleeper 1: step 1 wheel A 30 mm past Sleeper 1 and
    wheel B 1.83 m behind it, step 2 wheel A above Sleeper 1; sleepers
    ``1..6`` of step 1 and ``5', 6'`` = sleepers ``5, 6`` of step 2,
    normalised to 200 % as the paper does; beside it ``static_bogie``, one
    bogie with its front axle above Sleeper 1 and its rear axle toward the
    higher labels, over the physical sleepers (the two before Sleeper 1
    named ``6', 5'``).
    """
    d = model.data
    s = d.spacing_m
    u, num = label_axis(d)
    x1 = float(d.sleeper_x_m[d.sleeper_labels.index("1")]) if "1" in d.sleeper_labels else float(
        d.sleeper_x_m[np.argmin(u * d.sleeper_x_m)])

    def at(x):
        return int(np.argmin(np.abs(model.x_model - x)))

    def both(xl):
        q = np.full(len(xl), axle_load_N)
        w0, R0 = model.reactions(base_fit.theta, [], xl, q)
        w1, R1 = model.reactions(final_fit.theta, effects, xl, q)
        return R0, R1, w1

    by = {}
    offs = (-2, -1, 0, 1, 2)
    for lab, xk in zip(d.sleeper_labels, d.sleeper_x_m):
        xs = [float(xk + u * m * s) for m in offs]
        idx = [at(x) for x in xs]
        R0, R1, w1 = both([float(xk)])
        n = num.get(lab)
        names = [physical_label(n + m) for m in offs] if n is not None else [
            (lab if m == 0 else f"{lab}{m:+d}") for m in offs]
        by[lab] = {"sleepers": names, "x_m": [m * s for m in offs], "x_track_m": xs,
                   "baseline_pct": _eq2(R0[idx]), "corrected_pct": _eq2(R1[idx]),
                   "displacement_pct": _eq2(w1[idx]), "reaction_kN": list(R1[idx] * 1e-3)}
    single = {"labels": ["3'", "2'", "1", "2", "3"], "axle_load_kN": axle_load_N * 1e-3, "by_sleeper": by,
              "x_m": "offset from the loaded sleeper [m], positive toward higher labels (as the share JSON)"}
    steps = []
    for xa in (x1 - u * 0.030, x1):
        steps.append(both([xa, xa + u * C70E_WHEELBASE_M]))
    six = [at(x1 + u * (k - 1) * s) for k in range(1, 7)]
    dual = {"labels": ["6'", "5'", "1", "2", "3", "4", "5", "6"]}
    for name, i in (("baseline_pct", 0), ("corrected_pct", 1), ("displacement_pct", 2)):
        v = np.r_[steps[1][i][six[5]], steps[1][i][six[4]], steps[0][i][six]]
        dual[name] = list(200.0 * v / v.sum())
    # one static bogie, front axle above Sleeper 1 and the rear one toward the
    # higher labels, over the physical sleepers 3', 2', 1 .. 6 (named 6', 5'
    # in the paper's dual labels), 200 % in total
    R0, R1, w1 = both([x1, x1 + u * C70E_WHEELBASE_M])
    xs = [float(x1 + u * m * s) for m in range(-2, 6)]
    idx = [at(x) for x in xs]
    dual["static_bogie"] = {"sleepers": ["6'", "5'", "1", "2", "3", "4", "5", "6"],
                            "x_m": [m * s for m in range(-2, 6)], "x_track_m": xs,
                            "baseline_pct": list(200.0 * R0[idx] / R0[idx].sum()),
                            "corrected_pct": list(200.0 * R1[idx] / R1[idx].sum()),
                            "displacement_pct": list(200.0 * w1[idx] / w1[idx].sum())}
    return {"single_axle": single, "dual_axle": dual}
