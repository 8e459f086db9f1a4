#!/usr/bin/python3
"""End-to-end test of experiments/autotune.py (study 2).

1. A fake radixk-sim (same --run-dir / --json interface as the real one)
   whose times have a known minimum over k per p: autotune must find it,
   write a k table in the --ktable format, prune as documented (placement 1
   first, clear losers dropped, the window around the previous row's target
   widened when the best is on its edge), compare equal with the full grid
   (--compare-full), and run nothing on a rerun.
2. The real radixk-sim (argument 1, optional) with `--ktable <written file>
   --k auto` at p = 8 and 16 on lens, and on a user machine JSON
   (experiments/machines/lens-2xbw.json): the k that ran must be the table's,
   not the paper's. A tiny modeled-payload SMPI run takes ~0.2 s.

Usage: test_autotune.py [path/to/radixk-sim]"""

import json
import os
import shutil
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
EXP = os.path.dirname(HERE)
sys.path.insert(0, EXP)

from radixk_exp import paper  # noqa: E402

# Known optimum kopt(p) (KOPT below); time = mp (1 + 0.15 |log2 k - log2 kopt|) (1 + 0.02 (seed - 1)),
# so neighbours of kopt are 15% slower (kept by a 25% margin), two steps 30% (dropped).
# A shell + awk script: it starts in a few ms, where a Python fake costs ~0.1 s a call.
FAKE = r'''#!/bin/sh
# fake radixk-sim: known optimum kopt(p); t = 0.001 mp (1 + 0.15 |log2 k - log2 kopt|) (1 + 0.02 (seed - 1))
exec awk -v calls="$FAKE_CALLS" 'BEGIN {
  for (i = 1; i < ARGC; i++) { a = ARGV[i]; if (substr(a, 1, 2) == "--") { k = substr(a, 3);
      if (i + 1 < ARGC && substr(ARGV[i + 1], 1, 2) != "--") { o[k] = ARGV[i + 1]; i++ } else o[k] = "true" } }
  line = "{"; sep = ""
  for (k in o) { line = line sep "\"" k "\": \"" o[k] "\""; sep = ", " }
  print line "}" >> calls
  p = o["procs"] + 0; kk = o["k"] + 0
  kopt = (p == 8) ? 4 : (p == 16 || p == 24 || p == 32) ? 8 : (p == 64) ? 16 : 128
  d = log(kk) / log(2) - log(kopt) / log(2); if (d < 0) d = -d
  t = 0.001 * o["megapixels"] * (1 + 0.15 * d) * (1 + 0.02 * (o["seed"] - 1))
  printf "{\"ok\": true, \"total_s\": %.12g, \"ks\": [%d], \"overlap_O\": 0.3, \"compression_ratio\": 4.0}\n", t, kk > o["json"]
  exit 0 }' "$@"
'''
KOPT = {8: 4, 16: 8, 24: 8, 32: 8, 64: 16, 128: 128}

failures = []


def check(cond, what):
    print(("ok:   " if cond else "FAIL: ") + what)
    if not cond:
        failures.append(what)


def calls(path):
    if not os.path.exists(path):
        return []
    with open(path) as f:  # simulations only: not the runner's `--help` start check
        return [c for c in (json.loads(l) for l in f if l.strip()) if "help" not in c]


def autotune(args, env):
    return subprocess.run([sys.executable, os.path.join(EXP, "autotune.py")] + args, env=env,
                          capture_output=True, text=True)


