"""``loadshare dem report RUN... -o report.html``

The paper's Section 4.3 analyses of DEM runs, side by side: contact forces
(Fig. 17 as a ParaView field, the maximum under the sleeper, the force
PDFs of Fig. 18a, the coordination numbers of Fig. 18b), particle
displacements in sections (Figs. 19-20) and the energy per load stage
(Figs. 21-22), with the paper's clean-versus-sandy comparisons next to the
model's.

A RUN is a folder written by ``loadshare dem run`` (or any command that
writes the same files): ``dem_result.nc`` (the histories: ``time``,
``rail_seat_load_N``, ``energy_<term>_J``) and ``dem_contacts.nc``
(:func:`dem_core.output.write_contact_snapshots`: snapshots ``initial``
at the load start, ``peak`` at the peak load and ``end``).  A run's label
is its ``bed`` attribute, else the ``section`` attribute, else the
campaign file's stem, else the folder name; the clean-versus-sandy
comparison pairs the run labelled ``clean`` with the one whose label
contains ``sand`` (with two runs and no such labels: the second against
the first).

Counting (Fig. 18b): a clump is one particle; its coordination number is
the number of distinct bodies (clumps, spheres) touching any of its balls
(``--per-ball-contacts`` counts every ball-ball contact); boundary
contacts are not counted; sand grains, when the bed has them, are
neighbours but not counted as particles.

Writes ``report.html`` (figures embedded), the force-chain field
``<report>_paraview/<label>_contact_forces_<snapshot>.vtp`` and, with
``--json FILE``, the numbers.
"""
from __future__ import annotations

import base64
import html
import io
import json
import math
import re
from pathlib import Path

import numpy as np

from loadshare.errors import InputError

#: the paper's clean-versus-sandy statements (Section 4.3), reference
#: values only: sandy / clean ratios as printed there
PAPER_REFERENCE = {
    "max_contact_force": {"ratio": 1.8029, "text": "+80.29 % (sandy 1107 N), Section 4.3.1"},
    "coordination_mean": {"ratio": 2.40, "text": "x2.40, Section 4.3.1 (the sentence lists 2.40, "
                                                  "0.63 and 2.72 for maximum, mean and variance in "
                                                  "that order; the issue reads 2.40 as the mean's)"},
    "max_displacement": {"ratio": 0.25, "text": "clean about 4 times sandy (clean 0.8 mm), "
                                                 "Section 4.3.2"},
}

ENERGY_TERMS = {
    "boundary_work": "W, input work of the sleeper (Eq. 16)",
    "strain": "E_s, elastic strain energy (Eq. 17)",
    "kinetic": "E_k, kinetic energy (Eqs. 18-19)",
    "friction": "E_f, friction energy (Eqs. 20-21)",
    "dashpot": "E_d2, contact damping (Eqs. 22-23)",
    "local_damping": "E_d1, local damping",
    "rolling": "rolling-resistance slip",
    "gravitational": "E_g, gravitational energy",
    "residual": "closure residual",
    "dissipated": "E_d2 + E_f together, what the balance leaves (a LIGGGHTS run dumps neither)",
}

VERTICAL = {"count": 6, "thickness": 0.07, "spacing": 0.20}
LATERAL = {"count": 3, "thickness": 0.07, "spacing": 0.175}


def add_arguments(parser) -> None:
    parser.add_argument("runs", nargs="+", metavar="RUN", help="run folders (from loadshare dem run)")
    parser.add_argument("-o", "--out", required=True, help="HTML report to write")
    parser.add_argument("--snapshot", default="peak",
                        help="contact snapshot for forces and displacements (default peak)")
    parser.add_argument("--bins", type=int, default=None,
                        help="bins of the force PDFs (default: sqrt of the contacts, 5 to 30)")
    parser.add_argument("--per-ball-contacts", action="store_true",
                        help="coordination: count every ball-ball contact, not distinct bodies")
    parser.add_argument("--vertical-normal", choices=("x", "y"), default="y",
                        help="normal of the 6 vertical sections (default y: planes across "
                             "the track)")
    parser.add_argument("--json", default=None, help="also write the numbers as JSON")


