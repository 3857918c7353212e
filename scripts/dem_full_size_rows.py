#!/usr/bin/env python3
"""Tables of the full-size simple-shear sweep (issue 3, validation 6) from its results file.

Reads solvers/dem/docs/simple_shear_10k.txt (one row per finished inertial number, written by
grainflow_dem::shear_results) and rewrites, from it alone:
  - the table between the markers `<!-- full-size rows -->` and `<!-- /full-size rows -->` in
    solvers/dem/README.md;
  - the measured cell of the `| dem 6 (full size)` row of README.md's validation table (the
    points present, those missing, and the per-point wall times).
Usage: python3 scripts/dem_full_size_rows.py [--print]   (--print: only print the table)
"""
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
RESULTS = os.path.join(ROOT, "solvers/dem/docs/simple_shear_10k.txt")
PLAN = ["0.5", "0.2", "0.1", "0.05", "0.02", "0.01", "0.005", "0.002", "0.001"]


def rows():
    lines = [l for l in open(RESULTS) if l.strip() and not l.startswith("#")]
    head = lines[0].split()
    out = []
    for l in lines[1:]:
        d = dict(zip(head, l.split()))
        f = lambda k: float(d[k])
        out.append(dict(
            target=f("I_target"), I=f("I"), mu=f("mu_4.7"), mu_se=f("mu_se"),
            ratio=f("mu_4.6") / f("mu_4.7"), ratio_se=f("ratio_se"),
            walls=f("sigma_yy") / (0.5 * (f("s_wall") + f("s_bot"))),
            phi=f("phi"), z=f("Z"), gn=f("Gn/G~"), gs=f("Gs|.|/G~"), fsl=f("sliding"),
            wall=f("wall_s"), threads=d["threads"], commit=d["commit"], hd=f("H/d")))
    out.sort(key=lambda r: -r["target"])
    return out


def table(rs):
    t = ["| target | I | μ (4.7) ± s.e. | μ(4.6)/μ(4.7) ± s.e. | σ_yy / walls | φ | Z | ⟨Γ_n⟩/Γ̃ | ⟨Γ_s⟩/Γ̃ (eq. 4.8) | f_sl | wall_s | threads | commit |",
         "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rs:
        t.append(f"| {r['target']:g} | {r['I']:.3g} | {r['mu']:.4f} ± {r['mu_se']:.4f} | {r['ratio']:.4f} ± {r['ratio_se']:.4f} | "
                 f"{r['walls']:.4f} | {r['phi']:.4f} | {r['z']:.3f} | {r['gn']:.3g} | {r['gs']:.3g} | {r['fsl']:.3f} | "
                 f"{r['wall']:.0f} | {r['threads']} | {r['commit']} |")
    return "\n".join(t)


def missing(rs):
    have = [r["target"] for r in rs]
    return [t for t in PLAN if not any(abs(float(t) - h) <= 1e-9 * float(t) for h in have)]


def readme_cell(rs):
    meas = "; ".join(
        f"I = {r['I']:.3g} (target {r['target']:g}): μ(4.6)/μ(4.7) {r['ratio']:.4f} ± {r['ratio_se']:.4f}, "
        f"μ {r['mu']:.3f}, φ {r['phi']:.3f}, Z {r['z']:.2f}, σ_yy/walls {r['walls']:.3f}" for r in rs)
    miss = missing(rs)
    tail = f" Missing: I = {', '.join(miss)}." if miss else " All nine present."
    return f"**{len(rs)} of 9 points**: {meas}.{tail} Table: `solvers/dem/README.md` (`python3 scripts/dem_full_size_rows.py`)"


def replace_between(path, start, end, body):
    s = open(path).read()
    i, j = s.index(start) + len(start), s.index(end)
    open(path, "w").write(s[:i] + "\n" + body + "\n" + s[j:])


def main():
    rs = rows()
    if "--print" in sys.argv:
        print(table(rs))
        return
    replace_between(os.path.join(ROOT, "solvers/dem/README.md"),
                    "<!-- full-size rows -->", "<!-- /full-size rows -->", table(rs))
    p = os.path.join(ROOT, "README.md")
    lines = open(p).read().split("\n")
    k = next(i for i, l in enumerate(lines) if l.startswith("| dem 6 (full size)"))
    cells = lines[k].split(" | ")
    # cells: [check, measured, reference, time, status]
    cells[1] = readme_cell(rs)
    times = ", ".join(f"I = {r['target']:g} {r['wall']:.0f} s ({r['threads']} thr.)" for r in rs)
    cells[3] = f"per point (rows' wall_s; load 2–9): {times}"
    cells[4] = ("FAIL (points missing; those measured pass) |" if missing(rs)
                else "see `validate dem` |")
    lines[k] = " | ".join(cells)
    open(p, "w").write("\n".join(lines))
    print(table(rs))
    print("missing:", missing(rs))


if __name__ == "__main__":
    main()
