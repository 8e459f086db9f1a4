#!/usr/bin/python3
"""Test of experiments/confirm.py (issue 13, item 6), without a simulator.

Hand-written results folders stand in for study 1's model and SMPI runs. The model's grid has
two cells at p = 4,096 (two placements each): intrepid 8 MP, whose best two k (128 and 64: 4.9%
apart) qualify, and jaguar 8 MP (19.7% apart), which does not. Checked: the plan
(--list) runs exactly the qualifying cell's two k at placement 1; with SMPI records for them
(placement 1: k = 64 faster, so the engines order the two k differently) the report gives each
error, "differs", SMPI's gap, and SMPI's choice (64) in Table 1's confirmed column; Table 1 has
every cell of the paper's tables; a point recorded as failed is counted in the plan and listed
with its exit code; --every-cell plans the cell that does not qualify too, after the one that
does; points run with a SimGrid option (--smpi-cfg) get a section of their own, compared with
the default where both ran, and mark Table 1's choice where only they complete a pair; a
malformed option, --engine model and a missing model folder are refused before anything runs.
"""
import json
import os
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
EXP = os.path.dirname(HERE)
SCRIPT = os.path.join(EXP, "confirm.py")
sys.path.insert(0, EXP)

from radixk_exp import paper, sweep  # noqa: E402


def rec(pt, total):
    return {"key": sweep.point_key(pt), "status": "ok", "point": pt, "wall_s": 1.0,
            "records": [{"ok": True, "total_s": total, "overlap_O": 0.1, "compression_ratio": 2.0, "ks": [pt["k"]]}]}


def write(folder, recs):
    os.makedirs(folder, exist_ok=True)
    with open(os.path.join(folder, "results.jsonl"), "w") as f:
        for r in recs:
            f.write(json.dumps(r) + "\n")


def point(m, k, seed, engine=None):
    pt = {"machine": m, "procs": 4096, "megapixels": 8, "k": k, "lb": "off", "seed": seed, "payload": "modeled"}
    if engine:
        pt["engine"] = engine
    return pt


def run(*args):
    return subprocess.run([sys.executable, SCRIPT] + list(args), capture_output=True, text=True)