# ------------------------------------------------------------------ a run

def _label(ds, folder: Path) -> str:
    for key in ("bed", "section"):
        if ds.attrs.get(key):
            return str(ds.attrs[key])
    if ds.attrs.get("campaign"):
        return Path(str(ds.attrs["campaign"])).stem
    return folder.name


def load_run(folder) -> dict:
    """The histories and contact snapshots of a run folder."""
    import xarray as xr

    from dem_core.output import read_contact_snapshots

    folder = Path(folder)
    res, con = folder / "dem_result.nc", folder / "dem_contacts.nc"
    for f in (res, con):
        if not f.is_file():
            raise InputError("missing: the run has no such file (rerun loadshare dem run)", file=f)
    try:
        with xr.open_dataset(res, engine="netcdf4", decode_times=False) as ds:
            result = ds.load()
        contacts = read_contact_snapshots(con)
    except (OSError, ValueError) as exc:
        raise InputError(f"cannot read the run: {exc}", file=folder) from None
    for name in ("rail_seat_load_N", "energy_strain_J"):
        if name not in result:
            raise InputError(f"has no variable {name}", file=res)
    return {"folder": folder, "label": _label(result, folder), "result": result,
            "contacts": contacts}


def _sleeper_box(contacts, k: int):
    kinds = [str(v) for v in contacts["boundary_kind"].values]
    if "BoxSleeper" not in kinds:
        return None
    b = kinds.index("BoxSleeper")
    return contacts["boundary_centre"].values[k, b], contacts["boundary_half_extents"].values[b]


def _ballast_units(contacts, unit, n_units):
    names = str(contacts["material"].attrs.get("names", "")).split()
    mat = contacts["material"].values
    first = np.full(n_units, -1)
    first[unit[::-1]] = mat[::-1]
    sand = [k for k, n in enumerate(names) if "sand" in n.lower()]
    return ~np.isin(first, sand)


def analyse_run(run: dict, *, snapshot="peak", bins=None, distinct=True, vertical_normal="y") -> dict:
    """All Section 4.3 numbers of one run (SI units; see the module doc)."""
    from dem_core.output import snapshot_contacts
    from loadshare.dem import analyses as an
    from loadshare.dem.load_stages import detect_stages, energy_per_stage

    con = run["contacts"]
    names = [str(v) for v in con["snapshot"].values]
    if snapshot not in names:
        raise InputError(f"no snapshot {snapshot!r} (has {', '.join(names)})",
                         file=run["folder"] / "dem_contacts.nc")
    k = names.index(snapshot)
    c = snapshot_contacts(con, snapshot)
    body = con["body"].values
    n = len(body)
    fn, fs = an.force_components(c["normal_force"], c["shear_force"])
    pair = c["j"] >= 0
    out = {"label": run["label"], "folder": str(run["folder"]), "snapshot": snapshot,
           "time_s": float(con["time"].values[k]), "n_spheres": n, "contacts": c}
    if bins is None:
        bins = int(np.clip(np.sqrt(pair.sum()), 5, 30))
    out["pdf_normal"] = an.force_pdf(fn[pair], bins)
    out["pdf_tangential"] = an.force_pdf(fs[pair], bins, upper=out["pdf_normal"]["edges"][-1])
    box = _sleeper_box(con, k)
    if box is not None:
        out["under_sleeper"] = an.max_contact_force_under(c["point"], c["normal_force"],
                                                         c["shear_force"], *box)
    else:
        out["under_sleeper"] = {"max_force_N": math.nan, "n_contacts": 0}
    unit, n_units = an.body_units(body, n)
    z = an.coordination_numbers(c["i"], c["j"], n, body, distinct=distinct)
    ballast = _ballast_units(con, unit, n_units)
    out["coordination"] = an.coordination_stats(z[ballast])
    out["coordination"]["counting"] = ("distinct touching bodies per particle (a clump is one)"
                                       if distinct else "ball-ball contacts per particle")
    ref, disp = an.particle_displacements(con["position"].values[0], c["position"], body)
    amp = np.linalg.norm(disp, axis=1)
    out["max_displacement_m"] = float(amp[ballast].max()) if ballast.any() else math.nan
    out["median_displacement_m"] = float(np.median(amp[ballast])) if ballast.any() else math.nan
    lo, hi = ref.min(axis=0), ref.max(axis=0)
    mid = 0.5 * (lo + hi)
    vn = vertical_normal
    ln = an.in_plane_axis(vn)
    out["vertical_sections"] = an.section_displacements(
        ref[ballast], disp[ballast], vn,
        an.section_centres(VERTICAL["count"], VERTICAL["spacing"], mid[an.AXES[vn]]),
        VERTICAL["thickness"])
    out["lateral_sections"] = an.section_displacements(
        ref[ballast], disp[ballast], ln,
        an.section_centres(LATERAL["count"], LATERAL["spacing"], mid[an.AXES[ln]]),
        LATERAL["thickness"])
    out["section_normals"] = (vn, ln)
    res = run["result"]
    t = res["time"].values
    load = res["rail_seat_load_N"].values
    energies = {name: res[f"energy_{name}_J"].values for name in ENERGY_TERMS
                if f"energy_{name}_J" in res}
    out["time"], out["load"], out["energies"] = t, load, energies
    try:
        out["stages"] = detect_stages(t, load)
    except InputError as exc:
        # the contact and displacement analyses stand without the stages (one wheel in the run)
        out["stages"], out["energy_per_stage"] = None, {}
        out["stages_note"] = f"no load stages: {exc.message} (a longer --duration gives them)"
        return out
    out["energy_per_stage"] = energy_per_stage(t, energies, out["stages"])
    return out


