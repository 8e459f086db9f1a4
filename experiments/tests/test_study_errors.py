#!/usr/bin/python3
"""What a new user meets before and while a study runs, with a fake radixk-sim.

Checks, each through the real command (ktune.py, 3 points):
- a missing simulator (--sim, $RADIXK_SIM, or the default build/sim/radixk-sim
  of a copy of the repository in another folder run from a third folder),
  one that is not executable, an output folder that cannot be written and a
  Python without matplotlib: one error naming the problem and the fix, exit
  status 2, in well under a second per case, nothing recorded;
- the copy of the repository finds the paper's tables and the simulator
  relative to itself, and scripts/study.sh runs the study from any folder;
- a failure of the runner itself (the simulator stops being executable in
  the middle of a sweep) is not recorded: the command stops with one error,
  the points that finished are kept, and the rerun after the fix runs the
  rest; a record an older runner wrote for such a failure counts as not run;
- a rerun says how many recorded failures it skips and that --retry-failed
  reruns them; --retry-failed does.
"""

import json
import os
import shutil
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
EXP = os.path.dirname(HERE)
REPO = os.path.dirname(EXP)
sys.path.insert(0, EXP)

from radixk_exp import sweep  # noqa: E402

# A fake radixk-sim with ktune's fields. FAKE_BREAK_AFTER=N: after N
# simulations it removes its own execute bit (the next start fails).
FAKE = r'''#!/usr/bin/python3
import json, os, sys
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
    f.write(json.dumps(opt) + "\n")
n = sum(1 for _ in open(os.environ["FAKE_CALLS"]))
if os.environ.get("FAKE_BREAK_AFTER") and n >= int(os.environ["FAKE_BREAK_AFTER"]):
    os.chmod(sys.argv[0], 0o644)
if os.environ.get("FAKE_FAIL_K") == opt.get("k"):
    print("error: asked to fail at k=%s" % opt["k"], file=sys.stderr); sys.exit(3)
k, p = int(opt["k"]), int(opt["procs"])
with open(opt["json"], "w") as f:
    f.write(json.dumps({"ok": True, "total_s": 0.01 * abs(k - 4) + 0.001 * p, "overlap_O": 0.1,
                        "compression_ratio": 2.0, "ks": [k] if k < p else [p]}) + "\n")
'''

ARGS = ["--machines", "lens", "--procs", "8", "--sizes", "4", "--k", "2,4,8", "--seeds", "1", "--jobs", "1"]

failures = []


def check(cond, what):
    print(("ok:   " if cond else "FAIL: ") + what, flush=True)
    if not cond:
        failures.append(what)


def ktune(extra, env=None, cwd=None, script=None, timeout=60):
    t0 = time.time()
    r = subprocess.run([sys.executable, script or os.path.join(EXP, "ktune.py")] + ARGS + extra,
                       stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, timeout=timeout,
                       env=env or os.environ, cwd=cwd)
    r.elapsed = time.time() - t0
    return r


def one_error(r, *words):
    """Exit 2 with a single `error:` line holding every word."""
    lines = [line for line in r.stderr.splitlines() if line.strip()]
    return (r.returncode == 2 and len(lines) == 1 and lines[0].startswith("error: ")
            and all(w in lines[0] for w in words))


def calls(path):
    if not os.path.exists(path):
        return []
    with open(path) as f:
        return [c for c in (json.loads(line) for line in f if line.strip()) if "help" not in c]


