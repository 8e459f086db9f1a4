#!/usr/bin/python3
"""End-to-end test of the Slurm backend (--backend slurm) against a real Slurm.

Starts a single-node Slurm from Debian's slurm-wlm and munge in a temporary
folder (tests/slurm_cluster.py: its own key, socket, free ports, state and
spool; no system service) and always stops it, also on failure. Then:

 A. the real radixk-sim (argument 1; lens, p = 8, 4 MP, k = 2, 4, 8): ktune.py
    with --backend slurm (one point per task, so the tasks end at about the
    same time) gives records equal to a local run's, field for field, except
    wall_s and finished (the run's own wall time and clock) and the added
    "slurm" field (job and task); the report's CSVs are byte-identical; the
    driver prints squeue progress lines and the local [n/total] lines.
    Then a second placement without --slurm-wait submits and returns, and
    the same command with --slurm-wait merges it, submitting nothing twice.
    Without argument 1 this part uses the fake simulator.
 B. a fake simulator (tests/test_sweep_resume.py's pattern, plus a point
    that waits while a marker file exists): three tasks of two points, as
    two arrays (at most two tasks per array, as MaxArraySize splits a large
    grid), one point fails. The task holding the waiting point is cancelled (scancel)
    mid-way: its points get no record (not a failure), the simulator it ran
    is killed, the other tasks' records are merged, none torn; the failure
    is recorded with its log tail as locally; the records equal a local
    run's. A rerun without --slurm-wait submits only the two points left;
    a rerun with it follows that job (does not submit again) and finishes
    them; a last rerun says it skips one recorded failure and how to retry.

If slurm-wlm or munge is missing the test FAILS (scripts/setup.sh installs
them). 15-60 s."""

import json
import os
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
EXP = os.path.dirname(HERE)
sys.path.insert(0, EXP)
sys.path.insert(0, HERE)

import slurm_cluster  # noqa: E402
from radixk_exp import sweep  # noqa: E402

FAKE = r'''#!/usr/bin/python3
import json, os, sys, time
a = sys.argv[1:]
if a == ["--help"]:
    print("fake radixk-sim"); sys.exit(0)
opt = {}
i = 0
while i < len(a):
    k = a[i][2:]
    if i + 1 < len(a) and not a[i + 1].startswith("--"):
        opt[k] = a[i + 1]; i += 2
    else:
        opt[k] = True; i += 1
with open(os.environ["FAKE_CALLS"], "a") as f:
    f.write(json.dumps(dict(opt, pid=os.getpid())) + "\n")
print("fake radixk-sim starting", flush=True)
if "hold" in opt:
    t0 = time.time()  # at most 60 s, should the test die and leave the marker
    while os.path.exists(os.environ["FAKE_HOLD"]) and time.time() - t0 < 60:
        time.sleep(0.1)
if "fail" in opt:
    print("error: asked to fail (p=%s)" % opt.get("procs"), file=sys.stderr)
    sys.exit(3)
with open(opt["json"], "w") as f:
    f.write(json.dumps({"ok": True, "total_s": 0.001 * int(opt["procs"]), "ks": [int(opt["procs"])]}) + "\n")
'''

# fields that legitimately differ between two runs of the same point
VARYING = ("wall_s", "finished", "slurm")

failures = []


def check(cond, what):
    print(("ok:   " if cond else "FAIL: ") + what, flush=True)
    if not cond:
        failures.append(what)


def stable(rec):
    return {k: v for k, v in rec.items() if k not in VARYING}


def same_records(a, b):
    """Do two results files hold the same records, but for VARYING?"""
    ra, rb = sweep.read_results(a), sweep.read_results(b)
    diff = [k for k in set(ra) | set(rb) if k not in ra or k not in rb or stable(ra[k]) != stable(rb[k])]
    return (len(ra) > 0 and not diff), diff


