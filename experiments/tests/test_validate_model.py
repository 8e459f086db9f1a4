#!/usr/bin/python3
"""Test of experiments/validate_model.py (issue 13, item 3).

Part 1, always (a few seconds): a fake radixk-sim with --engine stands in;
its total_s is a known function of the point and the engine, so the test
computes what the report must say by itself (errors, median, 95th
percentile, worst, each cell's best k per engine and SMPI's gap where they
differ, the balancing decisions, the PASS/FAIL of each target) and compares
with points.csv, cells.csv, lb.csv and report.md. It also checks: SMPI
records given with --smpi-records fill the grid's SMPI side (not simulated
again) and add points outside the grid (the model runs them, also in the
scale benchmark's format); a rerun simulates nothing; a simulator without
--engine, an unknown engine and a missing --smpi-records file are one error
each before anything runs.

Part 2, with an argument (the path of a radixk-sim that has --engine
model): the real slice, lens p = 8, k in {2, 8}, 4 MP, synthetic, lb off
and on, 1 seed, against both engines (8 simulations, seconds): every point
has both engines' records, the model's say "engine": "model", and the
report's numbers are those of the records.

  test_validate_model.py [RADIXK_SIM]
"""

import csv
import json
import os
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
EXP = os.path.dirname(HERE)
SCRIPT = os.path.join(EXP, "validate_model.py")
sys.path.insert(0, EXP)

from radixk_exp import sweep  # noqa: E402

# The fake's times: SMPI's = base(k) + seed / 100 + the balancing shift; the
# model's = SMPI's * (1 + ERR). Chosen so that lens lb off picks k = 8 in
# SMPI and k = 4 in the model (a 5.6% gap in SMPI: over the 3% target), every
# other cell agrees, and the balancing decisions differ on lens k = 2 only.
TIMES = r'''
BASE = {2: 1.30, 4: 1.22, 8: 1.15}
LB_SHIFT = {"lens": -0.05, "intrepid": 0.05}
ERR = {("lens", 2, "off"): 0.02, ("lens", 4, "off"): -0.03, ("lens", 8, "off"): 0.04,
       ("lens", 2, "on"): 0.20, ("lens", 4, "on"): 0.01, ("lens", 8, "on"): -0.01,
       ("intrepid", 2, "off"): 0.005, ("intrepid", 4, "off"): 0.0, ("intrepid", 8, "off"): -0.02,
       ("intrepid", 2, "on"): 0.03, ("intrepid", 4, "on"): 0.06, ("intrepid", 8, "on"): 0.01}


def smpi_time(machine, k, lb, seed, mp):
    if k == "auto":
        return 0.5 * mp / 64.0
    return (BASE[k] + seed / 100.0 + (LB_SHIFT[machine] if lb == "on" else 0.0)) * mp / 4.0


def model_time(machine, k, lb, seed, mp):
    if k == "auto":
        return smpi_time(machine, k, lb, seed, mp) * 1.10
    e = ERR[(machine, k, lb)] + (0.001 if seed == 2 else 0.0)
    return smpi_time(machine, k, lb, seed, mp) * (1.0 + e)
'''

FAKE = r'''#!/usr/bin/python3
import json, os, sys
a = sys.argv[1:]
if "--help" in a:
    print("radixk-sim (fake)\n  --machine TEXT\n  --procs INT\n" + ("  --engine TEXT  smpi or model\n" if os.environ.get("FAKE_NO_ENGINE") != "1" else ""))
    sys.exit(0)
opt, i = {}, 0
while i < len(a):
    k = a[i][2:]
    if i + 1 < len(a) and not a[i + 1].startswith("--"):
        opt[k] = a[i + 1]; i += 2
    else:
        opt[k] = True; i += 1
with open(os.environ["FAKE_CALLS"], "a") as f:
    f.write(json.dumps(opt) + "\n")
TIMES_SOURCE
p = int(opt["procs"])
k = opt["k"] if opt["k"] == "auto" else int(opt["k"])
engine = opt.get("engine", "smpi")
args = (opt["machine"], k, opt["lb"], int(opt.get("seed", 1)), float(opt["megapixels"]))
t = model_time(*args) if engine == "model" else smpi_time(*args)
ks = [p] if k == "auto" or k >= p else [k, p // k]
rec = {"ok": True, "total_s": t, "ks": ks, "engine": "smpi" if os.environ.get("FAKE_IGNORES_ENGINE") else engine, "balanced": opt["lb"] in ("on", "auto")}
with open(opt["json"], "w") as f:
    f.write(json.dumps(rec) + "\n")
'''.replace("TIMES_SOURCE", TIMES)

