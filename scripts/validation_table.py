#!/usr/bin/env python3
"""Turns `grainflow validate --json FILE` output into the README's validation table (markdown)."""
import json
import sys


def num(x):
    return "NaN" if x is None else f"{x:.4g}"


rows = json.load(open(sys.argv[1]))
crit = {"absolute": "abs err ≤ {t}", "relative": "rel err ≤ {t}", "at_most": "≤ reference", "at_least": "≥ reference"}
print("| check | measured | reference | criterion | wall s | result |")
print("|---|---|---|---|---|---|")
for r in rows:
    c = crit.get(r["kind"], r["kind"]).format(t=f"{r['tol']:.3g}")
    print(f"| `{r['name']}` | {num(r['measured'])} | {num(r['reference'])} | {c} | {r['wall_s']:.2f} | {'PASS' if r['pass'] else 'FAIL'} |")
