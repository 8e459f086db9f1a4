#!/usr/bin/python3
"""Smoke test of the sweep runner's resume logic, with a fake radixk-sim.

No simulation: a small Python script stands in for radixk-sim (same
--run-dir / --json interface), logs each invocation, and can fail or sleep
on request. Checks: stable keys, records written as points finish, failures
recorded with the log tail without stopping the sweep, a rerun running
nothing, a line cut short by a crash being ignored, retrying failures on
request, the report's coverage section (rows done, failed, not started),
copying records of the same points from another results file (reuse),
and Ctrl-C (SIGINT) or SIGTERM keeping what finished and killing the running
simulations (also when the simulator dies of the stop signal first: not
recorded as failed), and merging the Slurm tasks' part files while they are
written (every record once, none torn). Runs in a few seconds."""

import json
import os
import signal
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))

from radixk_exp import study, sweep  # noqa: E402

FAKE = r'''#!/usr/bin/python3
import json, os, sys, time
a = sys.argv[1:]
opt = {}
i = 0
while i < len(a):
    k = a[i][2:]
    if i + 1 < len(a) and not a[i + 1].startswith("--"):
        opt[k] = a[i + 1]; i += 2
    else:
        opt[k] = True; i += 1
with open(os.environ["FAKE_CALLS"], "a") as f:
    f.write(json.dumps(opt) + "\n")
print("fake radixk-sim starting", flush=True)
if "sleep" in opt:
    time.sleep(float(opt["sleep"]))
if "killself" in opt:  # as the kernel's out-of-memory killer would
    import signal
    os.kill(os.getpid(), signal.SIGKILL)
if "termself" in opt or "termboth" in opt:  # stopped from outside (termboth: the runner too, later, as scancel does)
    import signal
    if "termboth" in opt and os.fork() == 0:
        time.sleep(0.5)
        os.kill(int(os.environ["FAKE_RUNNER_PID"]), signal.SIGTERM)
        os._exit(0)
    os.kill(os.getpid(), signal.SIGTERM)
if "fail" in opt:
    print("error: asked to fail (p=%s) in %s by %s" % (opt.get("procs"), opt.get("run-dir"), sys.argv[0]),
          file=sys.stderr)
    sys.exit(3)
with open(opt["json"], "w") as f:
    f.write(json.dumps({"ok": True, "total_s": 0.001 * int(opt["procs"]), "ks": [int(opt["procs"])]}) + "\n")
'''

failures = []


def check(cond, what):
    if not cond:
        failures.append(what)
        print("FAIL:", what)
    else:
        print("ok:  ", what)


def calls(path):
    if not os.path.exists(path):
        return []
    with open(path) as f:
        return [json.loads(l) for l in f if l.strip()]


WRITER = r"""
import json, random, sys, time
sys.path.insert(0, %r)
from radixk_exp import sweep
part, job, task = sys.argv[1], sys.argv[2], int(sys.argv[3])
random.seed(task)
for i in range(40):
    sweep.append_record(part, {"key": "k%%d-%%d" %% (task, i), "status": "ok", "point": {"i": i},
                               "slurm": {"job": job, "task": task}, "pad": "x" * random.randint(0, 5000)})
    time.sleep(random.random() * 0.01)
"""