ns = {}
exec(TIMES, ns)

failures = []


def check(cond, what):
    if not cond:
        failures.append(what)
        print("FAIL:", what)
    else:
        print("ok:  ", what)


def run(args, env=None):
    r = subprocess.run(["/usr/bin/python3", SCRIPT] + args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                       text=True, env=env, timeout=300)
    return r.returncode, r.stdout


def read_csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def calls(path):
    if not os.path.exists(path):
        return []
    with open(path) as f:
        return [json.loads(l) for l in f if l.strip()]


def percentile(xs, q):  # written out again on purpose: the test's own arithmetic
    s = sorted(xs)
    pos = (len(s) - 1) * q / 100.0
    lo = int(pos)
    frac = pos - lo
    return s[lo] if frac == 0 else s[lo] * (1 - frac) + s[lo + 1] * frac


def expected(machines, ks, lbs, seeds, mp):
    """What the report must hold, from TIMES alone."""
    pts = []
    for m in machines:
        for lb in lbs:
            for k in ks:
                for s in seeds:
                    sm, mo = ns["smpi_time"](m, k, lb, s, mp), ns["model_time"](m, k, lb, s, mp)
                    pts.append({"m": m, "lb": lb, "k": k, "s": s, "smpi": sm, "model": mo, "err": mo / sm - 1})
    errs = [abs(x["err"]) for x in pts]
    cells = {}
    for m in machines:
        for lb in lbs:
            sm = {k: sum(x["smpi"] for x in pts if x["m"] == m and x["lb"] == lb and x["k"] == k) / len(seeds) for k in ks}
            mo = {k: sum(x["model"] for x in pts if x["m"] == m and x["lb"] == lb and x["k"] == k) / len(seeds) for k in ks}
            bs, bm = min(sm, key=sm.get), min(mo, key=mo.get)
            cells[(m, lb)] = (bs, bm, sm[bm] / sm[bs] - 1)
    lbd = {}
    for m in machines:
        for k in ks:
            def dec(eng):
                on = sum(x[eng] for x in pts if x["m"] == m and x["k"] == k and x["lb"] == "on")
                off = sum(x[eng] for x in pts if x["m"] == m and x["k"] == k and x["lb"] == "off")
                return "on" if on < off else "off"
            lbd[(m, k)] = (dec("smpi"), dec("model"))
    return pts, errs, cells, lbd


