#!/usr/bin/env python3
"""How a material's properties converge with the number of grains across the specimen.

    bench/resolution_study.py STUDY.json [--out DIR] [--jobs J]

A study file names a material (a genesis scenario), the lab tests that measure it, the grain-size
multipliers to run (material.cm_Dmult: smaller grains, more of them across the same specimen),
the keys that scale with the grains (installation gaps, initial gaps: so that each multiplier
makes the same material at another grain size) and the realizations (packing seeds). For each
multiplier and realization it runs the genesis once, then every test on that specimen, with
build/grainlab. It writes DIR/results.csv (one row per run) and DIR/table.md: each property's
mean and SD over the realizations at each resolution, in grains across the specimen (its width
over the mean grain diameter), and its difference from the finest resolution's mean.

Only the Python standard library is used; docs/calibration.md ("Resolution") has the tables this
makes and the study files are in bench/resolution/.
"""
import argparse
import concurrent.futures
import json
import math
import os
import pathlib
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent
BIN = ROOT / "build" / "grainlab"

# Summary keys of each test kind, and the property each gives.
PROPERTIES = {
    "compression": [("ucs_Pa", "UCS"), ("young_modulus_Pa", "E"), ("poisson_ratio", "nu"),
                    ("crack_initiation_stress_Pa", "crack_initiation")],
    "diametral": [("bts_Pa", "BTS")],
    "tension": [("tensile_strength_Pa", "tensile_strength")],
}


def run(args, log):
    with open(log, "w") as f:
        return subprocess.run([str(BIN)] + args, stdout=f, stderr=subprocess.STDOUT).returncode


def scaled_sets(study, mult):
    sets = [f"material.cm_Dmult={mult!r}"]
    for key, value in study.get("scale_with_grains", {}).items():
        sets.append(f"{key}={value * mult!r}")
    return sets + study.get("set", [])


def genesis(study, out, mult, r):
    d = out / f"m{mult}" / f"r{r}"
    g = d / "genesis"
    if (g / "summary.json").exists():
        return d, json.loads((g / "summary.json").read_text())
    d.mkdir(parents=True, exist_ok=True)
    args = ["run", str(ROOT / study["material"]), "--out", str(g), "--threads", "1",
            "--set", f"packing.pk_seed={study.get('seed', 10000) + r}", "--set", "output.snapshots=false",
            "--set", "output.report=false", "--set", 'output.progress="off"']
    for s in scaled_sets(study, mult):
        args += ["--set", s]
    if run(args, d / "genesis.log") != 0:
        return d, None
    return d, json.loads((g / "summary.json").read_text())


def test(study, d, gsum, t):
    """One lab test on the genesis' specimen: the test scenario with its [specimen] pointed at it."""
    import tomllib  # Python 3.11
    spec = d / "genesis" / gsum["specimen_file"]
    text = (ROOT / t["scenario"]).read_text()
    sc = tomllib.loads(text)
    kind = next(k for k in ("compression", "diametral", "tension") if k in sc)
    out = d / t["name"]
    if not (out / "summary.json").exists():
        lines, skip = [], False
        for line in text.splitlines():
            s = line.strip()
            if s.startswith("["):
                skip = s == "[specimen]"
                if skip:
                    lines.append("[specimen]")
                    lines.append(f'file = "{spec}"')
                    for k in ("carve", "carve_W", "carve_H", "carve_D"):
                        if k in sc.get("specimen", {}):
                            v = sc["specimen"][k]
                            lines.append(f'{k} = "{v}"' if isinstance(v, str) else f"{k} = {v!r}")
                    continue
            if not skip:
                lines.append(line)
        f = d / f"{t['name']}.toml"
        f.write_text("\n".join(lines) + "\n")
        args = ["run", str(f), "--out", str(out), "--threads", "1", "--set", "output.snapshots=false",
                "--set", "output.report=false", "--set", 'output.progress="off"']
        for s in t.get("set", []):
            args += ["--set", s]
        if run(args, d / f"{t['name']}.log") != 0:
            return kind, None
    return kind, json.loads((out / "summary.json").read_text())


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("study")
    ap.add_argument("--out")
    ap.add_argument("--jobs", type=int, default=2)
    a = ap.parse_args()
    study = json.loads(pathlib.Path(a.study).read_text())
    out = pathlib.Path(a.out or ROOT / "runs" / ("resolution_" + pathlib.Path(a.study).stem))
    out.mkdir(parents=True, exist_ok=True)
    reals = study.get("realizations", 3)
    rows = []

    def one(mult, r):
        d, g = genesis(study, out, mult, r)
        if g is None:
            return [(mult, r, None, "genesis", "failed", math.nan, math.nan)]
        res = []
        for t in study["tests"]:
            kind, s = test(study, d, g, t)
            width = t.get("width", study.get("width"))
            across = width / g["microstructure"]["d_avg"] if width else math.nan
            for key, prop in PROPERTIES[kind]:
                v = s.get(key, math.nan) if s else math.nan
                res.append((mult, r, g["grains"], t["name"], prop, across, v))
        return res

    with concurrent.futures.ThreadPoolExecutor(max_workers=a.jobs) as ex:
        futs = [ex.submit(one, m, r) for m in study["multipliers"] for r in range(reals)]
        for f in futs:
            rows += f.result()
    with open(out / "results.csv", "w") as f:
        f.write("multiplier,realization,grains,test,property,grains_across,value\n")
        for row in rows:
            f.write(",".join(str(x) for x in row) + "\n")
    # The table: mean +- SD per property and resolution, and the change from the finest.
    props = sorted({(t, p) for _, _, _, t, p, _, _ in rows if p != "failed"}, key=lambda x: (x[0], x[1]))
    mults = sorted(study["multipliers"], reverse=True)
    finest = mults[-1]
    lines = ["| test | property | " + " | ".join(f"D_mult {m}" for m in mults) + " |",
             "| --- | --- | " + " | ".join("---" for _ in mults) + " |"]
    for t, p in props:
        cells, ref = [], None
        stats = {}
        for m in mults:
            v = [x[6] for x in rows if x[0] == m and x[3] == t and x[4] == p and isinstance(x[6], float) and math.isfinite(x[6])]
            across = [x[5] for x in rows if x[0] == m and x[3] == t and x[4] == p and math.isfinite(x[5])]
            grains = [x[2] for x in rows if x[0] == m and x[3] == t and x[4] == p and x[2]]
            if not v:
                stats[m] = None
                continue
            mu = sum(v) / len(v)
            sd = math.sqrt(sum((y - mu) ** 2 for y in v) / (len(v) - 1)) if len(v) > 1 else 0.0
            stats[m] = (mu, sd, sum(across) / len(across) if across else math.nan, sum(grains) / len(grains) if grains else 0)
        ref = stats.get(finest)
        for m in mults:
            st = stats[m]
            if st is None:
                cells.append("failed")
                continue
            mu, sd, across, grains = st
            scale = 1e6 if p in ("UCS", "BTS", "tensile_strength", "crack_initiation") else 1e9 if p == "E" else 1.0
            unit = " MPa" if scale == 1e6 else " GPa" if scale == 1e9 else ""
            diff = f", {100 * (mu / ref[0] - 1):+.1f}%" if ref and ref[0] and m != finest else ""
            cells.append(f"{mu / scale:.3g} +- {sd / scale:.2g}{unit} ({across:.0f} across, {grains:.0f} grains{diff})")
        lines.append(f"| {t} | {p} | " + " | ".join(cells) + " |")
    (out / "table.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