def main():
    tmp = tempfile.mkdtemp(prefix="radixk-study-errors-")
    fake = os.path.join(tmp, "fake-sim")
    with open(fake, "w") as f:
        f.write(FAKE)
    os.chmod(fake, 0o755)
    callf = os.path.join(tmp, "calls.jsonl")
    os.environ["FAKE_CALLS"] = callf
    env = dict(os.environ)
    env.pop("RADIXK_SIM", None)

    def out_of(name):
        return ["--out", os.path.join(tmp, name), "--runs-dir", os.path.join(tmp, name + "-runs")]

    def nothing_recorded(name):
        return not os.path.exists(os.path.join(tmp, name, "results.jsonl")) and not calls(callf)

    # -- before any point runs ---------------------------------------------
    r = ktune(["--sim", os.path.join(tmp, "no-such-sim")] + out_of("o1"), env=env)
    check(one_error(r, "radixk-sim not found at", "no-such-sim", "scripts/build.sh", "--sim")
          and nothing_recorded("o1") and r.elapsed < 10,
          "--sim to a missing program: one error with the fix, nothing recorded (%.1fs): %s"
          % (r.elapsed, r.stderr.strip()[:200]))
    r = ktune(out_of("o2"), env=dict(env, RADIXK_SIM=os.path.join(tmp, "gone", "radixk-sim")))
    check(one_error(r, "radixk-sim not found at", "gone") and nothing_recorded("o2"),
          "$RADIXK_SIM to a missing program: one error naming it")
    notexec = os.path.join(tmp, "not-exec")
    shutil.copy(fake, notexec)
    os.chmod(notexec, 0o644)
    r = ktune(["--sim", notexec] + out_of("o3"), env=env)
    check(one_error(r, "not an executable file", "scripts/build.sh") and nothing_recorded("o3"),
          "a simulator that is not executable: one error")
    afile = os.path.join(tmp, "a-file")
    open(afile, "w").close()
    r = ktune(["--sim", fake, "--out", os.path.join(afile, "sub"), "--runs-dir", os.path.join(tmp, "r4")], env=env)
    check(one_error(r, "cannot write to", "--out") and not calls(callf),
          "an output folder that cannot be created: one error naming --out: %s" % r.stderr.strip()[:160])
    r = ktune(["--sim", fake, "--runs-dir", os.path.join(afile, "sub"), "--out", os.path.join(tmp, "o5")], env=env)
    check(one_error(r, "cannot write to", "--runs-dir") and nothing_recorded("o5"),
          "a runs folder that cannot be created: one error naming --runs-dir")
    r = ktune(["--sim", fake, "--reuse", os.path.join(tmp, "no-such-study")] + out_of("o5b"), env=env)
    check(r.returncode == 2 and "--reuse" in r.stderr and "no such results file" in r.stderr
          and nothing_recorded("o5b"), "--reuse of a missing results file: refused before anything runs: %s"
          % r.stderr.strip().splitlines()[-1][:160])
    nomp = os.path.join(tmp, "no-matplotlib", "matplotlib")
    os.makedirs(nomp)
    with open(os.path.join(nomp, "__init__.py"), "w") as f:
        f.write("raise ImportError('No module named matplotlib (test stand-in)')\n")
    r = ktune(["--sim", fake] + out_of("o6"), env=dict(env, PYTHONPATH=os.path.dirname(nomp)))
    check(one_error(r, "Python module matplotlib is missing", "scripts/study.sh") and nothing_recorded("o6"),
          "a Python without matplotlib: one error naming scripts/study.sh, nothing run")

    # -- a copy of the repository elsewhere, run from a third folder ---------
    clone = os.path.join(tmp, "elsewhere", "radixk")
    shutil.copytree(EXP, os.path.join(clone, "experiments"),
                    ignore=shutil.ignore_patterns("results", "runs", "__pycache__"))
    shutil.copytree(os.path.join(REPO, "scripts"), os.path.join(clone, "scripts"))
    os.makedirs(os.path.join(clone, "compositor", "data"))
    shutil.copy(os.path.join(REPO, "compositor", "data", "target_k_tables.json"),
                os.path.join(clone, "compositor", "data"))
    cwd = os.path.join(tmp, "cwd")
    os.makedirs(cwd)
    r = ktune(["--quick"], env=env, cwd=cwd, script=os.path.join(clone, "experiments", "ktune.py"))
    check(one_error(r, "radixk-sim not found at build/sim/radixk-sim of the repository %s:" % clone,
                    "scripts/build.sh")
          and not os.path.exists(os.path.join(clone, "experiments", "results", "ktune-quick", "results.jsonl")),
          "a copy elsewhere looks for its own build/sim/radixk-sim: %s" % r.stderr.strip()[:200])
    os.makedirs(os.path.join(clone, "build", "sim"))
    shutil.copy(fake, os.path.join(clone, "build", "sim", "radixk-sim"))
    r = subprocess.run([os.path.join(clone, "scripts", "study.sh"), "ktune"] + ARGS, cwd=cwd, env=env,
                       stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, timeout=60)
    res = os.path.join(clone, "experiments", "results", "ktune", "results.jsonl")
    check(r.returncode == 0 and len(sweep.read_results(res)) == 3
          and os.path.exists(os.path.join(clone, "experiments", "results", "ktune", "report.md")),
          "scripts/study.sh runs the copy's study with its own build and tables from another folder: %s"
          % r.stderr.strip()[-200:])
    os.unlink(callf)

    # -- the runner's own failure mid-sweep ----------------------------------
    name = "o7"
    res = os.path.join(tmp, name, "results.jsonl")
    r = ktune(["--sim", fake] + out_of(name), env=dict(env, FAKE_BREAK_AFTER="1"))
    recs = sweep.read_results(res)
    check(r.returncode == 2 and "cannot start" in r.stderr and "nothing was recorded for that point" in r.stderr
          and len(recs) == 1 and all(x["status"] == "ok" for x in recs.values()),
          "the simulator breaking mid-sweep: one error, the finished point kept, no failure recorded: %s"
          % r.stderr.strip()[-240:])
    with open(os.path.join(tmp, name, "invocations.jsonl")) as f:
        inv = [json.loads(line) for line in f]
    check(len(inv) == 1 and inv[0].get("interrupted") and inv[0].get("ran") == 1,
          "the stopped invocation is logged with what it ran")
    os.chmod(fake, 0o755)
    n = len(calls(callf))
    r = ktune(["--sim", fake] + out_of(name), env=env)
    check(r.returncode == 0 and len(calls(callf)) == n + 2 and len(sweep.read_results(res)) == 3
          and "1 already in" in r.stderr,
          "the rerun after the fix runs the 2 points left")
    # an older runner's record of its own failure does not count as a result
    key = sweep.point_key({"k": 2, "lb": "off", "machine": "lens", "megapixels": 4, "payload": "modeled",
                           "procs": 8, "seed": 1})
    name = "o8"
    res = os.path.join(tmp, name, "results.jsonl")
    os.makedirs(os.path.join(tmp, name))
    with open(res, "w") as f:
        f.write(json.dumps({"key": key, "status": "failed", "point": {},
                            "reason": "runner error: FileNotFoundError(2, 'No such file or directory')"}) + "\n")
    n = len(calls(callf))
    r = ktune(["--sim", fake] + out_of(name), env=env)
    check(r.returncode == 0 and len(calls(callf)) == n + 3 and sweep.read_results(res)[key]["status"] == "ok",
          "an older runner's 'runner error' record is run again, not skipped")

    # -- recorded failures: the rerun says it skips them ---------------------
    name = "o9"
    r = ktune(["--sim", fake] + out_of(name), env=dict(env, FAKE_FAIL_K="8"))
    recs = sweep.read_results(os.path.join(tmp, name, "results.jsonl"))
    check(r.returncode == 0 and sum(x["status"] == "failed" for x in recs.values()) == 1,
          "a simulation's failure is recorded")
    n = len(calls(callf))
    r = ktune(["--sim", fake] + out_of(name), env=env)
    check(len(calls(callf)) == n and "1 of them recorded failures, skipped: --retry-failed reruns them" in r.stderr,
          "the rerun skips the recorded failure and says --retry-failed reruns it")
    r = ktune(["--sim", fake, "--retry-failed"] + out_of(name), env=env)
    recs = sweep.read_results(os.path.join(tmp, name, "results.jsonl"))
    check(len(calls(callf)) == n + 1 and all(x["status"] == "ok" for x in recs.values()),
          "--retry-failed reruns only the failed point")
    with open(os.path.join(tmp, name, "report.md")) as f:
        rep = f.read()
    check(tmp not in rep and "<outside the repo>/fake-sim" in rep,
          "the report shows paths outside the repository without the machine's folders")

    if failures:
        print("%d check(s) failed; files in %s" % (len(failures), tmp))
        return 1
    shutil.rmtree(tmp, ignore_errors=True)
    print("all study error checks passed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
