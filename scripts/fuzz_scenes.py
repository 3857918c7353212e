#!/usr/bin/env python3
"""Bad-input sweep over the scenes: every numeric leaf of every scene YAML (lists of up to four
entries element by element), overridden with `--set`, must give a clean outcome — exit 0, 1 (a
check failed) or 2 (one message naming the field) — never a panic, another exit code or a hang.

  python3 scripts/fuzz_scenes.py check [SCENE.yaml ...]   `grainflow check` with 0, -1, 1e30, NaN, inf, "abc"
  python3 scripts/fuzz_scenes.py run [SCENE.yaml ...]     `grainflow run` of a short span with 1e30, 1e-30, 0, -1
  python3 scripts/fuzz_scenes.py drop [SCENE.yaml ...]    `grainflow check` of the scene with one key removed, for every key

Defaults: every `scenarios/*.yaml` but `rocket_plume.yaml` (the full-resolution plume). The run
mode runs each scene to 1 % of its end_time (at least 1e-4 s; `SHORT=seconds` overrides it, e.g.
SHORT=0.003 for the SPH scenes, whose builds settle) with a per-run limit of `LIMIT` seconds (40;
a timeout is reported, so check it against the scene's own run time). Prints one JSON line per
bad outcome and `done SCENE` per scene. Session 28: 26 scenes, about 1.5 h for both modes on two
cores; it found five settings that ran for ever (a window or output interval of 1e-30 s, an
oscillator's 6e-17 s step, a shear cell 1e30 diameters wide), all refused by name since.
"""
import json, os, subprocess, sys, glob, tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BIN = os.environ.get("BIN", os.path.join(ROOT, "target", "release", "grainflow"))
VALUES = {"check": ["0", "-1", "1.0e30", ".nan", ".inf", '"abc"'], "run": ["1.0e30", "1.0e-30", "0", "-1"], "drop": [None]}


def keys(node, path=()):
    """Every mapping key as a path of keys and list indices."""
    if isinstance(node, dict):
        for k, v in node.items():
            yield path + (k,)
            yield from keys(v, path + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from keys(v, path + (i,))


def without(tree, path):
    import copy

    t = copy.deepcopy(tree)
    node = t
    for p in path[:-1]:
        node = node[p]
    del node[path[-1]]
    return t


def leaves(node, path=""):
    if isinstance(node, dict):
        for k, v in node.items():
            yield from leaves(v, f"{path}.{k}" if path else k)
    elif isinstance(node, list):
        if len(node) <= 4:
            for i, v in enumerate(node):
                yield from leaves(v, f"{path}[{i}]")
    elif isinstance(node, (int, float)) and not isinstance(node, bool):
        yield path


def main():
    import yaml

    mode = sys.argv[1] if len(sys.argv) > 1 else "check"
    if mode not in VALUES:
        sys.exit(__doc__)
    scenes = [os.path.abspath(s) for s in sys.argv[2:]] or sorted(
        s for s in glob.glob(os.path.join(ROOT, "scenarios", "*.yaml")) if not s.endswith("/rocket_plume.yaml")
    )
    limit = float(os.environ.get("LIMIT", "40"))
    work = tempfile.mkdtemp(prefix="grainflow-fuzz-")
    for sc in scenes:
        d = yaml.safe_load(open(sc))
        end = float(d["schedule"]["end_time"])
        short = float(os.environ.get("SHORT", min(end, max(end * 0.01, 1e-4))))
        if mode == "drop":
            import yaml as y

            for path in keys(d):
                f = os.path.join(work, "drop.yaml")
                with open(f, "w") as fh:
                    y.safe_dump(without(d, path), fh)
                try:
                    r = subprocess.run([BIN, "check", f], capture_output=True, text=True, timeout=limit, cwd=work)
                    rc, err = r.returncode, (r.stderr + r.stdout)
                except subprocess.TimeoutExpired:
                    rc, err = "timeout", ""
                if rc not in (0, 2) or "panicked" in err or (rc == 2 and len(err.strip().splitlines()) != 1):
                    print(json.dumps({"scene": sc, "drop": [str(x) for x in path], "rc": rc, "tail": err[-400:]}), flush=True)
            print("done", os.path.relpath(sc, ROOT), flush=True)
            continue
        for p in leaves(d):
            if mode == "run" and (p.startswith("schedule.end_time") or p.startswith("output")):
                continue
            for v in VALUES[mode]:
                cmd = [BIN, mode, sc, "--set", f"{p}={v}"]
                if mode == "run":
                    cmd += ["--quiet", "--log", "error", "--out", os.path.join(work, "run.h5"), "--set", f"schedule.end_time={short}"]
                try:
                    r = subprocess.run(cmd, capture_output=True, text=True, timeout=limit, cwd=work)
                    rc, err = r.returncode, (r.stderr + r.stdout)
                except subprocess.TimeoutExpired:
                    rc, err = "timeout", ""
                if rc not in (0, 1, 2) or "panicked" in err:
                    print(json.dumps({"scene": sc, "path": p, "value": v, "rc": rc, "tail": err[-400:]}), flush=True)
        print("done", os.path.relpath(sc, ROOT), flush=True)


if __name__ == "__main__":
    main()
