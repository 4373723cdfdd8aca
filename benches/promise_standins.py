#!/usr/bin/env python3
"""Issue #21's promise scored on simulated stand-ins, through the CLI as a
scorer would (docs/benchmarks.md, "Session 15: the promise on stand-ins").

    python3 benches/promise_standins.py AXCAL a  --seeds 1,2,3 --scenario none|small [--work DIR]
    python3 benches/promise_standins.py AXCAL b  --seeds 1    --poses 3000 [--models geo,auto,autodrift,expert]

Case a: a FANUC-type 6R arm (`--preset industrial6`), 3 SMRs, 36 free
poses, leave-one-pose-out: for each pose i, `identify` on the other 35
(their order kept), then `verify` on a file holding pose i-1 (unscored:
`direction` learns its approach from it) and pose i. Case b: a UR10-type
arm (`--preset ur-like`), POSES random poses, one target, a smooth table
per joint, a warm-up drift and a step, reading noise with commanded
columns; every 5th pose held out (its time and command kept).

Per-point errors are recomputed here from verify's `after_xyz` (the norm
of measured − predicted), never taken from its summary; the printed
expected held-out error is read from the result's
`terms.selection.nested` (`expected`, `expected_se`). Standard library
only. Prints one JSON line per (case, seed, model).
"""
import argparse
import csv
import json
import math
import os
import subprocess
import sys
import time


def run(cmd):
    t0 = time.time()
    r0 = os.times()
    p = subprocess.run(cmd, capture_output=True, text=True)
    r1 = os.times()
    if p.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)}: exit {p.returncode}\n{p.stderr[-2000:]}")
    cpu = (r1.children_user - r0.children_user) + (r1.children_system - r0.children_system)
    return p, time.time() - t0, cpu


def read_csv(path):
    with open(path) as f:
        lines = [l for l in f if not l.startswith("#")]
    rows = list(csv.reader(lines))
    return rows[0], rows[1:]


def write_csv(path, header, rows):
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        w.writerows(rows)


def group_poses(rows):
    order, by = [], {}
    for r in rows:
        if r[0] not in by:
            by[r[0]] = []
            order.append(r[0])
        by[r[0]].append(r)
    return order, by


def point_errors(verify_json, scored_poses):
    with open(verify_json) as f:
        v = json.load(f)
    out = []
    for p in v["points"]:
        if p["pose"] in scored_poses:
            x = p["after_xyz"]
            out.append(math.sqrt(x[0] ** 2 + x[1] ** 2 + x[2] ** 2))
    return out


def expected_of(result_json):
    with open(result_json) as f:
        r = json.load(f)
    t = r.get("terms") or {}
    n = (t.get("selection") or {}).get("nested")
    if not n:
        return None
    return {
        "expected": n["expected"],
        "expected_se": n["expected_se"],
        "kept_geometric": n["kept_geometric"],
        # terms.model names auto's tables and drift too (since session 16): its terms only here, the sections after
        "model": ",".join(x for x in [i for i in (t.get("model") or "").split(",")
                                       if i and i != "none" and not i.startswith("drift:") and ":curve" not in i]
                          + [f"{c['joint']}:curve" for c in (r.get("joint_tables") or {}).get("tables", [])]
                          + (["drift"] if r.get("drift") else []) + (["latent"] if r.get("joint_angles") else []) if x) or "none",
        "geometric_mean": n["geometric_mean"],
    }


def mean_se(xs, groups=None):
    n = len(xs)
    m = sum(xs) / n
    if groups is None:
        groups = list(range(n))
    sums = {}
    for x, g in zip(xs, groups):
        s = sums.setdefault(g, [0.0, 0])
        s[0] += x
        s[1] += 1
    k = len(sums)
    ss = sum((s - c * m) ** 2 for s, c in sums.values())
    return m, math.sqrt(ss * k / (k - 1)) / n


