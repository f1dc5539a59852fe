"""Plain-text summaries for the terminal (mm and % at this boundary)."""
from __future__ import annotations


def _row(label, values, fmt="{:7.2f}"):
    return f"{label:<14}" + "".join(fmt.format(v) if v is not None else "      -" for v in values)


def _profile(block, title):
    lines = [title, _row("sleeper", block["sleepers"], "{:>7}")]
    lines.append(_row("ratio %", block["ratio_pct"]))
    if "ci95_pct" in block:
        lines.append(_row("  95% low", [c[0] for c in block["ci95_pct"]]))
        lines.append(_row("  95% high", [c[1] for c in block["ci95_pct"]]))
    lines.append(f"{'reduced':<14}{block.get('reduced', '')}  ({', '.join(block.get('reduced_sleepers', []))})")
    return lines


def print_share(js: dict) -> None:
    out = [f"passages: {js['n_passages']}"]
    for p in js["passages"]:
        crew = "" if p["speed_kmh_crew"] is None else f" (crew {p['speed_kmh_crew']:.0f})"
        out.append(f"  {p['passage']:<8} dir {p['direction']:+d}  {p['speed_kmh']:6.1f} km/h{crew}  {p['consist']}")
    out += _profile(js["single"], "single axle (influence line, every axle)")
    if "paper" in js["single"]:
        out += _profile(js["single"]["paper"], "single axle (paper's procedure)")
    if "ratio_pct" in js["dual"]:
        out += _profile(js["dual"], "dual axle (influence line, bogie superposed)")
        for key in ("paper", "direct"):
            if key in js["dual"]:
                out += _profile(js["dual"][key], f"dual axle ({js['dual'][key]['method']})")
    m = js.get("models", {})
    if "eq1_single" in m:
        out.append(f"Eq. 1 sigma = {m['eq1_single']['sigma_m']:.3f} m (se {m['eq1_single']['sigma_stderr_m']:.3f})")
    if "winkler" in m:
        w = m["winkler"]
        out.append(f"Winkler: u = {w['u_N_m2'] / 1e6:.1f} MN/m2, beta = {w['beta_1_m']:.3f} 1/m, rmse {w['rmse_mm']:.3f} mm")
    for r in js.get("rail_seat_check", []):
        out.append(f"rail seat {r['channel']}: direct {r['share_direct_pct']:.1f} % vs displacement "
                   f"{r['share_from_displacement_pct']:.1f} % (diff {r['difference_pct']:+.1f})")
    print("\n".join(out))


def print_compare(js: dict, a: str, b: str) -> None:
    out = [f"difference = {b} minus {a}"]
    for key in ("single", "dual"):
        d = js["difference"].get(key)
        if not d:
            continue
        out.append(f"{key} axle")
        out.append(_row("sleeper", d["sleepers"], "{:>7}"))
        out.append(_row("difference %", d["difference_pct"]))
        if "ci95_pct" in d:
            out.append(_row("  95% low", [c[0] for c in d["ci95_pct"]]))
            out.append(_row("  95% high", [c[1] for c in d["ci95_pct"]]))
    print("\n".join(out))