def input_file_checks(tmp, fake, callf, runs):
    """A point whose machine (or table) file changed since it was recorded runs again; one whose
    files are the same does not; reuse does not copy a record of other files; a record without
    digests (an older runner's) is taken as it is."""
    mfile = os.path.join(tmp, "what-if.json")
    tfile = os.path.join(tmp, "table.json")
    for path, text in ((mfile, '{"name": "what-if", "bw": 1}'), (tfile, '{"rows": 1}')):
        with open(path, "w") as f:
            f.write(text)
    results = os.path.join(tmp, "inputs", "results.jsonl")
    pts = [{"machine": mfile, "procs": 3}, {"machine": "fake", "procs": 5, "ktable": tfile}]
    sweep.Sweep(pts, results, runs, jobs=1, sim=fake, progress=False).run()
    rec = sweep.read_results(results)[sweep.point_key(pts[0])]
    check(set(rec.get("inputs", {})) == {"machine", "calibration"}
          and set(sweep.read_results(results)[sweep.point_key(pts[1])].get("inputs", {})) == {"ktable", "calibration"},
          "a record carries the digests of the files its point reads: %r" % rec.get("inputs"))
    n = len(calls(callf))
    summ = sweep.Sweep(pts, results, runs, jobs=1, sim=fake, progress=False).run()
    check(summ["ran"] == 0 and len(calls(callf)) == n, "the same files: a rerun runs nothing")
    time.sleep(0.01)
    with open(mfile, "w") as f:
        f.write('{"name": "what-if", "bw": 2}')  # a what-if edited
    with open(tfile, "w") as f:
        f.write('{"rows": 2}')
    log = []

    class Stream:
        def write(self, s):
            log.append(s)

        def flush(self):
            pass
    s = sweep.Sweep(pts, results, runs, jobs=1, sim=fake, stream=Stream())
    summ = s.run()
    c = calls(callf)
    check(summ["ran"] == 2 and len(c) == n + 2 and s.stale_count == 2,
          "files edited since: both points run again (%d run, %d stale)" % (summ["ran"], s.stale_count))
    check(any("2 recorded with other input files" in m for m in log), "the rerun says why: %r" % "".join(log)[:300])
    check(not sweep.stale(sweep.read_results(results)[sweep.point_key(pts[0])]),
          "the new record is current")
    # reuse: a record of the old file is not copied into another study
    other = os.path.join(tmp, "inputs2", "results.jsonl")
    old = dict(rec, key=sweep.point_key(pts[0]))
    sweep.append_record(other, old)
    check(sweep.stale(old), "a record of the file before the edit is stale")
    summ = sweep.Sweep([pts[0]], os.path.join(tmp, "inputs3", "results.jsonl"), runs, jobs=1, sim=fake,
                       progress=False, reuse=[other]).run()
    check(summ["reused"] == 0 and summ["ran"] == 1, "reuse skips a stale record and simulates the point")
    # a record without digests (written before they were recorded) is kept
    legacy = os.path.join(tmp, "inputs4", "results.jsonl")
    sweep.append_record(legacy, {k: v for k, v in rec.items() if k != "inputs"})
    n = len(calls(callf))
    summ = sweep.Sweep([pts[0]], legacy, runs, jobs=1, sim=fake, progress=False).run()
    check(summ["ran"] == 0 and len(calls(callf)) == n, "a record without digests is not rerun")
    # a built-in name is its file in platforms/machines
    d = sweep.input_digests({"machine": "lens"})
    with open(os.path.join(sweep.MACHINES_DIR, "lens.json"), "rb") as f:
        want = sweep.hashlib.sha1(f.read()).hexdigest()[:16]
    check(d.get("machine") == want and "calibration" in d, "a built-in machine's digest is its file's: %r" % d)