def main():
    fails = []

    def check(cond, what):
        if not cond:
            fails.append(what)

    with tempfile.TemporaryDirectory() as tmp:
        model, smpi_study, out = (os.path.join(tmp, d) for d in ("model", "ktune", "confirm"))
        slow = {2: 30.0, 4: 25.0, 8: 20.0, 16: 16.0, 32: 13.0}  # every k of the sweep, so Table 1 has the cell
        times = {"intrepid": {**slow, 128: 10.0, 64: 10.5}, "jaguar": {**slow, 128: 10.0, 64: 12.0}}
        recs = []
        for m, byk in times.items():
            for k, t in byk.items():
                for s in (1, 2):
                    recs.append(rec(point(m, k, s, "model"), (t + 0.1 * s) * 1e-3))
        write(model, recs)
        write(smpi_study, [])
        common = ["--model", model, "--smpi-study", smpi_study, "--out", out, "--procs", "4096", "--sizes", "8"]
        p = run(*common, "--list")
        check(p.returncode == 0, "--list exits 0: " + p.stderr)
        lines = [l for l in p.stdout.splitlines() if "p=4096" in l]
        check(len(lines) == 2, "the plan has both cells: %r" % p.stdout)
        check(any(l.startswith("intrepid") and "128,64" in l and "+4.93%" in l and l.rstrip().endswith("run")
                  for l in lines), "intrepid 8 MP qualifies (4.9%%): %r" % lines)
        check(any(l.startswith("jaguar") and "+19.70%" in l and not l.rstrip().endswith("run") for l in lines),
              "jaguar 8 MP (19.7%%) does not: %r" % lines)
        check("2 SMPI simulations planned" in p.stdout, "two SMPI runs planned: %r" % p.stdout)
        p = run(*common, "--list", "--every-cell")
        lines = [l for l in p.stdout.splitlines() if "p=4096" in l]
        check(p.returncode == 0 and len(lines) == 2 and all(l.rstrip().endswith("run") for l in lines) and
              "4 SMPI simulations planned" in p.stdout, "--every-cell plans jaguar's cell too: %r" % p.stdout)
        p = run(*common, "--list", "--every-cell", "--max-cells", "1")
        check("2 SMPI simulations planned" in p.stdout and any(
            l.startswith("intrepid") and l.rstrip().endswith("run") for l in p.stdout.splitlines()),
              "--every-cell keeps the qualifying cell first: %r" % p.stdout)

        # SMPI at placement 1: k = 64 faster than 128 (the model says the opposite there); and a
        # failed point of jaguar's cell (SimGrid's segfault), which the plan must show.
        failed = {"key": sweep.point_key(point("jaguar", 128, 1)), "status": "failed", "returncode": 1,
                  "point": point("jaguar", 128, 1), "wall_s": 280.0, "records": [],
                  "log_tail": "Segmentation fault\nradixk-sim: smpirun exited with 139 (log: RUN_DIR/smpirun.log)\n"}
        write(out, [rec(point("intrepid", 128, 1), 10.5e-3), rec(point("intrepid", 64, 1), 10.0e-3), failed])
        p = run(*common, "--report-only")
        check(p.returncode == 0, "--report-only exits 0: " + p.stderr)
        rep = open(os.path.join(out, "report.md")).read()
        # model at placement 1: 128 -> 10.1 ms, 64 -> 10.6 ms
        check("| intrepid | 4096 | 8 | 1 | 128 | 10.5000 | 10.1000 | -3.81% | **differs** | +5.00% |" in rep,
              "k = 128 row with error, order and SMPI gap")
        check("| intrepid | 4096 | 8 | 1 | 64 | 10.0000 | 10.6000 | +6.00% |" in rep, "k = 64 row")
        check("2 SMPI simulations: |error| median 4.90%, worst 6.00%; the two k in the same order in 0 of 1 "
              "complete pairs" in rep, "median of the two errors (3.81%, 6.00%), worst, pair count")
        check("| jaguar | 4096 | 8 | 128, 64 | +19.70% | 2 | no | 0 of 2, 1 failed |" in rep,
              "the plan counts jaguar's failed point")
        check("jaguar p=4096 8 MP k=128 placement 1 (exit code 1; SimGrid segfaulted: its max-min solver" in rep,
              "the failed point is listed with its exit code and cause")
        check("| intrepid | 4096 | 8 | 128, 64 | +4.93% | 2 | yes | 2 of 2 |" in rep, "intrepid's runs counted")
        ptab = paper.load_tables()
        table = [l for l in rep.split("## Table 1 in full")[1].splitlines() if l.startswith("| ") and "|---" not in l]
        check(len(table) - 1 == sum(len(v) for v in ptab.values()), "Table 1 has every row of the paper's tables")
        row = next((l for l in table if l.startswith("| intrepid | 4096 |")), "")
        cells = [c.strip() for c in row.split("|")[3:-1]]
        check(len(cells) == 4 and cells[1].endswith("/ 64"), "8 MP cell: SMPI's choice 64 confirmed: %r" % row)
        check("128 (2)" in cells[1], "8 MP cell: the model's target 128 on 2 placements: %r" % row)

        # Points run with a SimGrid option (--smpi-cfg): jaguar's pair, whose k = 128 failed with the
        # default options; k = 64 also ran with them (12.0 ms both ways). Reported in a section of
        # their own, compared with the default where both ran, and Table 1's choice marked with †.
        cfg = "maxmin/precision:1e-3"
        with_cfg = [dict(point("jaguar", k, 1), cfg=cfg) for k in (128, 64)]
        with open(os.path.join(out, "results.jsonl"), "a") as f:
            for pt, t in zip(with_cfg, (9.0e-3, 12.0e-3)):
                f.write(json.dumps(rec(pt, t)) + "\n")
            f.write(json.dumps(rec(point("jaguar", 64, 1), 12.0e-3)) + "\n")
        p = run(*common, "--report-only")
        check(p.returncode == 0, "--report-only with option points exits 0: " + p.stderr)
        rep = open(os.path.join(out, "report.md")).read()
        check("## SMPI with `--cfg maxmin/precision:1e-3`" in rep, "a section for the option's points")
        check("| jaguar | 4096 | 8 | 1 | 64 | 12.0000 | 12.0000 | +0.00e+00 | 12.1000 | +0.83% |" in rep,
              "k = 64 with the option against the default: %r" % rep.split("## SMPI with")[-1][:600])
        check("| jaguar | 4096 | 8 | 1 | 128 | 9.0000 | failed |  | 10.1000 | +12.22% |" in rep,
              "k = 128 with the option, failed with the default")
        check("| jaguar | 4096 | 8 | 128, 64 | +19.70% | 2 | no | 1 of 2, 1 failed, 2 with `" + cfg + "` |" in rep,
              "the plan counts the option's runs apart")
        check("| 1 | 64 | 10.0000 | 10.6000 | +6.00% |" in rep and "2 SMPI simulations: |error|" not in rep and
              "3 SMPI simulations: |error|" in rep, "the default points' summary does not count the option's")
        row = next((l for l in rep.split("## Table 1 in full")[1].splitlines() if l.startswith("| jaguar | 4096 |")), "")
        check(row.split("|")[4].strip().endswith("/ 128†"), "jaguar's cell: SMPI's choice with the option: %r" % row)
        check("Cells with a complete row: model 2 of 144" in rep and "‡" not in rep,
              "both model cells complete, nothing marked")

        # A cell one of whose k ran at fewer placements (a failed run) is marked and not counted.
        model2 = os.path.join(tmp, "model-short")
        write(model2, [r for r in recs if not (r["point"]["machine"] == "jaguar" and r["point"]["k"] == 128
                                               and r["point"]["seed"] == 2)])
        p = run("--model", model2, *common[2:], "--report-only")
        rep = open(os.path.join(out, "report.md")).read()
        row = next((l for l in rep.split("## Table 1 in full")[1].splitlines() if l.startswith("| jaguar | 4096 |")), "")
        check(p.returncode == 0 and "128 (1)‡" in row.split("|")[4] and "Cells with a complete row: model 1 of 144" in rep
              and "‡: some k of the cell ran at fewer placements" in rep,
              "a cell with a k short of placements is marked and not counted: %r" % row)
        p = run(*common, "--smpi-cfg", "precision", "--list")
        check(p.returncode != 0 and "KEY:VALUE" in p.stderr, "--smpi-cfg without a colon refused: " + p.stderr)

        p = run(*common, "--engine", "model", "--list")
        check(p.returncode != 0 and "--engine model" in p.stderr, "--engine model refused: " + p.stderr)
        p = run("--model", os.path.join(tmp, "nothing"), "--out", out, "--list")
        check(p.returncode != 0 and "ktune.py --engine model" in p.stderr, "missing model folder: " + p.stderr)
    for f in fails:
        print("FAIL:", f)
    print("confirm: %s" % ("FAIL" if fails else "ok"))
    return 1 if fails else 0


if __name__ == "__main__":
    sys.exit(main())
