#!/usr/bin/python3
"""A sweep of part of a study's grid and the folder's report (study.redraw_whole_grid).

Checks, through ktune.py with a fake radixk-sim (test_study_errors.FAKE), a second of work:
- a sweep of one row (--machines/--procs/... options) leaves the report of the whole grid:
  both rows swept so far are in it, and the rows not run are listed as not started; its
  Reproduce line has no grid option;
- the same options with --report-only draw that part alone;
- a sweep of points outside the whole grid (a p that is not one of the paper's rows) keeps
  the report of what it ran, and says so;
- the argument handling: `--opt value`, `--opt=value`, abbreviations argparse accepts, flags
  (no value), other options kept in order, --report-only added once.
"""

import argparse
import os
import shutil
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
EXP = os.path.dirname(HERE)
sys.path.insert(0, EXP)
sys.path.insert(0, HERE)

from radixk_exp import study  # noqa: E402
from test_study_errors import FAKE  # noqa: E402

failures = []


def check(cond, what, detail=""):
    print(("ok:   " if cond else "FAIL: ") + what + ("" if cond or not detail else "\n" + detail[:2000]), flush=True)
    if not cond:
        failures.append(what)


def argv_checks():
    ap = argparse.ArgumentParser()
    ap.add_argument("--machines")
    ap.add_argument("--procs")
    ap.add_argument("--every-cell", action="store_true")
    ap.add_argument("--out")
    ap.add_argument("--jobs", type=int)
    ap.add_argument("--report-only", action="store_true")
    opts = ("--machines", "--procs", "--every-cell")
    argv = ["--machines", "lens", "--procs=8,16", "--out", "O", "--every-cell", "--jobs", "2"]
    check(study.grid_options_given(ap, argv, opts) == ["--machines", "--procs", "--every-cell"],
          "the grid options given are found (value apart, value after =, flag)")
    check(study.whole_grid_argv(ap, argv, opts) == ["--out", "O", "--jobs", "2", "--report-only"],
          "whole_grid_argv drops them with their values and keeps the rest in order",
          repr(study.whole_grid_argv(ap, argv, opts)))
    check(study.whole_grid_argv(ap, ["--mach", "lens", "--out", "procs"], opts) == ["--out", "procs", "--report-only"],
          "an abbreviation argparse accepts counts; a value that looks like an option name does not")
    check(study.whole_grid_argv(ap, ["--out", "O", "--report-only"], opts) == ["--out", "O", "--report-only"],
          "--report-only is not added twice")
    check(study.grid_options_given(ap, ["--out", "O", "--jobs", "1"], opts) == [],
          "no grid option: nothing given")


def study_checks(tmp):
    fake = os.path.join(tmp, "fake-sim")
    with open(fake, "w") as f:
        f.write(FAKE)
    os.chmod(fake, 0o755)
    env = dict(os.environ, FAKE_CALLS=os.path.join(tmp, "calls.jsonl"))
    out = os.path.join(tmp, "out")
    base = ["--machines", "lens", "--sizes", "4", "--k", "2,4,8", "--seeds", "1", "--jobs", "1", "--sim", fake,
            "--out", out, "--runs-dir", os.path.join(tmp, "runs")]

    def ktune(extra):
        return subprocess.run([sys.executable, os.path.join(EXP, "ktune.py")] + base + extra, env=env,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, timeout=120)

    def report():
        with open(os.path.join(out, "report.md")) as f:
            return f.read()

    r1 = ktune(["--procs", "8"])
    r2 = ktune(["--procs", "16"])
    rep = report()
    check(r1.returncode == 0 and r2.returncode == 0 and "the report covers the whole grid" in r2.stderr,
          "a sweep of one row says the report covers the whole grid", r2.stderr)
    check("| lens | 8 | 3/60 |" in rep and "| lens | 16 | 3/80 |" in rep,
          "the whole grid's report has both rows swept so far (3 of each row's points)", rep)
    check("- intrepid: not started at p = 8, 16," in rep and "- lens: not started at p = 32, 64, 128" in rep,
          "and lists the rows not run", rep)
    reproduce = rep.split("## Reproduce")[-1]
    check("--procs" not in reproduce and "--machines" not in reproduce and "ktune.py" in reproduce,
          "its Reproduce line is the whole grid's command", reproduce)

    r3 = ktune(["--procs", "16", "--report-only"])
    rep = report()
    check(r3.returncode == 0 and "| lens | 16 | 3/3 (complete) |" in rep and "| lens | 8 |" not in rep
          and "intrepid" not in rep.split("## Coverage")[1].split("##")[0],
          "--report-only with the part's options draws the part alone", rep)

    r4 = ktune(["--procs", "24"])
    rep = report()
    check(r4.returncode == 0 and "outside the study's whole grid" in r4.stderr and "| lens | 24 | 3/3 (complete) |" in rep,
          "a sweep outside the whole grid (p = 24) keeps the report of what it ran, and says so",
          r4.stderr + rep)


def main():
    tmp = tempfile.mkdtemp(prefix="radixk-subset-report-")
    argv_checks()
    study_checks(tmp)
    if failures:
        print("%d check(s) failed; files in %s" % (len(failures), tmp))
        return 1
    shutil.rmtree(tmp, ignore_errors=True)
    print("all subset report checks passed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
