"""Shared plumbing of the study commands: run a sweep with an invocation
log, and the report sections every study has (invocations, failures)."""

import json
import os
import sys
import time

from . import sweep


def parse_list(s, conv=int):
    return [conv(x) for x in s.split(",") if x.strip()]


def num(x):
    """4.0 -> 4, 0.5 -> 0.5 (for keys and labels)."""
    x = float(x)
    return int(x) if x.is_integer() else x


# Plots: one panel per machine, one marker and colour per zoom level.
MARKS = ("o", "s", "^", "D")
COLOURS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd")


def pyplot():
    """matplotlib.pyplot on the Agg backend (no display)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def present(rows, machines):
    """The machines that have rows (in the given order) and the zoom levels, sorted."""
    return [m for m in machines if any(r["machine"] == m for r in rows)], sorted({r["zoom"] for r in rows})


def machine_figure(plt, ms):
    """A row of panels, one per machine in ms: (fig, axes)."""
    fig, axes = plt.subplots(1, len(ms), figsize=(4.2 * len(ms), 3.8), squeeze=False, constrained_layout=True)
    return fig, list(axes[0])


def run(points, out, runs, args, weight=None, row=None, reuse=()):
    """Run the sweep (unless args.report_only), log the invocation to
    <out>/invocations.jsonl, return the successful (point, record) pairs.
    reuse: other studies' results files whose records of the same points
    are copied instead of simulated again (unless args.no_reuse)."""
    results = os.path.join(out, "results.jsonl")
    if not args.report_only:
        sw = sweep.Sweep(points, results, runs, jobs=args.jobs, sim=args.sim, timeout=args.timeout,
                         weight=weight, row=row, retry_failed=args.retry_failed,
                         reuse=() if getattr(args, "no_reuse", False) else reuse)
        started = time.strftime("%Y-%m-%dT%H:%M:%S")
        t0 = time.time()
        try:
            summ = sw.run()
        except KeyboardInterrupt:
            summ = dict(getattr(sw, "interrupted_summary", {}), interrupted=True)
            sys.stderr.write("writing the report from what finished\n")
        summ.update({"started": started, "wall_s": round(time.time() - t0, 1), "jobs": args.jobs,
                     "argv": args.argv})
        sweep.append_record(os.path.join(out, "invocations.jsonl"), dict(summ, key=started))
    return sweep.records_for(points, results)


def invocations_md(out):
    inv = []
    ip = os.path.join(out, "invocations.jsonl")
    if os.path.exists(ip):
        with open(ip) as f:
            for line in f:
                try:
                    inv.append(json.loads(line))
                except ValueError:
                    pass
    if not inv:
        return []
    L = ["Sweep invocations (from `invocations.jsonl`; wall time on this machine; `copied`: records of the "
         "same simulations taken from another study's results instead of simulating again):\n",
         "| started | wall | ran | failed | skipped (done before) | jobs | options |",
         "|---|---|---|---|---|---|---|"]
    for i in inv:
        L.append("| %s | %s | %s | %s | %s | %s | `%s` |" % (
            i.get("started"), sweep._fmt_time(i.get("wall_s")) + (" (stopped)" if i.get("interrupted") else ""),
            i.get("ran", "?"), i.get("failed", "?"),
            "%s (%d copied)" % (i.get("skipped", "?"), i["reused"]) if i.get("reused") else i.get("skipped", "?"),
            i.get("jobs", "?"), " ".join(i.get("argv", []))))
    L.append("| **total** | **%s** | | | | | |\n" % sweep._fmt_time(sum(i.get("wall_s", 0) for i in inv)))
    return L


def _dur(s):
    return "%.1fs" % s if s < 10 else sweep._fmt_time(s)


def coverage_md(out, points):
    """How much of the requested grid is in results.jsonl, per machine and p:
    simulations done / requested, failed, and the summed wall time of the
    simulations that ran (what the row cost on this machine). A report drawn
    over the full grid (--report-only with no subset options) so says which
    rows are complete, which are partial and which have not started."""
    recs = sweep.read_results(os.path.join(out, "results.jsonl"))
    rows = {}
    order = []
    for p in points:
        key = (p["machine"], p["procs"])
        if key not in rows:
            rows[key] = {"n": 0, "ok": 0, "failed": 0, "wall": 0.0, "max": 0.0}
            order.append(key)
        d = rows[key]
        d["n"] += 1
        r = recs.get(sweep.point_key(p))
        if r is None:
            continue
        if r.get("status") == "ok":
            d["ok"] += 1
            d["wall"] += r.get("wall_s", 0.0)
            d["max"] = max(d["max"], r.get("wall_s", 0.0))
        else:
            d["failed"] += 1
    n_all = sum(d["n"] for d in rows.values())
    ok_all = sum(d["ok"] for d in rows.values())
    L = ["## Coverage of the requested grid\n",
         "%d of %d simulations done (%.0f%%). Per row: simulations done / requested, failed, and the sum and "
         "maximum of the wall times of those done (on this machine, with other simulations running beside "
         "them); rows not started are listed after the table.\n" % (ok_all, n_all, 100.0 * ok_all / max(n_all, 1)),
         "| machine | p | done | failed | simulation time (sum) | slowest |", "|---|---|---|---|---|---|"]
    missing = {}
    for key in order:
        d = rows[key]
        if d["ok"] == 0 and d["failed"] == 0:
            missing.setdefault(key[0], []).append(key[1])
            continue
        L.append("| %s | %d | %d/%d%s | %s | %s | %s |" % (
            key[0], key[1], d["ok"], d["n"], " (complete)" if d["ok"] == d["n"] else "", d["failed"] or "",
            _dur(d["wall"]), _dur(d["max"])))
    L.append("")
    for m, ps in missing.items():
        L.append("- %s: not started at p = %s" % (m, ", ".join(str(p) for p in ps)))
    if missing:
        L.append("")
    return L


def unpublished_md(setup, measured, study_no, tail=""):
    """The "Next to the paper" section of a study whose measured numbers our
    notes on the paper do not give (so nothing is compared or tuned)."""
    return ["## Next to the paper\n",
            "Our notes on the paper (`/work/shared/paper/METHOD.md`) give this study's setup (%s) but not its "
            "measured %s, so no number here is compared with a published one and nothing was tuned to agree. "
            "See `experiments/README.md` (study %d)%s.\n" % (setup, measured, study_no, tail)]


def failures_md(out, points):
    keys = {sweep.point_key(p) for p in points}
    fails = [r for k, r in sweep.read_results(os.path.join(out, "results.jsonl")).items()
             if k in keys and r.get("status") != "ok"]
    L = ["## Failures\n"]
    if not fails:
        L.append("None.\n")
    else:
        for r in fails:
            L.append("- `%s`: %s" % (sweep.canonical(r["point"]), r.get("reason", "")))
        L.append("")
    return L


def common_args(ap):
    ap.add_argument("--payload", default="modeled", choices=("modeled", "real"),
                    help="radixk-sim payload (default modeled: true-size messages, no pixels)")
    ap.add_argument("--jobs", type=int, default=2, help="concurrent simulations (default 2 = cores here)")
    ap.add_argument("--out", help="output folder (default experiments/results/<study>[-quick])")
    ap.add_argument("--runs-dir", help="folder for run folders (default experiments/runs/<study>[-quick])")
    ap.add_argument("--timeout", type=float, help="seconds per simulation before it is recorded as failed")
    ap.add_argument("--retry-failed", action="store_true", help="rerun simulations recorded as failed")
    ap.add_argument("--report-only", action="store_true", help="no simulations: report what results.jsonl has")
    ap.add_argument("--sim", help="radixk-sim executable (default $RADIXK_SIM or /work/build/sim/radixk-sim)")


def write_report(out, lines, script, argv):
    """Ends a report with how to reproduce it and writes out/report.md."""
    lines.append("## Reproduce\n")
    lines.append("```\n/usr/bin/python3 experiments/%s %s\n```\n" % (script, " ".join(
        a for a in argv if a != "--report-only")))
    lines.append("Rerunning continues where it stopped; `--report-only` redraws this page from `results.jsonl`.\n")
    with open(os.path.join(out, "report.md"), "w") as f:
        f.write("\n".join(lines))