def headline(clean: dict, sandy: dict) -> list[dict]:
    """The paper's sandy/clean comparisons beside the model's ratios."""
    rows = []
    for key, title, get in (
            ("max_contact_force", "maximum contact force under the sleeper",
             lambda r: r["under_sleeper"]["max_force_N"]),
            ("coordination_mean", "coordination number, mean",
             lambda r: r["coordination"]["mean"]),
            ("max_displacement", "maximum particle displacement",
             lambda r: r["max_displacement_m"])):
        a, b = float(get(clean)), float(get(sandy))
        model = b / a if a else math.nan
        paper = PAPER_REFERENCE[key]["ratio"]
        rows.append({"key": key, "quantity": title, "clean": a, "sandy": b, "model_ratio": model,
                     "paper_ratio": paper, "paper_text": PAPER_REFERENCE[key]["text"],
                     "difference": model - paper,
                     "difference_pct": 100.0 * (model - paper) / paper})
    for key, title in (("max", "coordination number, maximum"),
                       ("variance", "coordination number, variance")):
        a, b = float(clean["coordination"][key]), float(sandy["coordination"][key])
        rows.append({"key": f"coordination_{key}", "quantity": title, "clean": a, "sandy": b,
                     "model_ratio": b / a if a else math.nan})
    return rows


def pair_runs(results: list[dict]):
    """(clean, sandy) results, or None (see the module doc)."""
    clean = [r for r in results if r["label"].lower() == "clean"]
    sandy = [r for r in results if "sand" in r["label"].lower()]
    if clean and sandy:
        return clean[0], sandy[0]
    if len(results) == 2:
        return results[0], results[1]
    return None


# ------------------------------------------------------------------ output

def _png(fig) -> str:
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    plt.close(fig)
    return base64.b64encode(buf.getvalue()).decode("ascii")


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text).strip("_") or "run"


def _fmt(v, unit="", digits=3) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "n/a"
    return f"{v:.{digits}g}{(' ' + unit) if unit else ''}"


