#!/usr/bin/python3
"""Test of sim/bench/engine_speed.py (issue 13, item 4) with a fake radixk-sim.

The fake offers --engine, touches p KiB of memory and sleeps a little
longer for larger p, and writes a result like radixk-sim's. Checks: one
record per (machine, p) with exit status, wall and CPU time, a peak memory
that covers what the fake touched, load averages, the commit and the
command (with --engine model); the markdown table with the 32K target's
verdict and the growth with p; a rerun running nothing; a failing run
recorded with its log; a simulator without --engine refused before
anything runs; --table1 through the sweep runner (when ktune.py has no
--engine) and through `ktune.py --engine model` (a stand-in ktune that has
it). A few seconds."""

import json
import os
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))
SCRIPT = os.path.join(REPO, "sim", "bench", "engine_speed.py")

FAKE = r'''#!/usr/bin/python3
import json, os, sys, time
a = sys.argv[1:]
if "--help" in a:
    print("radixk-sim (fake)\n" + ("  --engine TEXT  smpi or model\n" if os.environ.get("FAKE_NO_ENGINE") != "1" else ""))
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
p = int(opt["procs"])
if os.environ.get("FAKE_FAIL") == "%s:%d" % (opt["machine"], p):
    print("error: the model needs 99 GiB for p = %d (fake; run folder %s)" % (p, os.path.dirname(opt["json"])),
          file=sys.stderr)
    sys.exit(3)
buf = bytearray(p * 1024)  # p KiB, touched
for j in range(0, len(buf), 4096):
    buf[j] = 1
time.sleep(0.05 + p / 65536.0)
k = opt.get("k", "auto")
rec = {"ok": True, "engine": opt.get("engine", "smpi"), "total_s": 1e-6 * p, "ks": [p] if k == "auto" else [int(k)],
       "messages": p, "bytes_sent": 8 * p, "overlap_O": 0.5, "compression_ratio": 2.0, "balanced": False}
with open(opt["json"], "w") as f:
    f.write(json.dumps(rec) + "\n")
'''

FAKE_KTUNE = r'''#!/usr/bin/python3
import json, os, sys
if "--help" in sys.argv:
    print("ktune (fake)\n  --engine {model,smpi}\n")
    sys.exit(0)
a = sys.argv[1:]
with open(os.environ["FAKE_KTUNE_CALLS"], "a") as f:
    f.write(json.dumps(a) + "\n")
out = a[a.index("--out") + 1]
os.makedirs(out, exist_ok=True)
with open(os.path.join(out, "results.jsonl"), "w") as f:
    for i in range(7):
        f.write(json.dumps({"key": "k%d" % i, "status": "ok", "wall_s": 0.5, "point": {"engine": "model"},
                            "records": [{"engine": "model", "total_s": 1.0}]}) + "\n")
'''

failures = []


def check(cond, what):
    if not cond:
        failures.append(what)
        print("FAIL:", what)
    else:
        print("ok:  ", what)


def run(args, env):
    r = subprocess.run(["/usr/bin/python3", SCRIPT] + args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                       text=True, env=env, timeout=600)
    return r.returncode, r.stdout


def lines(path):
    if not os.path.exists(path):
        return []
    with open(path) as f:
        return [json.loads(l) for l in f if l.strip()]


def write_exe(path, text):
    with open(path, "w") as f:
        f.write(text)
    os.chmod(path, 0o755)


