#!/usr/bin/python3
"""Study 4 (timeline.py) with a fake radixk-sim: the phase log next to the report is the one of
the record it is drawn from. A point that runs again (a lost record, a stale one) replaces the
phase log of its earlier run (it once kept the old one, so the pictures showed the old run).
Runs in a few seconds."""

import json
import os
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
EXP = os.path.dirname(HERE)

# Writes the run's result and a phase log whose one encode phase ends at $FAKE_END seconds.
FAKE = r'''#!/usr/bin/python3
import json, os, sys
a = sys.argv[1:]
opt = {a[i][2:]: (a[i + 1] if i + 1 < len(a) and not a[i + 1].startswith("--") else True)
       for i in range(len(a)) if a[i].startswith("--")}
if "help" in opt:
    print("--engine"); sys.exit(0)
end = float(os.environ["FAKE_END"])
with open(os.path.join(opt["run-dir"], "phases.csv"), "w") as f:
    f.write("repetition,rank,phase,round,start_s,end_s\n")
    for r in range(int(opt["procs"])):
        f.write("0,%d,encode,-1,0,%r\n" % (r, end))
with open(opt["json"], "w") as f:
    f.write(json.dumps({"ok": True, "total_s": end, "ks": [8, 8], "balanced": opt.get("lb") == "on",
                        "overlap_O": 0.3, "compression_ratio": 4.0, "L": None,
                        "measured_imbalance": 1.5, "bytes_sent": 1000}) + "\n")
'''


def main():
    tmp = tempfile.mkdtemp(prefix="radixk-timeline-test-")
    fake = os.path.join(tmp, "fake-sim")
    with open(fake, "w") as f:
        f.write(FAKE)
    os.chmod(fake, 0o755)
    out, runs = os.path.join(tmp, "out"), os.path.join(tmp, "runs")
    cmd = [sys.executable, os.path.join(EXP, "timeline.py"), "--quick", "--procs", "4", "--jobs", "1",
           "--sim", fake, "--out", out, "--runs-dir", runs]
    failures = []

    def check(cond, what):
        print(("ok:   " if cond else "FAIL: ") + what)
        if not cond:
            failures.append(what)

    def logged_end():
        with open(os.path.join(out, "intrepid-p4-k8-4mp-lboff.phases.csv")) as f:
            return float(f.read().splitlines()[1].split(",")[-1])

    r = subprocess.run(cmd, env=dict(os.environ, FAKE_END="0.001"), capture_output=True, text=True)
    check(r.returncode == 0, "timeline with a fake simulator exits 0" + ("" if r.returncode == 0 else ": " + r.stderr[-1500:]))
    if r.returncode != 0:
        return 1
    check(logged_end() == 0.001, "the phase log of the run is copied next to the report")
    # the lb-off record is lost: its point runs again, with another phase log
    results = os.path.join(out, "results.jsonl")
    with open(results) as f:
        keep = [l for l in f if '"lb":"off"' not in l]
    with open(results, "w") as f:
        f.writelines(keep)
    r = subprocess.run(cmd, env=dict(os.environ, FAKE_END="0.002"), capture_output=True, text=True)
    check(r.returncode == 0 and logged_end() == 0.002,
          "a point run again replaces its old phase log (got end %s)" % logged_end())
    with open(os.path.join(out, "report.md")) as f:
        rep = f.read()
    check("| total (ms) | 2.00 | 1.00 |" in rep and "| encode (RLE) | 8.000 | 2.000 |" in rep,
          "the report is drawn from the new run (lb off) and the kept one (lb on)")
    if failures:
        print("%d check(s) failed; files in %s" % (len(failures), tmp))
        return 1
    print("all timeline checks passed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