def case_a(ax, seed, scenario, work, noise, extra):
    d = os.path.join(work, f"a-{scenario}-{seed}")
    os.makedirs(d, exist_ok=True)
    inject = []
    if scenario in ("small", "small-outliers"):
        # small true terms a FANUC-type arm carries: backlash on joints 2, 3, an eccentricity on 1, a gear ratio on 6
        inject = ["2:direction=0.004", "3:direction=0.003", "1:harmonic1=0.003,-0.002", "6:scale=2e-4"]
    elif scenario == "rough":
        # what no term family is: fine tables on joints 1-3 (periods 15-40°) and a per-pose repeatability
        inject = ["1:curve=0.006,25", "2:curve=0.008,40,1", "3:curve=0.006,15,2"]
    cmd = [ax, "simulate", "--preset", "industrial6", "--out-dir", d, "--seed", str(seed), "--targets", "3",
           "--readings", "--free-poses", "36", "--noise", str(noise), "--validation", "3", "--range-deg", "120"]
    for i in inject:
        cmd += ["--inject", i]
    if scenario == "rough":
        cmd += ["--pose-repeatability", "0.03"]
    if scenario in ("outliers", "small-outliers"):
        # gross points (0.5-5 mm off) at the rate a real run's beam breaks and mis-assigned SMRs leave
        cmd += ["--outliers", "0.02"]
    run(cmd)
    header, rows = read_csv(os.path.join(d, "measurements.csv"))
    order, by = group_poses(rows)
    models = {"geo": ["--terms", "none"], "auto": ["--terms", "auto"]}
    # the expert knows the truth's families: the injected set (tables: a curve on each of their joints, GCV)
    if scenario in ("small", "small-outliers"):
        models["expert"] = ["--terms", "1:harmonic1,2:direction,3:direction,6:scale"]
    elif scenario == "rough":
        models["expert"] = ["--terms", "1:curve,2:curve,3:curve"]
    errs = {m: [] for m in models}
    groups = []
    expect = []
    cpu_auto = 0.0
    for i, pid in enumerate(order):
        cal = [r for q in order if q != pid for r in by[q]]
        write_csv(os.path.join(d, "cal.csv"), header, cal)
        val = (by[order[i - 1]] if i > 0 else []) + by[pid]
        write_csv(os.path.join(d, "val.csv"), header, val)
        for m, opts in models.items():
            res = os.path.join(d, f"{m}.json")
            _, _, cpu = run([ax, "identify", "--robot", os.path.join(d, "robot.toml"), "--measurements",
                             os.path.join(d, "cal.csv"), "--out", res] + opts + extra)
            if m == "auto":
                cpu_auto += cpu
                expect.append(expected_of(res))
            vj = os.path.join(d, f"{m}-v.json")
            run([ax, "verify", "--robot", os.path.join(d, "robot.toml"), "--result", res,
                 "--measurements", os.path.join(d, "val.csv"), "--out", vj])
            e = point_errors(vj, {pid})
            errs[m].extend(e)
            if m == "geo":
                groups.extend([i] * len(e))
    g, gse = mean_se(errs["geo"], groups)
    a, ase = mean_se(errs["auto"], groups)
    dd = [x - y for x, y in zip(errs["geo"], errs["auto"])]
    gain, gain_se = mean_se(dd, groups)
    ex = sum(e["expected"] for e in expect) / len(expect)
    exse = sum(e["expected_se"] for e in expect) / len(expect)
    kept = sum(1 for e in expect if e["kept_geometric"])
    models_chosen = {}
    for e in expect:
        models_chosen[e["model"]] = models_chosen.get(e["model"], 0) + 1
    xp = {}
    if "expert" in errs:
        x, xse = mean_se(errs["expert"], groups)
        xp = {"expert": round(x, 5), "expert_se": round(xse, 5)}
    print(json.dumps({"case": f"a-{scenario}", "seed": seed, "geometric": round(g, 5), "geometric_se": round(gse, 5), **xp,
                      "auto": round(a, 5), "auto_se": round(ase, 5), "gain": round(gain, 5), "gain_se": round(gain_se, 5),
                      "expected_mean": round(ex, 5), "expected_se_mean": round(exse, 5),
                      "expected_over_measured": round(ex / a, 4), "kept_geometric": f"{kept}/{len(expect)}",
                      "models": models_chosen, "auto_cpu_s_per_fit": round(cpu_auto / len(order), 2)}), flush=True)


