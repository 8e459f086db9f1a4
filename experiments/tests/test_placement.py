#!/usr/bin/python3
"""The placement study (placement.py) without simulating: the default read
from the machine file, the candidates, the dry-run checks (refused, same
rank-to-node map, stored and reused, redone when the machine file changes),
the points, and a whole run with a fake radixk-sim whose times make the
target k move under one placement: the report and cells.csv say so, with
the ratios of the fake times. Runs in a few seconds."""

import csv
import json
import os
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))

import placement  # noqa: E402
from radixk_exp import sweep  # noqa: E402

failures = []


def check(cond, what, detail=""):
    print(("ok:   " if cond else "FAIL: ") + what + ("" if cond or not detail else "\n" + detail))
    if not cond:
        failures.append(what)


# A fake radixk-sim. --dry-run writes a hostfile: the placement's name, but
# the same map for every placement at p = 8 (one node); jaguar refuses cyclic
# at p = 16. A simulation's time: block prefers k = 4, every other placement
# k = 8, and cyclic is 1.5x slower than the rest at the same k.
FAKE = r'''#!/usr/bin/python3
import json, os, sys
a = sys.argv[1:]
opt = {}
i = 0
while i < len(a):
    k = a[i][2:]
    if i + 1 < len(a) and not a[i + 1].startswith("--"):
        opt[k] = a[i + 1]; i += 2
    else:
        opt[k] = True; i += 1
if "help" in opt:
    print("fake radixk-sim"); sys.exit(0)
log = os.environ.get("FAKE_CALLS")
if log:
    with open(log, "a") as f:
        f.write(json.dumps(opt) + "\n")
pl, p = opt.get("placement", "default"), int(opt["procs"])
if opt["machine"] == "jaguar" and pl == "cyclic" and p == 16:
    print("radixk-sim: error: machine jaguar: placement cyclic is refused by this fake", file=sys.stderr)
    sys.exit(2)
if "dry-run" in opt:
    os.makedirs(opt["run-dir"], exist_ok=True)
    with open(os.path.join(opt["run-dir"], "hostfile"), "w") as f:
        f.write("one-node\n" if p == 8 else pl + "\n")
    sys.exit(0)
k = int(opt["k"])
best = 4 if pl == "block" else 8
t = 0.010 * (1 + abs(k - best) / 8.0) * (1.5 if pl == "cyclic" else 1.0) * (1 + 0.001 * int(opt["seed"]))
with open(opt["json"], "w") as f:
    f.write(json.dumps({"ok": True, "total_s": t, "ks": [k], "overlap_O": 0.1 * k / best,
                        "compression_ratio": 2.0}) + "\n")
'''


def machine_dir(tmp, policies):
    d = os.path.join(tmp, "machines")
    os.makedirs(d, exist_ok=True)
    for m, pol in policies.items():
        with open(os.path.join(d, m + ".json"), "w") as f:
            json.dump({"schema": "radixk-machine/2", "placement": {"policy": pol, "seed": 0}} if pol else
                      {"schema": "radixk-machine/2"}, f)
    return d