def _table(head, rows) -> str:
    h = "".join(f"<th>{html.escape(str(x))}</th>" for x in head)
    b = "".join("<tr>" + "".join(f"<td>{x}</td>" for x in r) + "</tr>" for r in rows)
    return f"<table><tr>{h}</tr>{b}</table>"


def _chains(r):
    c = r["contacts"]
    pos = c["position"]
    a = pos[c["i"]]
    b = np.where((c["j"] < 0)[:, None], c["point"], pos[np.maximum(c["j"], 0)])
    f = np.linalg.norm(c["normal_force"] + c["shear_force"], axis=1)
    return a, b, f


def render(results: list[dict], rows, vtk: dict) -> str:
    from loadshare.dem import figures as fg

    by = {r["label"]: r for r in results}
    parts = ["<!doctype html><html><head><meta charset='utf-8'><title>DEM analyses</title>",
             "<style>body{font-family:sans-serif;max-width:1200px;margin:auto;padding:1em}"
             "table{border-collapse:collapse;margin:0.5em 0}td,th{border:1px solid #bbb;"
             "padding:3px 8px;text-align:right}th{background:#eee}td:first-child{text-align:left}"
             ".ref{color:#555}img{max-width:100%}.side{display:flex;gap:1em;flex-wrap:wrap}"
             "</style></head><body>",
             "<h1>DEM ballast bed: analyses of Section 4.3</h1>",
             "<p>Runs: " + ", ".join(f"<b>{html.escape(r['label'])}</b> ({html.escape(r['folder'])}, "
                                      f"snapshot <i>{r['snapshot']}</i> at {r['time_s']:.4f} s)"
                                      for r in results) + "</p>"]
    parts.append("<h2>Clean against sandy: this model and the paper</h2>")
    if rows:
        parts.append("<p>Ratios are sandy / clean. The paper's column holds the paper's reference "
                     "values, not results of this model.</p>")
        parts.append(_table(
            ["quantity", "clean (model)", "sandy (model)", "ratio (model)", "ratio (paper)",
             "model - paper", "paper's statement"],
            [[html.escape(x["quantity"]),
              _fmt(x["clean"] * (1e3 if x["key"] == "max_displacement" else 1),
                   "mm" if x["key"] == "max_displacement" else
                   ("N" if x["key"] == "max_contact_force" else "")),
              _fmt(x["sandy"] * (1e3 if x["key"] == "max_displacement" else 1),
                   "mm" if x["key"] == "max_displacement" else
                   ("N" if x["key"] == "max_contact_force" else "")),
              _fmt(x["model_ratio"]),
              f"<span class='ref'>{_fmt(x['paper_ratio'])}</span>" if "paper_ratio" in x else "",
              (f"{x['difference']:+.3g} ({x['difference_pct']:+.0f} %)" if "difference" in x
               and math.isfinite(x["difference"]) else ("n/a" if "difference" in x else "")),
              f"<span class='ref'>{html.escape(x.get('paper_text', ''))}</span>"]
             for x in rows]))
    else:
        parts.append("<p>No clean/sandy pair among the runs (labels: "
                     + ", ".join(html.escape(r["label"]) for r in results) + ").</p>")
    parts.append("<h2>Contact forces (Figs. 17-18)</h2>")
    parts.append(_table(
        ["run", "contacts (with boundaries)", "max force under the sleeper", "its normal / tangential part",
         "contacts under the sleeper", "max normal (pairs)", "max tangential (pairs)",
         "max normal / max tangential", "ParaView field"],
        [[html.escape(r["label"]), str(len(r["contacts"]["i"])),
          _fmt(r["under_sleeper"]["max_force_N"], "N"),
          f"{_fmt(r['under_sleeper'].get('normal_N'), 'N')} / "
          f"{_fmt(r['under_sleeper'].get('tangential_N'), 'N')}",
          str(r["under_sleeper"]["n_contacts"]), _fmt(r["pdf_normal"]["max"], "N"),
          _fmt(r["pdf_tangential"]["max"], "N"),
          _fmt(r["pdf_normal"]["max"] / r["pdf_tangential"]["max"]
               if r["pdf_tangential"]["max"] > 0 else math.nan),
          html.escape(str(vtk.get(r["label"], "")))] for r in results]))
    parts.append(f"<img src='data:image/png;base64,{_png(fg.fig_force_chains({k: _chains(r) for k, r in by.items()}))}'>")
    parts.append("<div class='side'>")
    parts.append(f"<img src='data:image/png;base64,"
                 f"{_png(fg.fig_force_pdfs({k: (r['pdf_normal'], r['pdf_tangential']) for k, r in by.items()}))}'>")
    parts.append(f"<img src='data:image/png;base64,"
                 f"{_png(fg.fig_coordination({k: r['coordination'] for k, r in by.items()}))}'>")
    parts.append("</div>")
    parts.append("<p>Coordination: " + html.escape(results[0]["coordination"]["counting"])
                 + "; boundary contacts not counted; sand grains are neighbours, not particles.</p>")
    parts.append(_table(["run", "particles", "mean", "variance", "max", "min"],
                        [[html.escape(r["label"]), str(r["coordination"]["n_particles"]),
                          _fmt(r["coordination"]["mean"]), _fmt(r["coordination"]["variance"]),
                          str(r["coordination"]["max"]), str(r["coordination"]["min"])]
                         for r in results]))
    vn, ln = results[0]["section_normals"]
    parts.append("<h2>Particle displacement (Figs. 19-20)</h2>")
    parts.append(f"<p>From the load start to the snapshot. {VERTICAL['count']} vertical sections "
                 f"normal to {vn}, {1e3 * VERTICAL['thickness']:.0f} mm thick, "
                 f"{1e3 * VERTICAL['spacing']:.0f} mm apart; {LATERAL['count']} lateral sections "
                 f"normal to {ln}, {1e3 * LATERAL['thickness']:.0f} mm thick, "
                 f"{1e3 * LATERAL['spacing']:.0f} mm apart; both centred on the bed. Arrows: the "
                 "direction in the section plane.</p>")
    parts.append(_table(["run", "max displacement", "median"] +
                        [f"vertical section {k + 1}: n / max" for k in range(VERTICAL["count"])] +
                        [f"lateral section {k + 1}: n / max" for k in range(LATERAL["count"])],
                        [[html.escape(r["label"]), _fmt(1e3 * r["max_displacement_m"], "mm"),
                          _fmt(1e3 * r["median_displacement_m"], "mm")] +
                         [f"{s['n']} / {_fmt(1e3 * s['max_amplitude'], 'mm')}"
                          for s in r["vertical_sections"] + r["lateral_sections"]]
                         for r in results]))
    for r in results:
        used = [s for s in r["vertical_sections"] if s["n"]] or r["vertical_sections"][:1]
        parts.append(f"<img src='data:image/png;base64,"
                     f"{_png(fg.fig_sections(used, r['label'] + ': amplitude, direction (vertical sections)'))}'>")
        used = [s for s in r["lateral_sections"] if s["n"]] or r["lateral_sections"][:1]
        parts.append(f"<img src='data:image/png;base64,"
                     f"{_png(fg.fig_sections(used, r['label'] + ': vertical (lateral sections)', vertical_only=True))}'>")
    parts.append("<h2>Energy per load stage (Figs. 21-22)</h2>")
    staged = {k: r for k, r in by.items() if r["stages"] is not None}
    for r in results:
        if r["stages"] is None:
            parts.append(f"<p>{html.escape(r['label'])}: {html.escape(r['stages_note'])}.</p>")
    if staged:
        parts.append(f"<img src='data:image/png;base64,"
                     f"{_png(fg.fig_stages({k: (r['time'], r['load'], r['stages']) for k, r in staged.items()}))}'>")
        parts.append(f"<img src='data:image/png;base64,"
                     f"{_png(fg.fig_energy({k: (r['time'], r['energies'], r['stages']) for k, r in staged.items()}, {k: v for k, v in ENERGY_TERMS.items() if k != 'residual'}))}'>")
    from loadshare.dem.load_stages import STAGE_NAMES

    for r in results:
        if r["stages"] is None:
            continue
        terms = list(r["energy_per_stage"])
        st = r["stages"]
        body = [[f"{k + 1}: {STAGE_NAMES[k]}", f"{st.time[k]:.4f}-{st.time[k + 1]:.4f}"] +
                [f"{r['energy_per_stage'][n][k]:.4g}" for n in terms] for k in range(6)]
        body.append(["all stages (A-G)", f"{st.time[0]:.4f}-{st.time[-1]:.4f}"] +
                    [f"{float(np.sum(r['energy_per_stage'][n])):.4g}" for n in terms])
        parts.append(f"<h3>{html.escape(r['label'])}: change of each term per stage (J)</h3>")
        if st.later_wheels:
            parts.append(f"<p>Stage 6 also holds {st.later_wheels} later wheel(s): the record is "
                         "longer than one bogie.</p>")
        parts.append(_table(["stage", "time (s)"] + [html.escape(ENERGY_TERMS[n]) for n in terms],
                            body))
    parts.append("</body></html>")
    return "".join(parts)