def merge_parts_checks(tmp):
    """Slurm tasks' part files merged while they are written (by two
    mergers at once): every record once, none torn; a torn last line of a
    part is left for the next merge."""
    results = os.path.join(tmp, "merge", "results.jsonl")
    parts = sweep.parts_dir(results)
    os.makedirs(parts)
    writers = [subprocess.Popen([sys.executable, "-c", WRITER % os.path.dirname(HERE),
                                 os.path.join(parts, "77_%d.jsonl" % t), "77", str(t)]) for t in range(8)]
    merger = subprocess.Popen([sys.executable, "-c",
                               "import sys, time; sys.path.insert(0, %r)\n"
                               "from radixk_exp import sweep\n"
                               "for _ in range(60):\n"
                               "    sweep.merge_parts(%r); time.sleep(0.01)\n" % (os.path.dirname(HERE), results)])
    while any(w.poll() is None for w in writers):
        sweep.merge_parts(results)
        time.sleep(0.005)
    merger.wait()
    sweep.merge_parts(results, remove_jobs=["77"])
    with open(results, "rb") as f:
        raw = f.read()
    lines = raw.splitlines()
    keys = [json.loads(x)["key"] for x in lines]
    check(len(keys) == 320 and len(set(keys)) == 320 and raw.endswith(b"\n"),
          "8 part files merged while written, by two mergers: 320 records, each once, none torn (%d lines)"
          % len(lines))
    check(not [f for f in os.listdir(parts) if f.endswith(".jsonl")], "part files of an ended job removed")
    part = os.path.join(parts, "78_0.jsonl")
    with open(part, "w") as f:
        f.write('{"key": "torn", "status": "ok", "slurm": {"job": "78", "task": 0}, "po')
    new = sweep.merge_parts(results)
    check(new == [], "a torn last line of a part file is not merged")
    sweep.append_record(part, {"key": "after", "status": "ok", "slurm": {"job": "78", "task": 0}})
    new = sweep.merge_parts(results)
    check([r["key"] for r in new] == ["after"] and sweep.merge_parts(results) == [],
          "the next whole record is merged once")