def calls(path):
    if not os.path.exists(path):
        return []
    with open(path) as f:
        return [json.loads(line) for line in f if line.strip()]


def alive(pid):
    try:
        with open("/proc/%d/stat" % pid) as f:
            return f.read().split()[2] != "Z"
    except OSError:
        return False


def part_a(cluster, sim, tmp, fake):
    real = sim is not None
    sim = sim or fake
    base = [sys.executable, os.path.join(EXP, "ktune.py"), "--machines", "lens", "--procs", "8", "--sizes", "4",
            "--k", "2,4,8", "--seeds", "1", "--sim", sim]
    env = cluster.env()
    outs = {}
    slurm = ["--backend", "slurm", "--slurm-poll", "0.5", "--points-per-task", "1", "--partition", "test",
             "--time-limit", "5", "--mem", "500M"]
    def ktune(name, extra):
        out = os.path.join(tmp, "a-" + name)
        r = subprocess.run(base + ["--out", out, "--runs-dir", out + "-runs"] + extra, env=env,
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, timeout=240,
                           preexec_fn=slurm_cluster.die_with_parent)
        if r.returncode != 0 and real:
            print(r.stderr[-3000:])
        return out, r
    for name, extra in (("local", ["--jobs", "2"]), ("slurm", slurm + ["--slurm-wait"])):
        outs[name] = ktune(name, extra)
    (lo, rl), (so, rs) = outs["local"], outs["slurm"]
    what = "real radixk-sim" if real else "fake simulator"
    check(rs.stderr.count("slurm: submitted job") == 1, "A: ktune --backend slurm --slurm-wait submits one job")
    if real:  # the fake's JSON lacks ktune's fields: then only the records are compared
        check(rl.returncode == 0 and rs.returncode == 0, "A: ktune runs locally and through Slurm (exit 0)")
    ok, diff = same_records(os.path.join(lo, "results.jsonl"), os.path.join(so, "results.jsonl"))
    check(ok and len(sweep.read_results(os.path.join(so, "results.jsonl"))) == 3,
          "A (%s): Slurm records equal the local run's but for %s (%s)" % (what, ", ".join(VARYING), diff or "3 of 3"))
    recs = sweep.read_results(os.path.join(so, "results.jsonl"))
    check(len({r["slurm"]["task"] for r in recs.values() if "slurm" in r}) == 3,
          "A: one task per point, each record names its job and task")
    if real:
        for f in ("summary.csv", "targets.csv"):
            with open(os.path.join(lo, f), "rb") as x, open(os.path.join(so, f), "rb") as y:
                check(x.read() == y.read(), "A: %s byte-identical to the local run's" % f)
    check("slurm: job " in rs.stderr and "task(s):" in rs.stderr, "A: progress lines from squeue")
    check("[3/3] ok " in rs.stderr, "A: the local backend's [n/total] lines")
    check(not os.path.exists(os.path.join(so, "results.parts")) or
          not [f for f in os.listdir(os.path.join(so, "results.parts")) if f.endswith(".jsonl")],
          "A: part files removed once merged")
    # a second placement without --slurm-wait: submits and returns; the
    # same command with --slurm-wait then merges (following the job if it
    # still runs) and submits nothing more
    _, r1 = ktune("slurm", slurm + ["--seeds", "2"])
    _, r2 = ktune("slurm", slurm + ["--seeds", "2", "--slurm-wait"])
    # (with the fake simulator ktune's report cannot be drawn, so its exit code is not checked)
    check((r1.returncode == 0 or not real) and "3 to run" in r1.stderr and "slurm: submitted job" in r1.stderr
          and "not waiting" in r1.stderr,
          "A: without --slurm-wait ktune submits the 3 new points and returns" + (" (exit 0)" if real else ""))
    check((r2.returncode == 0 or not real) and "submitted job" not in r2.stderr
          and len(sweep.read_results(os.path.join(so, "results.jsonl"))) == 6,
          "A: rerun with --slurm-wait: 6 records, nothing submitted twice" + (" (exit 0)" if real else ""))