def part1(tmp):
    fake = os.path.join(tmp, "radixk-sim")
    with open(fake, "w") as f:
        f.write(FAKE)
    os.chmod(fake, 0o755)
    env = dict(os.environ, FAKE_CALLS=os.path.join(tmp, "calls.jsonl"))
    out = os.path.join(tmp, "out")
    common = ["--sim", fake, "--out", out, "--runs-dir", os.path.join(tmp, "runs"), "--jobs", "2",
              "--machines", "lens,intrepid", "--procs", "8", "--k", "2,4,8", "--sizes", "4",
              "--workloads", "synthetic", "--lb", "off,on", "--seeds", "2"]
    # SMPI records of another study: lens lb off k = 2 (both seeds) is in the
    # grid, so its SMPI side is not simulated; a lens p = 16 k auto point
    # is outside the grid; a scale-benchmark record (intrepid p = 4096)
    rec_file = os.path.join(tmp, "other-study.jsonl")
    for s in (1, 2):
        pt = {"machine": "lens", "procs": 8, "megapixels": 4, "k": 2, "lb": "off", "seed": s, "payload": "modeled"}
        sweep.append_record(rec_file, {"key": sweep.point_key(pt), "point": pt, "status": "ok", "wall_s": 9.0,
                                       "records": [{"total_s": ns["smpi_time"]("lens", 2, "off", s, 4), "ks": [2, 4]}]})
    pt16 = {"machine": "lens", "procs": 16, "megapixels": 4, "k": "auto", "lb": "auto", "seed": 1, "payload": "modeled"}
    sweep.append_record(rec_file, {"key": sweep.point_key(pt16), "point": pt16, "status": "ok", "wall_s": 3.0,
                                   "records": [{"total_s": 0.5 * 4 / 64.0, "ks": [16], "balanced": True}]})
    scale_file = os.path.join(tmp, "scale-results.jsonl")
    with open(scale_file, "w") as f:
        f.write(json.dumps({"procs": 4096, "megapixels": 64.0, "rc": 0, "wall_s": 1410.8, "ks": [32, 32, 4],
                            "simulated_total_s": 0.5}) + "\n")
    rc, text = run(common + ["--smpi-records", rec_file, "--smpi-records", scale_file], env)
    check(rc == 0, "validate_model.py with the fake simulator exits 0 (%d: %s)" % (rc, text[-800:]))
    if rc != 0:
        return
    cl = calls(env["FAKE_CALLS"])
    smpi_calls = [c for c in cl if c.get("engine") == "smpi"]
    model_calls = [c for c in cl if c.get("engine") == "model"]
    check(all("engine" in c for c in cl), "every simulation is asked for its engine (--engine smpi / model)")
    check(len(model_calls) == 24 + 2, "the model ran the 24 grid points and the 2 recorded ones (%d)" % len(model_calls))
    check(len(smpi_calls) == 22, "SMPI ran the 22 grid points no record covers (%d)" % len(smpi_calls))
    check(not any(c["machine"] == "lens" and c["k"] == "2" and c["lb"] == "off" for c in smpi_calls),
          "the recorded SMPI points were not simulated again")
    check(any(c["procs"] == "4096" and c["machine"] == "intrepid" and c["k"] == "auto" and c["lb"] == "auto"
              and c["megapixels"] == "64" for c in model_calls),
          "the scale benchmark's record became intrepid p = 4096 64 MP k auto lb auto for the model")

    pts, errs, cells, lbd = expected(["lens", "intrepid"], [2, 4, 8], ["off", "on"], [1, 2], 4)
    rows = read_csv(os.path.join(out, "points.csv"))
    grid_rows = [r for r in rows if r["k"] != "auto"]
    check(len(grid_rows) == 24 and len(rows) == 26, "points.csv: 24 grid pairs and 2 recorded (%d rows)" % len(rows))
    by = {(r["machine"], r["lb"], int(r["k"]), int(r["seed"])): r for r in grid_rows}
    ok = all(abs(float(by[(x["m"], x["lb"], x["k"], x["s"])]["error"]) - x["err"]) < 1e-6 for x in pts)
    check(ok, "points.csv: each error = model / SMPI - 1 of the fake's times")
    src = {r["source"] for r in grid_rows if r["machine"] == "lens" and r["lb"] == "off" and r["k"] == "2"}
    check(src == {os.path.basename(rec_file)} or all(s.endswith("other-study.jsonl") for s in src),
          "points.csv names the file a recorded SMPI result came from (%s)" % src)
    rec_err = [float(r["error"]) for r in rows if r["k"] == "auto"]
    check(len(rec_err) == 2 and all(abs(e - 0.10) < 1e-9 for e in rec_err),
          "the recorded points are compared (model 10%% above SMPI by construction: %s)" % rec_err)

    all_errs = errs + [0.10, 0.10]
    med, p95, worst = percentile(all_errs, 50), percentile(all_errs, 95), max(all_errs)
    rep = open(os.path.join(out, "report.md")).read()
    check("| median \\|error\\| of total_s | %.2f%% |" % (100 * med) in rep,
          "report: the median |error| over all pairs (%.2f%%)" % (100 * med))
    check("| 95th percentile of \\|error\\| | %.2f%% |" % (100 * p95) in rep, "report: the 95th percentile (%.2f%%)" % (100 * p95))
    check("| all | 26 | %.2f%% | %.2f%% | %.2f%% |" % (100 * med, 100 * p95, 100 * worst) in rep,
          "report: the overall statistics row (worst %.2f%%)" % (100 * worst))
    lens_errs = [abs(x["err"]) for x in pts if x["m"] == "lens"] + [0.10]
    check("| lens | 13 | %.2f%% | %.2f%% | %.2f%% |" % (100 * percentile(lens_errs, 50), 100 * percentile(lens_errs, 95),
                                                        100 * max(lens_errs)) in rep, "report: the lens row")
    check(("**%s**" % ("PASS" if med <= 0.05 else "FAIL")) in rep.split("| median \\|error\\|")[1].split("\n")[0],
          "report: the median target's verdict")
    check("**FAIL** |" in rep.split("| 95th percentile of \\|error\\|")[1].split("\n")[0] if p95 > 0.15 else
          "**PASS** |" in rep.split("| 95th percentile of \\|error\\|")[1].split("\n")[0], "report: the p95 target's verdict")

    crow = {(r["machine"], r["lb"]): r for r in read_csv(os.path.join(out, "cells.csv"))}
    check(len(crow) == 4 and all(r["complete"] == "1" for r in crow.values()), "cells.csv: 4 complete cells")
    for key, (bs, bm, gap) in cells.items():
        r = crow[key]
        check(int(r["smpi_best_k"]) == bs and int(r["model_best_k"]) == bm and abs(float(r["smpi_gap"]) - gap) < 1e-6
              and r["same"] == str(int(bs == bm)),
              "cells.csv %s lb %s: SMPI's k %d, the model's %d, SMPI gap %.4f" % (key[0], key[1], bs, bm, gap))
    same_k = sum(1 for bs, bm, _ in cells.values() if bs == bm)
    check(same_k == 3 and cells[("lens", "off")][0] != cells[("lens", "off")][1],
          "the fake's times are as designed (lens lb off differs, 3 of 4 agree)")
    line = rep.split("| same best k (complete cells) |")[1].split("\n")[0]
    check("3/4 (75%)" in line and "**FAIL**" in line, "report: same best k 3/4, FAIL (< 90%)")
    gap = cells[("lens", "off")][2]
    line = rep.split("| where the k differ: SMPI's gap between the two |")[1].split("\n")[0]
    check(("worst %.2f%% (1 cells)" % (100 * gap)) in line and ("**FAIL**" if gap > 0.03 else "**PASS**") in line,
          "report: the differing cell's SMPI gap %.2f%% against 3%%" % (100 * gap))

    lrow = {(r["machine"], int(r["k"])): r for r in read_csv(os.path.join(out, "lb.csv"))}
    check(len(lrow) == 6, "lb.csv: 6 decisions (2 machines x 3 k)")
    okd = all(lrow[u]["smpi_decision"] == d[0] and lrow[u]["model_decision"] == d[1] for u, d in lbd.items())
    check(okd, "lb.csv: each engine decides on when its on time is lower")
    same_lb = sum(1 for d in lbd.values() if d[0] == d[1])
    line = rep.split("| same balancing decision (lb on vs off) |")[1].split("\n")[0]
    check(("%d/6" % same_lb) in line and ("**PASS**" if same_lb >= 0.9 * 6 else "**FAIL**") in line,
          "report: same balancing decision %d/6" % same_lb)
    check("both engines balanced alike in 1 of 1" in rep, "report: the recorded --lb auto point's decision is compared")
    check("## Wall time per point" in rep and os.path.exists(os.path.join(out, "model_vs_smpi.png")),
          "report: wall times per engine and the figure")

    n_before = len(cl)
    rc, text = run(common + ["--smpi-records", rec_file, "--smpi-records", scale_file], env)
    check(rc == 0 and len(calls(env["FAKE_CALLS"])) == n_before, "a rerun simulates nothing")
    rc, text = run(common + ["--report-only", "--smpi-records", rec_file, "--smpi-records", scale_file], env)
    check(rc == 0 and open(os.path.join(out, "report.md")).read().count("| all | 26 |") == 1,
          "--report-only redraws the same report")

    # a recorded cell outside the grid with every k candidate of p (lens p = 4: k 2 and 4) counts as complete
    rec4 = os.path.join(tmp, "p4.jsonl")
    for k in (2, 4):
        pt = {"machine": "lens", "procs": 4, "megapixels": 4, "k": k, "lb": "off", "seed": 1, "payload": "modeled"}
        sweep.append_record(rec4, {"key": sweep.point_key(pt), "point": pt, "status": "ok", "wall_s": 1.0,
                                   "records": [{"total_s": ns["smpi_time"]("lens", k, "off", 1, 4), "ks": [k]}]})
    out4 = os.path.join(tmp, "out4")
    rc, text = run(["--sim", fake, "--out", out4, "--runs-dir", os.path.join(tmp, "runs4"), "--machines", "lens",
                    "--procs", "8", "--k", "8", "--sizes", "4", "--workloads", "synthetic", "--lb", "off",
                    "--seeds", "1", "--engines", "model", "--smpi-records", rec4], env)
    c4 = [r for r in read_csv(os.path.join(out4, "cells.csv")) if r["procs"] == "4"] if rc == 0 else []
    sm4 = {k: ns["smpi_time"]("lens", k, "off", 1, 4) for k in (2, 4)}
    mo4 = {k: ns["model_time"]("lens", k, "off", 1, 4) for k in (2, 4)}
    check(len(c4) == 1 and c4[0]["complete"] == "1" and int(c4[0]["smpi_best_k"]) == min(sm4, key=sm4.get)
          and int(c4[0]["model_best_k"]) == min(mo4, key=mo4.get),
          "a recorded cell with every k of p counts as complete, with each engine's best k (%s)" % c4)
    n_before = len(calls(env["FAKE_CALLS"]))

    # bad input: one error, exit 2, nothing run
    env2 = dict(env, FAKE_NO_ENGINE="1")
    out2 = os.path.join(tmp, "out2")
    base2 = ["--sim", fake, "--out", out2, "--runs-dir", os.path.join(tmp, "runs2"), "--quick"]
    rc, text = run(base2, env2)
    check(rc == 2 and "no --engine option" in text and len(calls(env["FAKE_CALLS"])) == n_before
          and not os.path.exists(os.path.join(out2, "results.jsonl")),
          "a simulator without --engine: one error naming it, nothing run (%d: %s)" % (rc, text.strip()[-200:]))
    rc, text = run(base2 + ["--engines", "smpi,fast"], env)
    check(rc == 2 and "unknown engine 'fast'" in text, "an unknown engine is refused")
    rc, text = run(base2 + ["--smpi-records", os.path.join(tmp, "nope.jsonl")], env)
    check(rc == 2 and "no such file" in text and len(calls(env["FAKE_CALLS"])) == n_before,
          "a missing --smpi-records file: one error, nothing run")
    rc, text = run(["--sim", fake, "--out", os.path.join(tmp, "out3"), "--runs-dir", os.path.join(tmp, "runs3"),
                    "--machines", "lens", "--procs", "8", "--k", "8", "--sizes", "4", "--workloads", "synthetic",
                    "--lb", "off", "--seeds", "1"], dict(env, FAKE_IGNORES_ENGINE="1"))
    check(rc == 2 and "1 model record(s) say engine 'smpi'" in text,
          "a model record that says engine smpi stops the report (the simulator ignored --engine model)")
    rc, text = run(base2 + ["--engine", "model"], env)
    check(rc == 2 and "--engines model" in text, "the studies' --engine is refused here (it would relabel SMPI's points)")
    rc, text = run(base2 + ["--payload", "real"], env)
    check(rc == 2 and "indices only" in text, "--payload real with the model engine is refused")
    rc, text = run(base2 + ["--lb", "auto"], env)
    check(rc == 2 and "--lb" in text, "--lb auto is refused for the grid (the comparison runs off and on)")