def _jsonable(r: dict) -> dict:
    return {"label": r["label"], "folder": r["folder"], "snapshot": r["snapshot"],
            "time_s": r["time_s"], "n_contacts": int(len(r["contacts"]["i"])),
            "under_sleeper": r["under_sleeper"],
            "max_normal_force_N": r["pdf_normal"]["max"],
            "max_tangential_force_N": r["pdf_tangential"]["max"],
            "coordination": {k: r["coordination"][k] for k in
                             ("mean", "variance", "max", "min", "n_particles", "counting")},
            "max_displacement_mm": 1e3 * r["max_displacement_m"],
            "median_displacement_mm": 1e3 * r["median_displacement_m"],
            "stages": r["stages"].as_dict() if r["stages"] is not None else None,
            "stages_note": r.get("stages_note"),
            "energy_per_stage_J": {k: [float(x) for x in v] for k, v in r["energy_per_stage"].items()}}


def run(args) -> int:
    from loadshare.atomic import write_text
    from loadshare.dem.figures import write_force_chains

    out = Path(args.out)
    runs = [load_run(f) for f in args.runs]
    labels = [r["label"] for r in runs]
    if len(set(labels)) != len(labels):
        for k, r in enumerate(runs):
            r["label"] = f"{r['label']} ({Path(r['folder']).name})"
    results = [analyse_run(r, snapshot=args.snapshot, bins=args.bins,
                           distinct=not args.per_ball_contacts,
                           vertical_normal=args.vertical_normal) for r in runs]
    pair = pair_runs(results)
    rows = headline(*pair) if pair else []
    vtk_dir = out.with_name(out.stem + "_paraview")
    vtk_dir.mkdir(parents=True, exist_ok=True)
    vtk = {}
    for r in results:
        p = vtk_dir / f"{_slug(r['label'])}_contact_forces_{_slug(r['snapshot'])}.vtp"
        write_force_chains(p, r["contacts"])
        vtk[r["label"]] = p.name
    write_text(out, render(results, rows, vtk))
    if args.json:
        write_text(Path(args.json), json.dumps({"runs": [_jsonable(r) for r in results],
                                                "clean_vs_sandy": rows}, indent=2, default=float))
    for x in rows:
        if "paper_ratio" in x:
            print(f"{x['quantity']}: sandy/clean {x['model_ratio']:.3g} (paper {x['paper_ratio']:.3g}, "
                  f"difference {x['difference']:+.3g})")
    for r in results:
        c = r["coordination"]
        print(f"{r['label']}: max force under the sleeper {r['under_sleeper']['max_force_N']:.0f} N, "
              f"coordination mean {c['mean']:.2f} var {c['variance']:.2f} max {c['max']}, "
              f"max displacement {1e3 * r['max_displacement_m']:.3f} mm")
    print(f"wrote {out} and {vtk_dir}")
    return 0