def main():
    # -- the default and the candidates --------------------------------------
    check(placement.default_placement("intrepid") not in ("block", "cyclic"),
          "intrepid's default (its machine file) is a Blue Gene/P order: %s" % placement.default_placement("intrepid"))
    check(placement.default_placement("jaguar") == "scattered", "jaguar's default is scattered")
    check(placement.candidates("XYZT") == ["XYZT", "block", "cyclic"], "a BG/P default: three placements")
    check(placement.candidates("block") == ["block", "cyclic"], "a block default is not tried twice")
    check(placement.candidates("cyclic") == ["cyclic", "block"], "a cyclic default is not tried twice")

    with tempfile.TemporaryDirectory() as tmp:
        md = machine_dir(tmp, {"a": "XYZT", "b": "block", "nopol": None})
        try:
            placement.default_placement("nopol", md)
            check(False, "a machine file without placement.policy is refused")
        except sweep.SetupError as e:
            check("placement.policy" in str(e) and "nopol.json" in str(e),
                  "a machine file without placement.policy: the error names the file and the key (%s)" % e)

        # -- dry-run checks with a fake runner --------------------------------
        calls = []

        def runner(sim, m, p, pl, tmpdir):
            calls.append((m, p, pl))
            if m == "a" and pl == "cyclic":
                return "refused", "machine a: placement cyclic needs something"
            if m == "a" and pl in ("XYZT", "block"):
                return "ok", "map-a"  # block's hostfile is the default's
            return "ok", "map-" + pl
        chk = os.path.join(tmp, "placements.json")
        procs = {"a": [8], "b": [8, 16]}
        plan = placement.check_placements(["a", "b"], procs, chk, sim="fake", machines_dir=md, runner=runner)
        check(plan[("a", 8)] == [("XYZT", "run", ""), ("block", "same", "XYZT"),
                                 ("cyclic", "refused", "machine a: placement cyclic needs something")],
              "default runs, the default's map is 'same', a refusal keeps radixk-sim's message: %s" % plan[("a", 8)])
        check(plan[("b", 16)] == [("block", "run", ""), ("cyclic", "run", "")], "different maps both run")
        check(len(calls) == 7, "one dry run per machine, p and placement (%d)" % len(calls))
        n = len(calls)
        again = placement.check_placements(["a", "b"], procs, chk, sim="fake", machines_dir=md, runner=runner)
        check(again == plan and len(calls) == n, "the stored checks are reused (no new dry run)")
        off = placement.check_placements(["a", "b"], procs, chk, sim=None, machines_dir=md, runner=runner)
        check(off == plan, "without a simulator (--report-only) the stored checks give the same plan")
        with open(os.path.join(md, "b.json"), "w") as f:
            json.dump({"schema": "radixk-machine/2", "placement": {"policy": "block", "seed": 1}}, f)
        stale = placement.check_placements(["a", "b"], procs, chk, sim=None, machines_dir=md, runner=runner)
        check(stale[("b", 8)] == [("block", "unchecked", ""), ("cyclic", "unchecked", "")] and stale[("a", 8)] == plan[("a", 8)],
              "a changed machine file makes its stored checks stale: unchecked without a simulator")
        placement.check_placements(["a", "b"], procs, chk, sim="fake", machines_dir=md, runner=runner)
        check(len(calls) == n + 4, "and checked again with one (%d new dry runs)" % (len(calls) - n))

        pts = placement.build_points(plan, [8], [2, 4, 8, 16], [1, 2], "modeled")
        check(all(p["placement"] in ("XYZT", "block", "cyclic") for p in pts) and
              not any(p["machine"] == "a" and p["placement"] != "XYZT" for p in pts),
              "points: every one names its placement; 'same' and 'refused' placements are not simulated")
        check(len([p for p in pts if p["machine"] == "b" and p["procs"] == 16]) == 2 * 4 * 2,
              "points: every k <= p and every seed per placement")
        check(all(p["lb"] == "off" and p["payload"] == "modeled" for p in pts), "points: lb off, modeled payload")

    # -- a whole run with a fake radixk-sim ------------------------------------
    with tempfile.TemporaryDirectory() as tmp:
        fake = os.path.join(tmp, "fake-sim")
        with open(fake, "w") as f:
            f.write(FAKE)
        os.chmod(fake, 0o755)
        os.environ["FAKE_CALLS"] = os.path.join(tmp, "calls.jsonl")
        out = os.path.join(tmp, "out")
        argv = ["--machines", "lens,jaguar", "--procs", "8,16", "--sizes", "8", "--k", "2,4,8", "--seeds", "2",
                "--out", out, "--runs-dir", os.path.join(tmp, "runs"), "--sim", fake, "--jobs", "2"]
        rc = placement.main(argv)
        check(rc == 0, "the study runs with the fake simulator")
        with open(os.environ["FAKE_CALLS"]) as f:
            sims = [json.loads(l) for l in f if l.strip()]
        sims = [c for c in sims if "dry-run" not in c]
        # lens: block (default) at 8 and 16, cyclic at 16 (same map at 8); jaguar: scattered
        # at 8 (block and cyclic: same map), scattered and block at 16 (cyclic refused). 3 k x 2 seeds each.
        check(len(sims) == 6 * 6, "simulations: only the placements that run (%d)" % len(sims))
        # A sweep of part of the grid leaves the whole grid's report (every machine, the paper's
        # rows); --report-only with the same options draws the part alone.
        with open(os.path.join(out, "report.md")) as f:
            whole = f.read()
        check("intrepid" in whole and "eureka" in whole and "--machines" not in whole.split("## Reproduce")[-1],
              "after a sweep of part of the grid the report covers the whole grid")
        rc = placement.main(argv + ["--report-only"])
        with open(os.path.join(out, "report.md")) as f:
            rep = f.read()
        check(rc == 0 and "eureka" not in rep, "--report-only with the sweep's options draws its part alone")
        with open(os.path.join(out, "cells.csv")) as f:
            cells = {(r["machine"], r["procs"], r["placement"]): r for r in csv.DictReader(f)}
        c = cells[("lens", "16", "cyclic")]
        check(c["target_k"] == "8" and cells[("lens", "16", "block")]["target_k"] == "4" and c["target_moved"] == "1",
              "lens p = 16: the target moves from 4 (block, default) to 8 (cyclic)")
        # cyclic at 8: 0.015 * (1 + 0.0015) vs block at 4: 0.010 * (1 + 0.0015): 1.5; at block's k = 4: 1.5 * 1.5
        check(abs(float(c["ratio_to_default"]) - 1.5) < 1e-3 and abs(float(c["time_at_default_k_ratio"]) - 2.25) < 1e-3,
              "the ratios are those of the fake times (1.5 at the targets, 2.25 at the default's k)")
        check(cells[("lens", "8", "cyclic")]["status"] == "same" and cells[("jaguar", "16", "cyclic")]["status"] == "refused",
              "cells.csv names the skipped placements and why")
        check("refused by this fake" in rep, "the report quotes radixk-sim's refusal")
        check("| lens | block | cyclic | 1 (+1 same map) | 1.500-1.500 (1.500) | 1 of 1 | 0 |" in rep,
              "the summary row of lens/cyclic", rep)
        check("**8** (8) — 15.02 ms, O 0.10; x1.500, @k x2.250, moved" in rep, "the per-cell entry of lens p = 16 cyclic")
        check(os.path.exists(os.path.join(out, "placement.png")), "the figure is drawn")
        check("/tmp" not in rep and tmp not in rep, "the report names no absolute path")
        def ncalls():
            with open(os.environ["FAKE_CALLS"]) as f:
                return len([l for l in f if l.strip()])
        n = ncalls()
        rc = placement.main(argv[:12] + ["--report-only"])
        check(rc == 0 and ncalls() == n, "--report-only runs nothing (no simulation, no dry run)")
        with open(os.path.join(out, "report.md")) as f:
            check(f.read().count("moved") == rep.count("moved"), "--report-only redraws the same tables")
        rc = placement.main(argv)
        check(rc == 0 and ncalls() == n, "a rerun simulates nothing and repeats no dry run")

        # --reuse-from: study 1's records of the default placement's points (no placement key) are copied
        k1 = os.path.join(tmp, "ktune.jsonl")
        for k in (2, 4, 8):
            pt = {"machine": "lens", "procs": 8, "megapixels": 8, "k": k, "lb": "off", "seed": 1, "payload": "modeled"}
            sweep.append_record(k1, {"key": sweep.point_key(pt), "point": pt, "status": "ok", "wall_s": 1.0,
                                     "records": [{"total_s": 0.001 * k, "ks": [k], "overlap_O": 0.3,
                                                  "compression_ratio": 2.0}]})
        out2 = os.path.join(tmp, "out2")
        argv2 = ["--machines", "lens", "--procs", "8", "--sizes", "8", "--k", "2,4,8", "--seeds", "1", "--out", out2,
                 "--runs-dir", os.path.join(tmp, "runs"), "--sim", fake, "--jobs", "1"]
        n = ncalls()
        rc = placement.main(argv2 + ["--reuse-from", k1])
        with open(os.environ["FAKE_CALLS"]) as f:
            new = [json.loads(l) for l in f if l.strip()][n:]
        check(rc == 0 and not [c for c in new if "dry-run" not in c],
              "--reuse-from: the default's points are copied, not simulated (%d simulations)"
              % len([c for c in new if "dry-run" not in c]))
        placement.main(argv2 + ["--report-only"])  # the part's own cells
        with open(os.path.join(out2, "cells.csv")) as f:
            got = {r["placement"]: r for r in csv.DictReader(f)}
        check(got["block"]["target_k"] == "2" and got["block"]["time_s"] == "0.002",
              "the copied records' times give the target (k = 2, 2 ms)")
        with open(os.path.join(out2, "report.md")) as f:
            rep2 = f.read()
        check("3 from `../ktune.jsonl`" in rep2, "the report says how many were copied and from where", rep2)
        recs = sweep.read_results(os.path.join(out2, "results.jsonl"))
        check(all(r["point"]["placement"] == "block" and r["reused_from"] == "../ktune.jsonl" for r in recs.values()),
              "copied records carry the placement in their point and reused_from")
    if failures:
        print("%d check(s) failed" % len(failures))
        return 1
    print("all checks passed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