def part1_fraction(tmp):
    """--model-resolve-fraction: the model's points carry it (its simulations are asked for it), SMPI's do
    not, and the two sides still pair up (the option says how the model runs, not what is simulated)."""
    fake = os.path.join(tmp, "radixk-sim")
    env = dict(os.environ, FAKE_CALLS=os.path.join(tmp, "calls-rf.jsonl"))
    out = os.path.join(tmp, "out-rf")
    rc, text = run(["--sim", fake, "--out", out, "--runs-dir", os.path.join(tmp, "runs-rf"), "--jobs", "2",
                    "--machines", "lens", "--procs", "8", "--k", "2,8", "--sizes", "4", "--workloads", "synthetic",
                    "--lb", "off", "--seeds", "1", "--model-resolve-fraction", "0.2"], env)
    check(rc == 0, "--model-resolve-fraction 0.2 runs (%d: %s)" % (rc, text[-800:]))
    if rc != 0:
        return
    cl = calls(env["FAKE_CALLS"])
    check(len(cl) == 4 and all((c.get("model-resolve-fraction") == "0.2") == (c.get("engine") == "model") for c in cl),
          "the model's 2 simulations get --model-resolve-fraction 0.2, SMPI's 2 do not")
    check(len(read_csv(os.path.join(out, "points.csv"))) == 2, "both points have both engines (paired without it)")
    rc, text = run(["--sim", fake, "--out", out, "--model-resolve-fraction", "-1"], env)
    check(rc == 2 and "give a finite number >= 0" in text, "a negative fraction is refused (%d)" % rc)