def case_b(ax, seed, work, poses, models_wanted, noise):
    d = os.path.join(work, f"b-{seed}-{poses}")
    os.makedirs(d, exist_ok=True)
    # periods 12-90°, amplitudes 0.026-0.041° (65-105″ rms: A = rms·√2), joints 1-3 the largest
    curves = ["1:curve=0.041,20", "2:curve=0.038,45,1", "3:curve=0.035,12,2",
              "4:curve=0.030,30", "5:curve=0.027,60,1", "6:curve=0.026,90,2"]
    if not os.path.exists(os.path.join(d, "measurements.csv")):
        cmd = [ax, "simulate", "--preset", "ur-like", "--out-dir", d, "--seed", str(seed), "--targets", "1",
               "--readings", "--free-poses", str(poses), "--range-deg", "300", "--noise", str(noise),
               "--reading-noise-arcsec", "25", "--drift-mm", "0.1", "--drift-poses", "100",
               "--drift-step-mm", "0.07", "--drift-step-at", str(int(poses * 0.6)), "--validation", "1"]
        for c in curves:
            cmd += ["--inject", c]
        run(cmd)
        header, rows = read_csv(os.path.join(d, "measurements.csv"))
        order, by = group_poses(rows)
        cal = [r for k, p in enumerate(order) if k % 5 != 4 for r in by[p]]
        val = [r for k, p in enumerate(order) if k % 5 == 4 for r in by[p]]
        write_csv(os.path.join(d, "cal.csv"), header, cal)
        write_csv(os.path.join(d, "val.csv"), header, val)
    _, vrows = read_csv(os.path.join(d, "val.csv"))
    scored = {r[0] for r in vrows}
    all_models = {
        "geo": ["--terms", "none"],
        "auto": ["--terms", "auto"],
        "autodrift": ["--terms", "auto", "--drift", "auto"],
        "expert": ["--terms", "curve:2deg", "--drift", "8", "--drift-breaks", "auto", "--joint-angles", "latent"],
    }
    for m in models_wanted:
        res = os.path.join(d, f"{m}.json")
        _, wall, cpu = run(["nice", "-n", "10", ax, "identify", "--robot", os.path.join(d, "robot.toml"),
                            "--measurements", os.path.join(d, "cal.csv"), "--out", res] + all_models[m])
        vj = os.path.join(d, f"{m}-v.json")
        run([ax, "verify", "--robot", os.path.join(d, "robot.toml"), "--result", res,
             "--measurements", os.path.join(d, "val.csv"), "--out", vj])
        e = point_errors(vj, scored)
        mean, se = mean_se(e)
        ex = expected_of(res)
        row = {"case": "b", "seed": seed, "poses": poses, "model": m, "measured": round(mean, 5), "measured_se": round(se, 5),
               "wall_s": round(wall, 1), "cpu_s": round(cpu, 1)}
        if ex:
            row.update({"expected": round(ex["expected"], 5), "expected_se": round(ex["expected_se"], 5),
                        "expected_over_measured": round(ex["expected"] / mean, 4), "chosen": ex["model"],
                        "kept_geometric": ex["kept_geometric"]})
        print(json.dumps(row), flush=True)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("axcal")
    ap.add_argument("case", choices=["a", "b"])
    ap.add_argument("--seeds", default="1")
    ap.add_argument("--scenario", default="none")
    ap.add_argument("--work", default="/tmp/promise-standins")
    ap.add_argument("--noise", type=float, default=None)
    ap.add_argument("--poses", type=int, default=3000)
    ap.add_argument("--models", default="geo,auto,autodrift,expert")
    a = ap.parse_args()
    ax = os.path.abspath(a.axcal)
    for s in [int(x) for x in a.seeds.split(",")]:
        if a.case == "a":
            case_a(ax, s, a.scenario, a.work, a.noise if a.noise is not None else 0.1, [])
        else:
            case_b(ax, s, a.work, a.poses, a.models.split(","), a.noise if a.noise is not None else 0.02)


if __name__ == "__main__":
    sys.exit(main())