def main():
    with tempfile.TemporaryDirectory(prefix="engine-speed-test-") as tmp:
        # the fake lies in a git checkout of its own: the record names that commit
        src = os.path.join(tmp, "src")
        os.makedirs(src)
        fake = os.path.join(src, "radixk-sim")
        write_exe(fake, FAKE)
        g = ["git", "-C", src, "-c", "user.name=t", "-c", "user.email=t@t"]
        subprocess.run(g + ["init", "-q"], check=True)
        subprocess.run(g + ["add", "radixk-sim"], check=True)
        subprocess.run(g + ["commit", "-qm", "fake"], check=True)
        head = subprocess.run(["git", "-C", src, "rev-parse", "HEAD"], stdout=subprocess.PIPE, text=True).stdout.strip()
        calls = os.path.join(tmp, "calls.jsonl")
        env = dict(os.environ, FAKE_CALLS=calls, FAKE_FAIL="jaguar:4096")
        out = os.path.join(tmp, "speed")
        base = ["--sim", fake, "--out", out, "--runs-dir", os.path.join(tmp, "runs")]
        rc, text = run(base + ["--procs", "1024,4096,32768"], env)
        check(rc == 0, "the series runs (%d: %s)" % (rc, text[-600:]))
        recs = lines(out + ".jsonl")
        by = {(r["machine"], r["procs"]): r for r in recs}
        check(len(recs) == 6 and set(by) == {(m, p) for m in ("intrepid", "jaguar") for p in (1024, 4096, 32768)},
              "one record per machine and p, intrepid and jaguar by default (%d)" % len(recs))
        cl = lines(calls)
        check(len(cl) == 6 and all(c.get("engine") == "model" and c["k"] == "auto" and c["lb"] == "auto"
                                   and c["megapixels"] == "64" and c["payload"] == "modeled" for c in cl),
              "each run is --engine model, 64 MP, k auto, lb auto, modeled")
        big, small = by[("intrepid", 32768)], by[("intrepid", 1024)]
        check(big["rc"] == 0 and big["peak_rss_mib"] >= 32 and big["peak_rss_mib"] > small["peak_rss_mib"],
              "peak memory covers the 32 MiB the fake touched at p = 32768 (%.1f MiB; p = 1024: %.1f)"
              % (big["peak_rss_mib"], small["peak_rss_mib"]))
        check(big["wall_s"] >= 0.5 and big["wall_s"] > small["wall_s"],
              "wall time measured (p = 32768: %.2f s, p = 1024: %.2f s)" % (big["wall_s"], small["wall_s"]))
        check(all(len(r["load_before"]) == 3 and len(r["load_after"]) == 3 for r in recs), "load averages recorded")
        check(all(r.get("commit") == head and r.get("dirty") is False for r in recs),
              "the commit of the simulator's checkout is recorded (clean)")
        check(all(r["host"].get("cores") == os.cpu_count() for r in recs), "the host's cores are recorded")
        check("--engine model --machine intrepid --procs 32768 --megapixels 64 --k auto --lb auto" in big["command"]
              and tmp not in big["command"], "the command is recorded, without the machine's folders")
        check(big.get("total_s") == 1e-6 * 32768 and big.get("result_engine") == "model", "the result is read")
        bad = by[("jaguar", 4096)]
        check(bad["rc"] == 3 and "99 GiB" in bad.get("log_tail", ""), "a failing run is recorded with its log")
        check(tmp not in bad.get("log_tail", "") and "run folder RUN_DIR" in bad.get("log_tail", ""),
              "a failing run's log is recorded without the machine's folders (%r)" % bad.get("log_tail"))
        md = open(out + ".md").read()
        check("< 10 s: **PASS**, < 2 GiB: **PASS**" in md, "the markdown table gives the 32K targets' verdicts, time and memory apart")
        check("exit 3: error: the model needs 99 GiB" in md, "the table shows the failure")
        check("| intrepid | 1024 | 4096 |" in md and "Growth" in md, "the growth with p is tabled")
        check(os.path.exists(out + ".png"), "the figure is drawn")

        rc, text = run(base + ["--procs", "1024,4096,32768"], env)
        check(rc == 0 and len(lines(calls)) == 7, "a rerun only reruns the failed point (%d calls)" % len(lines(calls)))

        os.remove(out + ".md")
        rc, text = run(base + ["--procs", "1024"], env)
        check(rc == 0 and len(lines(calls)) == 7 and "already in" in text and os.path.exists(out + ".md"),
              "a rerun with every point recorded runs nothing and redraws the page it says it wrote")

        rc, text = run(base + ["--procs", "1024"], dict(env, FAKE_NO_ENGINE="1"))
        check(rc == 2 and "no --engine option" in text and len(lines(calls)) == 7,
              "a simulator without --engine is refused before anything runs")
        rc, text = run(base + ["--procs", "10x"], env)
        check(rc == 2 and "--procs" in text, "a bad --procs is refused")

        # --table1 through the sweep runner (a ktune without --engine)
        nok = os.path.join(tmp, "ktune-old.py")
        write_exe(nok, "#!/usr/bin/python3\nprint('ktune (no engine)')\n")
        n0 = len(lines(calls))
        rc, text = run(base + ["--table1", "--machines", "lens", "--procs", "8", "--ktune", nok, "--quiet"], env)
        t1 = [r for r in lines(out + ".jsonl") if r.get("mode") == "table1"]
        new = lines(calls)[n0:]
        check(rc == 0 and len(t1) == 1 and t1[0]["points"] == 60 and t1[0]["ok"] == 60 and "sweep" in t1[0]["via"],
              "--table1 without ktune --engine: study 1's lens p = 8 points (4 sizes x 3 k x 5 seeds = 60) run "
              "through the sweep runner (%s)" % (t1[0] if t1 else text[-500:]))
        check(len(new) == 60 and all(c.get("engine") == "model" and c["lb"] == "off" for c in new),
              "every Table 1 point ran with --engine model, lb off")
        check(t1 and t1[0]["result_engines"] == ["model"], "the records say engine model")
        md = open(out + ".md").read()
        check("The Table 1 grid with the model" in md and "not the full grid: 60 of 4240" in md,
              "the table1 run is tabled (not the full grid)")
        # ... and through ktune.py --engine model
        kt = os.path.join(tmp, "ktune-new.py")
        write_exe(kt, FAKE_KTUNE)
        kcalls = os.path.join(tmp, "kcalls.jsonl")
        rc, text = run(base + ["--table1", "--ktune", kt], dict(env, FAKE_KTUNE_CALLS=kcalls))
        t1 = [r for r in lines(out + ".jsonl") if r.get("mode") == "table1"]
        kc = lines(kcalls)
        check(rc == 0 and len(kc) == 1 and kc[0][:4] == ["--engine", "model", "--jobs", "2"] and "--sim" in kc[0],
              "--table1 with a ktune that has --engine runs `ktune.py --engine model --jobs 2 ...` (%s)" % kc)
        check(len(t1) == 2 and t1[1]["points"] == 4240 and t1[1]["ok"] == 7 and "ktune" in t1[1]["via"],
              "the full grid is 4240 points; the record counts ktune's results (%s)" % (t1[1:] or text[-400:]))
        # a built-in torus grown: BASE@XxYxZ is written out and run; bad ones are refused up front
        n0 = len(lines(calls))
        rc, text = run(base + ["--machines", "jaguar@42x53x40", "--procs", "1048576", "--keep-runs"], env)
        new = lines(calls)[n0:]
        rec = [r for r in lines(out + ".jsonl") if r.get("machine") == "jaguar@42x53x40"]
        spec = {}
        if len(new) == 1 and os.path.exists(new[0].get("machine", "")):
            with open(new[0]["machine"]) as f:
                spec = json.load(f)
        with open(os.path.join(REPO, "platforms", "machines", "jaguar.json")) as f:
            jag = json.load(f)
        check(rc == 0 and len(rec) == 1 and rec[0]["rc"] == 0 and "--machine jaguar@42x53x40" in rec[0]["command"],
              "jaguar@42x53x40 at p = 1048576 runs and is recorded under that name (%s)" % text[-400:])
        check(spec.get("network", {}).get("topology", {}).get("dims") == [42, 53, 40]
              and spec.get("nodes", {}).get("value") == 42 * 53 * 40 and "what-if" in spec["nodes"]["source"]
              and spec.get("node") == jag["node"] and spec["network"]["link"] == jag["network"]["link"]
              and spec.get("placement") == jag["placement"] and spec.get("name") == "jaguar-42x53x40",
              "the file given to radixk-sim is jaguar's with the torus grown, marked what-if (%s)"
              % {k: spec.get(k) for k in ("name", "nodes")})
        for bad, says in (("jaguar@42x53", "XxYxZ"), ("lens@4x4x4", "not a 3D torus"), ("nosuch@4x4x4", "no built-in")):
            rc, text = run(base + ["--machines", bad, "--procs", "8"], env)
            check(rc != 0 and says in text, "%s is refused, saying %r (%d: %s)" % (bad, says, rc, text[-300:]))
    if failures:
        print("%d check(s) failed" % len(failures))
        return 1
    print("all checks passed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