def part2(tmp, sim):
    out = os.path.join(tmp, "real")
    rc, text = run(["--sim", sim, "--out", out, "--runs-dir", os.path.join(tmp, "real-runs"), "--jobs", "2",
                    "--machines", "lens", "--procs", "8", "--k", "2,8", "--sizes", "4", "--workloads", "synthetic",
                    "--lb", "off,on", "--seeds", "1"])
    check(rc == 0, "the real slice (lens p = 8, k 2 and 8, 4 MP, lb off/on) runs with both engines (%d: %s)"
          % (rc, text[-1500:]))
    if rc != 0:
        return
    recs = [r for r in sweep.read_results(os.path.join(out, "results.jsonl")).values() if r["status"] == "ok"]
    by = {}
    for r in recs:
        p = dict(r["point"])
        by.setdefault(p.pop("engine"), {})[sweep.canonical(p)] = r
    check(len(by.get("smpi", {})) == 4 and len(by.get("model", {})) == 4, "4 records per engine")
    check(all(r["records"][0].get("engine") == "model" for r in by.get("model", {}).values()),
          "the model's records say \"engine\": \"model\"")
    rows = read_csv(os.path.join(out, "points.csv"))
    ok = len(rows) == 4
    errs = []
    for row in rows:
        pt = {"machine": "lens", "procs": 8, "megapixels": 4, "k": int(row["k"]), "lb": row["lb"], "seed": 1,
              "payload": "modeled"}
        c = sweep.canonical(pt)
        sm, mo = by["smpi"][c]["records"][0]["total_s"], by["model"][c]["records"][0]["total_s"]
        errs.append(abs(mo / sm - 1))
        ok = ok and abs(float(row["error"]) - (mo / sm - 1)) < 1e-5
    check(ok, "points.csv's errors are those of the records")
    rep = open(os.path.join(out, "report.md")).read()
    check(("| median \\|error\\| of total_s | %.2f%% |" % (100 * percentile(errs, 50))) in rep,
          "report: the median of the real slice's errors")
    print("real slice errors: %s" % ", ".join("%.2f%%" % (100 * e) for e in errs))


def main():
    with tempfile.TemporaryDirectory(prefix="validate-model-") as tmp:
        part1(tmp)
        part1_fraction(tmp)
        if len(sys.argv) > 1:
            part2(tmp, os.path.abspath(sys.argv[1]))
    if failures:
        print("%d check(s) failed" % len(failures))
        return 1
    print("all checks passed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