def main():
    tmp = tempfile.mkdtemp(prefix="radixk-sweep-test-")
    fake = os.path.join(tmp, "fake-sim")
    with open(fake, "w") as f:
        f.write(FAKE)
    os.chmod(fake, 0o755)
    callf = os.path.join(tmp, "calls.jsonl")
    os.environ["FAKE_CALLS"] = callf
    results = os.path.join(tmp, "results.jsonl")
    runs = os.path.join(tmp, "runs")

    # keys
    check(sweep.point_key({"a": 1, "b": "x"}) == sweep.point_key({"b": "x", "a": 1}), "key ignores option order")
    check(sweep.point_key({"a": 1}) == sweep.point_key({"a": 1, "run_dir": "/x", "trace": False}),
          "key ignores run folder and False flags")
    check(sweep.point_key({"a": 1}) != sweep.point_key({"a": 2}), "key depends on values")
    check(sweep.point_args({"procs": 8, "trace": True, "lb": None, "run_dir": "/x"}) == ["--procs", "8", "--trace"],
          "options become arguments")

    pts = [{"machine": "fake", "procs": p} for p in (2, 4, 8, 16)] + [{"machine": "fake", "procs": 32, "fail": True}]
    s = sweep.Sweep(pts, results, runs, jobs=2, sim=fake, progress=False, row=lambda p: p["procs"])
    summary = s.run()
    recs = sweep.read_results(results)
    check(summary["ran"] == 5 and summary["failed"] == 1, "first sweep ran 5 points, 1 failed")
    check(len(recs) == 5, "5 records written")
    bad = recs[sweep.point_key(pts[-1])]
    check(bad["status"] == "failed" and "asked to fail" in bad["log_tail"], "failure recorded with the log tail")
    check("in RUN_DIR by <outside the repo>/fake-sim" in bad["log_tail"] and tmp not in bad["log_tail"],
          "the log tail names no absolute path (run folder, simulator): %r" % bad["log_tail"])
    good = recs[sweep.point_key(pts[0])]
    check(good["status"] == "ok" and good["records"][0]["ks"] == [2], "success recorded with the run's JSON")
    check(not os.path.exists(os.path.join(runs, good["key"])), "successful run folder removed")
    check(os.path.isdir(sweep.run_dir_of(bad, results)) and not os.path.isabs(bad["run_dir"]),
          "failed run folder kept, recorded relative to the results file")

    n = len(calls(callf))
    sweep.Sweep(pts, results, runs, jobs=2, sim=fake, progress=False).run()
    check(len(calls(callf)) == n, "rerun runs nothing")

    # a crash in the middle of writing a line
    with open(results, "a") as f:
        f.write('{"key": "deadbeef", "status": "ok", "poi')
    more = pts + [{"machine": "fake", "procs": 64}]
    sweep.Sweep(more, results, runs, jobs=2, sim=fake, progress=False).run()
    c = calls(callf)
    check(len(c) == n + 1 and c[-1]["procs"] == "64", "after a torn line only the new point runs")
    recs = sweep.read_results(results)
    check(sweep.point_key(more[-1]) in recs and len(recs) == 6, "torn line skipped, new record readable")

    # retry failures on request: the point still fails, is rerun once and
    # keeps one key
    sweep.Sweep(more, results, runs, jobs=2, sim=fake, progress=False, retry_failed=True).run()
    check(len(calls(callf)) == n + 2, "retry_failed reruns only the failed point")
    check(len(sweep.read_results(results)) == 6, "retried point keeps one key (last record wins)")

    # the report's coverage section: rows done, failed, not started
    grid = more + [{"machine": "fake", "procs": 128}, {"machine": "other", "procs": 8}]
    cov = "\n".join(study.coverage_md(os.path.dirname(results), grid))
    check("5 of 8 simulations done" in cov, "coverage counts the grid's done points")
    check("| fake | 2 | 1/1 (complete) |  |" in cov and "| fake | 32 | 0/1 | 1 |" in cov,
          "coverage marks complete and failed rows")
    check("- fake: not started at p = 128" in cov and "- other: not started at p = 8" in cov,
          "coverage lists the rows not started per machine")

    # reuse: a point another results file holds (successfully) is copied, not
    # simulated; a failed record there is not taken
    other = os.path.join(tmp, "other", "results.jsonl")
    shared = {"machine": "fake", "procs": 256}
    sweep.Sweep([shared, {"machine": "fake", "procs": 512, "fail": True}], other, runs, jobs=1, sim=fake,
                progress=False).run()
    n = len(calls(callf))
    grid2 = more + [shared, {"machine": "fake", "procs": 512, "fail": True}]
    summ = sweep.Sweep(grid2, results, runs, jobs=1, sim=fake, progress=False, reuse=[other, results]).run()
    c = calls(callf)
    recs = sweep.read_results(results)
    got = recs.get(sweep.point_key(shared), {})
    check(summ.get("reused") == 1 and len(c) == n + 1 and c[-1]["procs"] == "512",
          "reuse copies the other file's successful record and simulates only the rest")
    check(got.get("status") == "ok" and got.get("reused_from") == os.path.join("other", "results.jsonl")
          and got["records"][0]["ks"] == [256], "the copied record keeps its result and says where it came from")
    n = len(calls(callf))
    sweep.Sweep(grid2, results, runs, jobs=1, sim=fake, progress=False, reuse=[other]).run()
    check(len(calls(callf)) == n, "a copied record counts as done on the next run")

    # an explicit "engine": "smpi" (the validation study's SMPI side) is SMPI's default, the
    # same simulation as a point without it; a model record is not
    val = os.path.join(tmp, "val", "results.jsonl")
    smpi_pt = {"machine": "fake", "procs": 1024, "engine": "smpi"}
    model_pt = {"machine": "fake", "procs": 2048, "engine": "model"}
    sweep.Sweep([smpi_pt, model_pt], val, runs, jobs=1, sim=fake, progress=False).run()
    n = len(calls(callf))
    plain = [{"machine": "fake", "procs": 1024}, {"machine": "fake", "procs": 2048}]
    summ = sweep.Sweep(plain, results, runs, jobs=1, sim=fake, progress=False, reuse=[val]).run()
    c = calls(callf)
    recs = sweep.read_results(results)
    got = recs.get(sweep.point_key(plain[0]), {})
    check(summ.get("reused") == 1 and len(c) == n + 1 and c[-1]["procs"] == "2048" and "engine" not in c[-1],
          "an engine-smpi record is reused for the point without an engine; the model's is simulated")
    check(got.get("point") == plain[0] and got.get("key") == sweep.point_key(plain[0])
          and got["records"][0]["ks"] == [1024] and got.get("reused_from") == os.path.join("val", "results.jsonl"),
          "the reused record is filed under the point's own key and options")
    # a kept run folder (relative to its own results file) is rebased onto the new one
    deep = os.path.join(tmp, "deep", "er", "results.jsonl")
    kept_pt = {"machine": "fake", "procs": 4096}
    sweep.append_record(deep, {"key": sweep.point_key(kept_pt), "point": kept_pt, "status": "ok",
                               "records": [{"ok": True, "total_s": 4.096, "ks": [4096]}], "run_dir": "runs/x"})
    sweep.Sweep([kept_pt], results, runs, jobs=1, sim=fake, progress=False, reuse=[deep]).run()
    got = sweep.read_results(results).get(sweep.point_key(kept_pt), {})
    check(got.get("run_dir") == os.path.join("deep", "er", "runs", "x")
          and sweep.run_dir_of(got, results) == os.path.join(tmp, "deep", "er", "runs", "x"),
          "the reused record's run folder still names the original one: %r" % got.get("run_dir"))
    check(sweep.simulation_key(smpi_pt) == sweep.point_key(plain[0])
          and sweep.simulation_key(model_pt) != sweep.point_key(plain[1]),
          "simulation_key drops only engine smpi")
    input_file_checks(tmp, fake, callf, runs)

    # Ctrl-C, and SIGTERM (a batch system's stop, `kill`): run a sweep in a
    # child process, signal it after the first records land, check nothing is
    # lost or half-written and the rerun completes only the rest.
    slow = [{"machine": "fake", "procs": p, "sleep": s} for p, s in ((1, 0.1), (3, 0.1), (5, 30), (7, 30), (9, 0.1))]
    for sig, name in ((signal.SIGTERM, "SIGTERM"), (signal.SIGINT, "Ctrl-C")):
        results2 = os.path.join(tmp, "results-%s.jsonl" % name)
        child_src = (
            "import sys, json, signal; sys.path.insert(0, %r)\n"
            "signal.signal(signal.SIGINT, signal.default_int_handler)\n"  # as in a terminal, even if started in the background
            "from radixk_exp import sweep\n"
            "pts = json.loads(%r)\n"
            "s = sweep.Sweep(pts, %r, %r, jobs=2, sim=%r)\n"
            "try:\n"
            "    s.run()\n"
            "except KeyboardInterrupt:\n"
            "    print(json.dumps(s.interrupted_summary)); sys.exit(1)\n"
            % (os.path.dirname(HERE), json.dumps(slow), results2, runs, fake))
        child = subprocess.Popen([sys.executable, "-c", child_src], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        t0 = time.time()
        while time.time() - t0 < 20:
            if len(sweep.read_results(results2)) >= 2:
                break
            time.sleep(0.05)
        time.sleep(0.3)  # the two slow points are now running
        child.send_signal(sig)
        try:
            out, err = child.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            child.kill()
            out, err = child.communicate()
        elapsed = time.time() - t0
        recs2 = sweep.read_results(results2)
        check(child.returncode != 0 and b"interrupted" in err, "%s stops the sweep and says so" % name)
        try:
            isumm = json.loads(out.decode() or "{}")
        except ValueError:
            isumm = {}
        check(isumm.get("ran") == 2 and isumm.get("total") == 5 and isumm.get("failed") == 0,
              "%s: the sweep keeps the counts of what it did for the invocation log" % name)
        check(elapsed < 15, "%s does not wait for running simulations (%.1fs)" % (name, elapsed))
        check(len(recs2) == 2 and all(r["status"] == "ok" for r in recs2.values()),
              "%s: finished points kept, interrupted ones not recorded as failures" % name)
        with open(results2, "rb") as f:
            raw = f.read()
        check(raw.endswith(b"\n") and all(json.loads(l) for l in raw.splitlines()),
              "no partial line after %s" % name)
        ps = subprocess.run(["ps", "-eo", "args"], capture_output=True, text=True).stdout
        check("--sleep 30" not in ps, "%s: interrupted simulations were killed" % name)
    # resume with a 1 s limit per point: the two slow points time out and are
    # recorded as failures, the fast one runs
    summary = sweep.Sweep(slow, results2, runs, jobs=2, sim=fake, progress=False, timeout=1).run()
    recs2 = sweep.read_results(results2)
    check(summary["ran"] == 3 and summary["skipped"] == 2, "resume runs only the 3 unfinished points")
    check(sum(r["status"] == "failed" and "timeout" in r["reason"] for r in recs2.values()) == 2,
          "timeouts recorded as failures")

    # a simulation killed by a signal: the reason names it; SIGKILL (no timeout) names the OOM killer
    results3 = os.path.join(tmp, "killed.jsonl")
    killed = {"machine": "fake", "procs": 8, "killself": True}
    sweep.Sweep([killed], results3, runs, jobs=1, sim=fake, progress=False).run()
    rk = sweep.read_results(results3)[sweep.point_key(killed)]
    check(rk["status"] == "failed" and rk["returncode"] == -9 and "killed by SIGKILL" in rk["reason"]
          and "out-of-memory killer" in rk["reason"] and "--retry-failed" in rk["reason"],
          "a SIGKILLed simulation's reason names the signal and the likely OOM killer: %r" % rk.get("reason"))
    check(sweep.exit_reason(3) == "exit status 3" and "SIGTERM" in sweep.exit_reason(-15)
          and "out-of-memory" not in sweep.exit_reason(-15), "other exits keep their status; SIGTERM is named alone")

    # A simulator stopped by SIGTERM from outside just before its runner is (scancel signals every
    # process of the task; the simulator may die first): the point is not recorded as failed.
    results4 = os.path.join(tmp, "term.jsonl")
    both = {"machine": "fake", "procs": 10, "termboth": True}
    child_src = (
        "import os, sys, json; sys.path.insert(0, %r)\n"
        "os.environ['FAKE_RUNNER_PID'] = str(os.getpid())\n"
        "from radixk_exp import sweep\n"
        "try:\n"
        "    sweep.Sweep([json.loads(%r)], %r, %r, jobs=1, sim=%r, progress=False).run()\n"
        "except KeyboardInterrupt:\n"
        "    sys.exit(1)\n" % (os.path.dirname(HERE), json.dumps(both), results4, runs, fake))
    child = subprocess.run([sys.executable, "-c", child_src], capture_output=True, timeout=60)
    check(child.returncode != 0 and sweep.point_key(both) not in sweep.read_results(results4),
          "a simulator SIGTERMed just before its runner: the point is not recorded (the rerun runs it)")
    # ... and stopped alone (someone killed the simulator only): recorded as failed, signal named
    alone = {"machine": "fake", "procs": 11, "termself": True}
    sweep.Sweep([alone], results4, runs, jobs=1, sim=fake, progress=False).run()
    ra = sweep.read_results(results4).get(sweep.point_key(alone), {})
    check(ra.get("status") == "failed" and "killed by SIGTERM" in ra.get("reason", ""),
          "a simulator SIGTERMed alone is recorded as failed, the signal named: %r" % ra.get("reason"))

    merge_parts_checks(tmp)

    if failures:
        print("%d check(s) failed; files in %s" % (len(failures), tmp))
        return 1
    import shutil
    shutil.rmtree(tmp, ignore_errors=True)
    print("all sweep resume checks passed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