def main():
    real_sim = sys.argv[1] if len(sys.argv) > 1 else None
    tmp = tempfile.mkdtemp(prefix="radixk-autotune-test-")
    fake = os.path.join(tmp, "fake-sim")
    with open(fake, "w") as f:
        f.write(FAKE)
    os.chmod(fake, 0o755)
    callf = os.path.join(tmp, "calls.jsonl")
    env = dict(os.environ, FAKE_CALLS=callf)
    out = os.path.join(tmp, "out")
    procs = [8, 16, 24, 32, 64, 128]
    sizes = [4, 32]
    base = ["--machine", "lens", "--procs", ",".join(map(str, procs)), "--sizes", "4,32", "--seeds", "2",
            "--sim", fake, "--out", out, "--runs-dir", os.path.join(tmp, "runs"), "--jobs", "2"]
    r = autotune(base, env)
    check(r.returncode == 0, "autotune with a fake simulator exits 0" + ("" if r.returncode == 0 else ": " + r.stderr[-2000:]))
    table = os.path.join(out, "ktable-lens.json")
    check(os.path.exists(table), "table written to <out>/ktable-lens.json")
    if not os.path.exists(table):
        return finish(tmp)
    with open(table) as f:
        doc = json.load(f)
    t = doc["platforms"]["lens"]
    check(doc["image_megapixels"] == sizes, "columns are the sizes")
    check(sorted(int(p) for p in t["rows"]) == procs, "one row per p, including p = 24")
    check(all(t["rows"][str(p)] == [KOPT[p]] * len(sizes) for p in procs),
          "every target is the fake's known optimum: %s" % t["rows"])
    check(t["lb_threshold_L"] == 0.5, "lb_threshold_L is the machine's")
    meta = doc["autotune"]
    check("command" in meta and "date" in meta and meta["pruning"]["margin"] == 0.25, "metadata: command, date, options")
    m8 = meta["cells"]["8"][0]
    check(m8["runner_up"] in (2, 8) and abs(m8["margin"] - 0.15) < 1e-6, "margin per cell recorded (p=8: 15%%): %s" % m8)
    check(not [f for f in os.listdir(out) if f.endswith(".tmp")], "no temporary file left")

    c = calls(callf)
    ran = {(int(x["procs"]), float(x["megapixels"]), int(x["k"]), int(x["seed"])) for x in c}
    check(len(c) == len(ran), "no point simulated twice")
    # p = 16 (optimum 8): k = 4 and 16 are 15% slower (kept), k = 2 30% (dropped after placement 1)
    check((16, 4.0, 2, 1) in ran and (16, 4.0, 2, 2) not in ran and (16, 32.0, 2, 2) not in ran,
          "clear losers run placement 1 only")
    check(all((16, mp, k, 2) in ran for mp in (4.0, 32.0) for k in (4, 8, 16)),
          "candidates within the margin get every placement")
    # sizes: 32 MP starts from what 4 MP kept, so k = 2 at p = 16 is not even tried there
    check((16, 32.0, 2, 1) not in ran and (16, 32.0, 16, 1) in ran, "size pruning: 32 MP tries only 4 MP's survivors")
    # p = 64: previous target 8, window 2..32, best 16 inside: 64 never runs
    check(not any(q[0] == 64 and q[2] == 64 for q in ran), "window: p=64 does not try k=64 (previous target 8)")
    # p = 128: previous target 16, window 4..64; best 64 on the edge -> 128 added and wins
    check((128, 4.0, 128, 1) in ran and not any(q[0] == 128 and q[2] == 2 for q in ran),
          "window widened past its edge at p=128 (found 128), k=2 never tried")
    full = sum(len([k for k in paper.K_VALUES if k <= p]) for p in procs) * len(sizes) * 2
    check(meta["simulations"]["full_grid"] == full and meta["simulations"]["pruned"] == len(c) < full,
          "counts: %d simulations instead of %d" % (len(c), full))

    # rerun with the full-grid comparison: the pruned points are not rerun,
    # exactly the rest of the grid is
    r = autotune(base + ["--compare-full"], env)
    with open(table) as f:
        doc2 = json.load(f)
    check(r.returncode == 0 and len(calls(callf)) == full,
          "rerun with --compare-full runs exactly the rest of the grid (%d new)" % (len(calls(callf)) - len(c)))
    check(doc2["autotune"]["simulations"].get("targets_changed_by_pruning") == 0 and
          doc2["platforms"]["lens"]["rows"] == t["rows"], "full grid agrees with the pruned targets")
    with open(os.path.join(out, "report.md")) as f:
        rep = f.read()
    check("changed **0 of" in rep and "## What pruning did" in rep, "report states what pruning saved and changed")
    # no pruning at all = the full grid
    out2 = os.path.join(tmp, "out2")
    r = autotune(base[:-6] + ["--out", out2, "--runs-dir", os.path.join(tmp, "runs"), "--margin", "-1",
                              "--window", "0", "--no-size-prune", "--procs", "8,16", "--sizes", "4", "--jobs", "2"], env)
    with open(os.path.join(out2, "ktable-lens.json")) as f:
        d3 = json.load(f)
    check(r.returncode == 0 and d3["autotune"]["simulations"]["pruned"] == d3["autotune"]["simulations"]["full_grid"],
          "--margin -1 --window 0 runs the full grid")

    # the model engine: its points carry "engine": "model" (keys of their own) and the search
    # reads them back under those keys (it once looked them up without the engine: no table)
    out4 = os.path.join(tmp, "out4")
    r = autotune(base[:-6] + ["--out", out4, "--runs-dir", os.path.join(tmp, "runs"), "--engine", "model",
                              "--procs", "8,16,64", "--sizes", "4", "--jobs", "1"], env)
    t4 = os.path.join(out4, "ktable-lens.json")
    rows4 = json.load(open(t4))["platforms"]["lens"]["rows"] if os.path.exists(t4) else {}
    check(r.returncode == 0 and rows4 == {"8": [4], "16": [8], "64": [16]},
          "--engine model: the table holds the known optima: %s" % (rows4 or r.stderr[-1500:]))
    pts4 = [json.loads(l)["point"] for l in open(os.path.join(out4, "results.jsonl"))]
    m4 = json.load(open(t4))["autotune"] if os.path.exists(t4) else {}
    check(pts4 and all(q.get("engine") == "model" for q in pts4)
          and m4.get("simulations", {}).get("pruned") == len(pts4)
          and m4.get("simulations", {}).get("simulated_seconds_pruned", 0) > 0,
          "--engine model: every point says so, and the counts and times find their records")

    # user machine (what-if JSON): the table is named after the machine
    whatif = os.path.join(EXP, "machines", "lens-2xbw.json")
    out3 = os.path.join(tmp, "out3")
    r = autotune(["--machine", whatif, "--procs", "8,16", "--sizes", "4", "--seeds", "1", "--sim", fake,
                  "--out", out3, "--runs-dir", os.path.join(tmp, "runs")], env)
    t3 = os.path.join(out3, "ktable-lens-2xbw.json")
    check(r.returncode == 0 and os.path.exists(t3), "what-if machine JSON: table ktable-lens-2xbw.json written"
          + ("" if r.returncode == 0 else ": " + r.stderr[-1500:]))
    pts = [json.loads(l)["point"] for l in open(os.path.join(out3, "results.jsonl"))]
    check(all(q["machine"] == "experiments/machines/lens-2xbw.json" for q in pts),
          "machine file passed relative to the repository (keys independent of the cwd)")

    # the real simulator picks k from the written table
    if real_sim:
        for p, want in ((8, [4, 2]), (16, [8, 2])):
            res = os.path.join(tmp, "real-%d.jsonl" % p)  # JSON Lines: one record per line
            r = subprocess.run([real_sim, "--machine", "lens", "--procs", str(p), "--megapixels", "4", "--k", "auto",
                                "--ktable", table, "--payload", "modeled", "--run-dir", os.path.join(tmp, "real-%d" % p),
                                "--json", res, "--quiet"], capture_output=True, text=True, timeout=120)
            rec = json.loads(open(res).readline()) if r.returncode == 0 and os.path.exists(res) else {}
            check(rec.get("ks") == want and rec.get("config", {}).get("machine_table") == "lens",
                  "radixk-sim --machine lens --ktable <written> --k auto at p=%d runs %s (paper's table: %d): got %s%s"
                  % (p, want, paper.load_tables()["lens"][p][4], rec.get("ks"), "" if r.returncode == 0 else r.stderr[-800:]))
        res = os.path.join(tmp, "real-whatif.jsonl")
        r = subprocess.run([real_sim, "--machine", whatif, "--procs", "16", "--megapixels", "4", "--k", "auto",
                            "--ktable", t3, "--payload", "modeled", "--run-dir", os.path.join(tmp, "real-whatif"),
                            "--json", res, "--quiet"], capture_output=True, text=True, timeout=120)
        rec = json.loads(open(res).readline()) if r.returncode == 0 and os.path.exists(res) else {}
        check(rec.get("ks") == [8, 2] and rec.get("config", {}).get("machine_table") == "lens-2xbw",
              "radixk-sim --machine lens-2xbw.json --ktable <its table> --k auto uses that table: %s %s%s"
              % (rec.get("ks"), rec.get("config", {}).get("machine_table"), "" if r.returncode == 0 else r.stderr[-800:]))
    else:
        print("skip: no radixk-sim given, real --ktable check not run")
    return finish(tmp)


def finish(tmp):
    if failures:
        print("%d check(s) failed; files in %s" % (len(failures), tmp))
        return 1
    shutil.rmtree(tmp, ignore_errors=True)
    print("all autotune checks passed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