def driver(cluster, pts, results, runs, fake, wait, stream_to):
    """Run a sweep with the Slurm backend in a child process."""
    src = ("import sys, json; sys.path.insert(0, %r)\n"
           "from radixk_exp import sweep, slurm\n"
           "be = slurm.SlurmBackend(points_per_task=2, wait=%r, poll=0.5, partition='test', max_array_size=2)\n"
           "s = sweep.Sweep(json.loads(%r), %r, %r, sim=%r, backend=be)\n"
           "print(json.dumps(s.run()))\n" % (EXP, wait, json.dumps(pts), results, runs, fake))
    return subprocess.Popen([sys.executable, "-c", src], env=cluster.env(), stdout=subprocess.PIPE,
                            stderr=open(stream_to, "w"), text=True,
                            preexec_fn=slurm_cluster.die_with_parent)  # dies with the test


def part_b(cluster, tmp, fake, callf, hold):
    pts = [{"machine": "fake", "procs": 1}, {"machine": "fake", "procs": 2},
           {"machine": "fake", "procs": 3, "hold": True}, {"machine": "fake", "procs": 4},
           {"machine": "fake", "procs": 5, "fail": True}, {"machine": "fake", "procs": 6}]
    results = os.path.join(tmp, "b", "results.jsonl")
    runs = os.path.join(tmp, "b-runs")
    open(hold, "w").close()
    log1 = os.path.join(tmp, "b1.log")
    d = driver(cluster, pts, results, runs, fake, True, log1)
    held = None
    t0 = time.time()
    while time.time() - t0 < 90 and held is None:
        held = next((c for c in calls(callf) if c.get("hold") and c.get("procs") == "3"), None)
        time.sleep(0.2)
    check(held is not None, "B: the held point started in its task")
    if held is None:
        d.kill()
        return
    jobs = json.load(open(os.path.join(sweep.parts_dir(results), "jobs.json")))
    check([j["tasks"] for j in jobs] == [2, 1], "B: 3 tasks, at most 2 per array: two arrays")
    job = jobs[0]["job"]
    time.sleep(0.5)
    r = cluster.run("scancel", "%s_1" % job)
    check(r.returncode == 0, "B: scancel %s_1 (the task running the held point)" % job)
    try:
        out, _ = d.communicate(timeout=90)
    except subprocess.TimeoutExpired:
        d.kill()
        out = ""
    err = open(log1).read()
    recs = sweep.read_results(results)
    keys = {sweep.point_key(p): p for p in pts}
    missing = [keys[k]["procs"] for k in keys if k not in recs]
    check(d.returncode == 0 and sorted(missing) == [3, 4],
          "B: after the cancel, the cancelled task's 2 points have no record, the others do (missing %s)" % missing)
    check("2 point(s) have no record" in err and "CANCELLED" in err and "rerun this command" in err,
          "B: the driver says which points lack a record, why, and that a rerun submits them")
    t1 = time.time()
    while alive(held["pid"]) and time.time() - t1 < 15:
        time.sleep(0.2)
    check(not alive(held["pid"]), "B: the cancelled task's simulator was killed")
    bad = recs.get(sweep.point_key(pts[4]), {})
    check(bad.get("status") == "failed" and "asked to fail" in bad.get("log_tail", ""),
          "B: a failing point is recorded as failed with its log tail, as locally")
    with open(results, "rb") as f:
        raw = f.read()
    lines = raw.splitlines()
    check(raw.endswith(b"\n") and all(json.loads(x) for x in lines) and len(lines) == 4,
          "B: results.jsonl holds 4 whole lines, one per recorded point (no duplicate, none torn)")

    # rerun without waiting: submits the 2 points left, returns at once (the
    # held point holds the new job until the marker goes)
    log2 = os.path.join(tmp, "b2.log")
    d = driver(cluster, pts, results, runs, fake, False, log2)
    out, _ = d.communicate(timeout=60)
    err = open(log2).read()
    summ = json.loads(out.strip().splitlines()[-1]) if out.strip() else {}
    check(d.returncode == 0 and "2 to run" in err and "submitted job" in err and summ.get("ran") == 0,
          "B: a rerun without --slurm-wait submits only the 2 points left and returns")
    check("1 of them recorded failures, skipped: --retry-failed reruns them" in err,
          "B: the rerun says it skips 1 recorded failure and how to retry it")
    # rerun with waiting: follows that job instead of submitting another
    log3 = os.path.join(tmp, "b3.log")
    d = driver(cluster, pts, results, runs, fake, True, log3)
    t1 = time.time()
    while "following it" not in open(log3).read() and d.poll() is None and time.time() - t1 < 60:
        time.sleep(0.2)
    os.unlink(hold)  # now let the held point finish
    out, _ = d.communicate(timeout=120)
    err = open(log3).read()
    recs = sweep.read_results(results)
    check(d.returncode == 0 and "still queued or running: following it" in err and "submitted job" not in err,
          "B: a rerun while the job runs follows it, submits nothing")
    check(len(recs) == 6 and recs[sweep.point_key(pts[2])]["status"] == "ok",
          "B: the resubmission finished the cancelled task's points: 6 of 6 recorded")
    # the same points run locally: the same records
    local = os.path.join(tmp, "b-local", "results.jsonl")
    sweep.Sweep(pts, local, runs, jobs=2, sim=fake, progress=False).run()  # same run folders: same log tails
    ok, diff = same_records(local, results)
    check(ok, "B: records equal a local run's but for %s (%s)" % (", ".join(VARYING), diff or "6 of 6"))
    n = len(calls(callf))
    log4 = os.path.join(tmp, "b4.log")
    d = driver(cluster, pts, results, runs, fake, True, log4)
    d.communicate(timeout=60)
    err = open(log4).read()
    check("0 to run" in err and "submitted" not in err and len(calls(callf)) == n, "B: a last rerun runs nothing")


