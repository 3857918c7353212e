#!/usr/bin/env python3
"""Eq. 5.31 refitted on shorter spans of an inclined-plane run, and the Bagnold R² over all bins
and over the bulk bins.

Reads the output of `cargo test --release -p grainflow-sph --lib
inclined_plane::explore::explore_incline -- --exact --ignored --nocapture` (its `t .. v ..`
lines, every 0.1 s, and its `z .. v .. n ..` profile) and prints, for spans ending at 5, 10, 15,
20 and 40 s, the eq. 5.31 parameters `ā = a + (b − a)/(c/t + 1)` fitted from the maximum
acceleration on (0.1 s backward differences; `c` on the same logarithmic grid as
`inclined_plane::fit_bulk_acceleration`, here to 1e3 s), the least-squares slope of the bulk
velocity over the last second, and the R² of eq. 5.30 with a slip offset.
usage: python3 scripts/incline_fit_spans.py LOG [LOG...]
"""
import math
import re
import sys


def fit(t, acc, cmax):
    best = None
    for k in range(int(round(30 * math.log10(cmax / 1e-3))) + 1):
        c = 1e-3 * 10 ** (k / 30)
        s11 = s12 = s22 = r1 = r2 = 0.0
        for ti, ai in zip(t, acc):
            s = ti / (c + ti)
            s11 += (1 - s) ** 2
            s12 += (1 - s) * s
            s22 += s * s
            r1 += (1 - s) * ai
            r2 += s * ai
        det = s11 * s22 - s12 * s12
        if abs(det) < 1e-300:
            continue
        a = (r1 * s22 - r2 * s12) / det
        b = (s11 * r2 - s12 * r1) / det
        sse = sum((a + (b - a) * ti / (c + ti) - ai) ** 2 for ti, ai in zip(t, acc))
        if best is None or sse < best[0]:
            best = (sse, (a, b, c))
    return best[1]


def r2(profile, h):
    x = [h ** 1.5 - max(h - z, 0.0) ** 1.5 for z, _ in profile]
    y = [v for _, v in profile]
    n = len(x)
    mx, my = sum(x) / n, sum(y) / n
    sxx = sum((a - mx) ** 2 for a in x)
    sxy = sum((a - mx) * (b - my) for a, b in zip(x, y))
    syy = sum((b - my) ** 2 for b in y)
    return sxy * sxy / (sxx * syy)


for path in sys.argv[1:]:
    lines = open(path).read().splitlines()
    tv = [(float(m[1]), float(m[2])) for m in (re.match(r"t (\S+) v (\S+)$", l) for l in lines) if m]
    prof = [(float(m[1]), float(m[2])) for m in (re.match(r"z (\S+) v (\S+) n", l) for l in lines) if m]
    ta = [tv[i][0] for i in range(1, len(tv))]
    acc = [(tv[i][1] - tv[i - 1][1]) / (tv[i][0] - tv[i - 1][0]) for i in range(1, len(tv))]
    i0 = max(range(len(acc)), key=lambda i: acc[i])
    print(f"{path}: {len(tv)} samples to {tv[-1][0]} s, maximum acceleration at {ta[i0]} s")
    for span in (5, 10, 15, 20, 40):
        sel = [(t, a) for t, a in zip(ta[i0:], acc[i0:]) if t <= span + 1e-9]
        if len(sel) < 5 or sel[-1][0] < span - 0.2:
            continue
        a, b, c = fit([s[0] for s in sel], [s[1] for s in sel], 1e3)
        print(f"  eq. 5.31 to {span:2d} s: a {a:.4f} b {b:.5f} c {c:.3f}")
    last = [(t, v) for t, v in tv if t >= tv[-1][0] - 1.0 - 1e-9]
    mt = sum(t for t, _ in last) / len(last)
    mv = sum(v for _, v in last) / len(last)
    slope = sum((t - mt) * (v - mv) for t, v in last) / sum((t - mt) ** 2 for t, _ in last)
    print(f"  bulk-velocity slope over the last second {slope:.5f} m/s²")
    if prof:
        h = prof[-1][0] + 0.005
        bulk = [p for p in prof if 0.02 < p[0] < h - 0.02]
        print(f"  Bagnold R² all bins {r2(prof, h):.4f}, bulk bins {r2(bulk, h):.4f}")