def main():
    sim = sys.argv[1] if len(sys.argv) > 1 and sys.argv[1] else None
    tmp = tempfile.mkdtemp(prefix="radixk-slurm-test-")
    fake = os.path.join(tmp, "fake-sim")
    with open(fake, "w") as f:
        f.write(FAKE)
    os.chmod(fake, 0o755)
    callf = os.path.join(tmp, "calls.jsonl")
    hold = os.path.join(tmp, "hold")
    os.environ["FAKE_CALLS"] = callf
    os.environ["FAKE_HOLD"] = hold
    t0 = time.time()
    try:
        cluster = slurm_cluster.LocalSlurm()
    except slurm_cluster.Unavailable as e:
        print("FAIL: %s" % e)
        return 1
    try:
        with cluster:
            print("ok:   single-node Slurm up in %.1fs (%s, ports %d/%d)"
                  % (time.time() - t0, cluster.dir, cluster.ctld_port, cluster.d_port), flush=True)
            part_a(cluster, sim, tmp, fake)
            part_b(cluster, tmp, fake, callf, hold)
            if failures:
                print(cluster.logs())
    except Exception as e:  # a daemon that would not start, a timeout
        check(False, "the test ran to its end (%s: %s)" % (type(e).__name__, e))
    leftovers = [line for line in subprocess.run(["ps", "-eo", "args"], capture_output=True, text=True).stdout
                 .splitlines() if cluster.dir and cluster.dir in line]
    check(not leftovers, "Slurm stopped: no daemon or task of the test cluster left (%s)" % leftovers)
    print("%.0fs" % (time.time() - t0))
    if failures:
        print("%d check(s) failed; files in %s" % (len(failures), tmp))
        return 1
    import shutil
    shutil.rmtree(tmp, ignore_errors=True)
    print("all Slurm backend checks passed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
