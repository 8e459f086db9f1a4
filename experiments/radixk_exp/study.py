"""Shared plumbing of the study commands: run a sweep with an invocation
log, and the report sections every study has (invocations, failures)."""

import argparse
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


def fail(msg, code=2):
    """One clear error on stderr, then exit (before any point ran)."""
    sys.stderr.write("error: %s\n" % msg)
    raise SystemExit(code)


def portable_argv(argv):
    """The command's arguments as the reports show them: an absolute path
    inside the repository becomes relative to it; one outside it keeps only
    its last part, after `<outside the repo>/`, so no report names a
    machine's folders."""
    out = []
    for a in argv:
        pre, val = "", a
        if a.startswith("--") and "=" in a:
            pre, val = a.split("=", 1)
            pre += "="
        if os.path.isabs(val):
            val = sweep.portable_path(val)
        out.append(pre + val)
    return out


def backend(args, name="radixk"):
    """The sweep backend the options ask for: None (local) or a SlurmBackend."""
    if getattr(args, "backend", "local") != "slurm":
        return None
    from . import slurm
    try:
        return slurm.SlurmBackend(partition=args.partition, time_limit=args.time_limit, mem=args.mem,
                                  points_per_task=args.points_per_task, wait=args.slurm_wait,
                                  poll=args.slurm_poll, sbatch_args=args.sbatch_arg or (), job_name=name)
    except sweep.SetupError as e:
        fail(str(e))


def preflight(args, out, runs, modules=("matplotlib",)):
    """Before any point runs: the output and runs folders can be written,
    the report's Python modules import, the simulator exists and starts (not
    needed with --report-only), Slurm's commands are there (--backend slurm).
    Sets args.sim to the simulator's absolute path. One clear error, exit 2."""
    report_only = getattr(args, "report_only", False)
    folders = [(out, "--out")] + ([] if report_only else [(runs, "--runs-dir")])
    try:
        sim = sweep.preflight(None if report_only else (args.sim or sweep.default_sim()), folders, modules)
        if not report_only and getattr(args, "backend", "local") == "slurm":
            from . import slurm
            slurm.check_tools()
    except sweep.SetupError as e:
        fail(str(e))
    if sim:
        args.sim = sim


def run(points, out, runs, args, weight=None, row=None, reuse=()):
    """Run the sweep (unless args.report_only), log the invocation to
    <out>/invocations.jsonl, return the successful (point, record) pairs.
    points: as radixk-sim runs them, i.e. already through with_engine (the
    caller's report counts its records by the same points).
    reuse: other studies' results files whose records of the same points
    are copied instead of simulated again (unless args.no_reuse).
    With --report-only, records Slurm tasks left in part files are merged
    first. A failure of the runner itself (not of a simulation) ends the
    command with one error (exit 2), after logging the invocation."""
    results = os.path.join(out, "results.jsonl")
    sweep.merge_parts(results)
    if not args.report_only:
        be = backend(args, name=os.path.basename(os.path.abspath(out)))
        reuse = (() if getattr(args, "no_reuse", False) else tuple(reuse)) + tuple(getattr(args, "reuse", None) or ())
        sw = sweep.Sweep(points, results, runs, jobs=args.jobs, sim=args.sim, timeout=args.timeout,
                         weight=weight, row=row, retry_failed=args.retry_failed,
                         reuse=reuse, backend=be)
        started = time.strftime("%Y-%m-%dT%H:%M:%S")
        t0 = time.time()
        error = None
        try:
            summ = sw.run()
        except KeyboardInterrupt:
            summ = dict(getattr(sw, "interrupted_summary", {}), interrupted=True)
            sys.stderr.write("writing the report from what finished\n")
        except sweep.RunnerError as e:
            summ = dict(getattr(sw, "interrupted_summary", {}), interrupted=True)
            error = e
        summ.update({"started": started, "wall_s": round(time.time() - t0, 1), "jobs": args.jobs,
                     "argv": portable_argv(args.argv)})
        if be is not None:  # the report's jobs column: where the simulations ran
            summ["jobs"] = "slurm " + (",".join(summ.get("slurm_jobs", [])) or "-")
        summ.pop("runner_error", None)
        sweep.append_record(os.path.join(out, "invocations.jsonl"), dict(summ, key=started))
        if error is not None:
            fail("%s\n(nothing was recorded for that point; fix the cause and rerun the same command)" % error)
        recs = sweep.records_for(points, results)
        if not recs and be is not None and not be.wait and summ.get("slurm_jobs"):
            sys.stderr.write("no results yet: the job runs on the cluster; rerun this command later to merge "
                             "its records and write the report\n")
            raise SystemExit(0)
        return recs
    return sweep.records_for(points, results)


# The options that choose a part of a study's grid (which rows, cells, placements), as opposed
# to those that choose the study (its variant, engine, payload, folders).
GRID_OPTIONS = ("--machines", "--procs", "--max-procs", "--sizes", "--k", "--seeds", "--zooms")


def _resolve(ap, token):
    """The parser's action for an option token (`--procs`, `--procs=8`, or an abbreviation
    argparse accepts), or None."""
    name = token.split("=", 1)[0]
    acts = ap._option_string_actions  # argparse's own table of option strings
    if name in acts:
        return acts[name]
    if getattr(ap, "allow_abbrev", True):
        hits = {acts[s] for s in acts if s.startswith(name) and s.startswith("--")}
        if len(hits) == 1:
            return hits.pop()
    return None


def _dests(ap, options):
    """The parser's destinations of the options it has among `options`."""
    return {ap._option_string_actions[o].dest for o in options if o in ap._option_string_actions}


def grid_options_given(ap, argv, options=GRID_OPTIONS):
    """The grid-choosing options among argv, as written (e.g. ['--procs'])."""
    dests = _dests(ap, options)
    given = []
    for tok in argv:
        if tok == "--":
            break
        if tok.startswith("--"):
            act = _resolve(ap, tok)
            if act is not None and act.dest in dests and act.option_strings[0] not in given:
                given.append(act.option_strings[0])
    return given


def whole_grid_argv(ap, argv, options=GRID_OPTIONS):
    """argv without its grid-choosing options (and their values), plus --report-only."""
    dests = _dests(ap, options)
    out, i = [], 0
    while i < len(argv):
        tok = argv[i]
        if tok == "--":
            out += argv[i:]
            break
        act = _resolve(ap, tok) if tok.startswith("--") else None
        if act is not None and act.dest in dests:
            i += 1 if ("=" in tok or act.nargs == 0) else 2
            continue
        out.append(tok)
        i += 1
    return out + ([] if "--report-only" in out else ["--report-only"])


def redraw_whole_grid(ap, args, main, points, options=GRID_OPTIONS, key=None):
    """After a sweep of part of a study's grid (a grid-choosing option, no --report-only), the
    folder's report is drawn over the whole grid, from every record results.jsonl has: a sweep
    of one row then adds that row to the report instead of leaving a report of that row alone
    in place of the study's. `--report-only` with the same options draws the part alone.
    Only when the whole grid holds every point that ran (`key`: how points are compared,
    default sweep.point_key): a sweep of points outside it (another machine, a p beyond the
    paper's rows) keeps the report of what it ran, as a whole-grid report would leave them out.
    main(argv, points_only=True) must return the points of argv's grid without running them.
    Returns main's exit code for the whole grid, or None when the caller reports what it ran."""
    if args.report_only:
        return None
    given = grid_options_given(ap, args.raw_argv, options)
    if not given:
        return None
    key = key or sweep.point_key
    whole_argv = whole_grid_argv(ap, args.raw_argv, options)
    whole = {key(p) for p in main(whole_argv, points_only=True)}
    outside = [p for p in points if key(p) not in whole]
    if outside:
        sys.stderr.write("%d of the points run are outside the study's whole grid: the report covers what this "
                         "command ran (--report-only without %s draws the whole grid)\n"
                         % (len(outside), ", ".join(given)))
        return None
    sys.stderr.write("the sweep ran part of the grid (%s): the report covers the whole grid; the same options "
                     "with --report-only draw that part alone\n" % ", ".join(given))
    return main(whole_argv)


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
            "Our notes on the paper (`../shared/paper/METHOD.md`) give this study's setup (%s) but not its "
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


def max_procs_arg(ap):
    ap.add_argument("--max-procs", type=int, metavar="P",
                    help="only the default rows with p <= P (e.g. 512: the paper's rows to 512 on every machine)")


def procs_of(ap, args, machines, default):
    """{machine: [p]}: --procs for every machine, else default(machine) sorted, cut at --max-procs."""
    cap = getattr(args, "max_procs", None)
    if args.procs:
        if cap is not None:
            ap.error("--procs and --max-procs together: --procs names the rows itself; drop one of them")
        return {m: parse_list(args.procs) for m in machines}
    procs = {m: sorted(default(m)) for m in machines}
    if cap is None:
        return procs
    cut = {m: [p for p in ps if p <= cap] for m, ps in procs.items()}
    empty = ["%s (smallest row %d)" % (m, procs[m][0]) for m in machines if not cut[m] and procs[m]]
    if empty:
        ap.error("--max-procs %d leaves no row for %s; give a larger P" % (cap, ", ".join(empty)))
    return cut


ENGINES = ("smpi", "model")


def engine_args(ap):
    ap.add_argument("--engine", choices=ENGINES, default="smpi",
                    help="radixk-sim engine: smpi (SimGrid SMPI, the ground truth; default) or model (the fast "
                         "model engine, validated against SMPI in experiments/results/validate-model); model "
                         "results go to <study>-model folders")


def engine_name(name, args):
    """The study's folder name for this engine: <name> for SMPI, <name>-model for the model."""
    return name + ("-model" if getattr(args, "engine", "smpi") == "model" else "")


def with_engine(points, args):
    """The points as radixk-sim runs them with this engine (SMPI points keep their old keys)."""
    if getattr(args, "engine", "smpi") != "model":
        return points
    return [dict(p, engine="model") for p in points]


def common_args(ap):
    engine_args(ap)
    ap.add_argument("--payload", default="modeled", choices=("modeled", "real"),
                    help="radixk-sim payload (default modeled: true-size messages, no pixels)")
    ap.add_argument("--jobs", type=int, default=2, help="concurrent simulations (default 2 = cores here)")
    ap.add_argument("--out", help="output folder (default experiments/results/<study>[-quick])")
    ap.add_argument("--runs-dir", help="folder for run folders (default experiments/runs/<study>[-quick])")
    ap.add_argument("--timeout", type=float, help="seconds per simulation before it is recorded as failed")
    ap.add_argument("--retry-failed", action="store_true", help="rerun simulations recorded as failed")
    ap.add_argument("--report-only", action="store_true", help="no simulations: report what results.jsonl has")
    ap.add_argument("--reuse", action="append", metavar="RESULTS", type=reuse_file,
                    help="another study's results.jsonl (repeatable): a point that is the same simulation as a "
                         "successful record there (every option equal; SMPI records match with or without "
                         "\"engine\": \"smpi\") is copied from it, marked reused_from, instead of simulated again")
    ap.add_argument("--sim", help="radixk-sim executable (default $RADIXK_SIM, else the repository's own "
                                  "build/sim/radixk-sim)")
    slurm_args(ap)


def reuse_file(path):
    """--reuse's argument: an existing results file (checked before anything runs)."""
    if os.path.isdir(path):
        path = os.path.join(path, "results.jsonl")
    if not os.path.isfile(path):
        raise argparse.ArgumentTypeError("%s: no such results file (give a study's results.jsonl or its folder)"
                                         % path)
    return path


def slurm_args(ap):
    g = ap.add_argument_group("running on a Slurm cluster (see experiments/README.md)")
    g.add_argument("--backend", choices=("local", "slurm"), default="local",
                   help="local (default): --jobs simulations at a time here; slurm: the pending simulations as "
                        "a Slurm job array (needs a filesystem shared with the compute nodes)")
    g.add_argument("--partition", help="slurm: sbatch --partition")
    g.add_argument("--time-limit", help="slurm: sbatch --time per task (e.g. 2:00:00)")
    g.add_argument("--mem", help="slurm: sbatch --mem per task (e.g. 4G)")
    g.add_argument("--points-per-task", type=int, default=1,
                   help="slurm: simulations one array task runs one after the other (default 1)")
    g.add_argument("--slurm-wait", action="store_true",
                   help="slurm: follow the job (squeue) until it ends, then write the report (default: submit "
                        "and return; rerun the command to merge, report and submit what is left)")
    g.add_argument("--slurm-poll", type=float, default=10.0, help="slurm: seconds between squeue calls (default 10)")
    g.add_argument("--sbatch-arg", action="append",
                   help="slurm: one more sbatch option, e.g. --sbatch-arg=--account=abc (repeatable)")


def write_report(out, lines, script, argv):
    """Ends a report with how to reproduce it and writes out/report.md."""
    lines.append("## Reproduce\n")
    lines.append("```\n/usr/bin/python3 experiments/%s %s\n```\n" % (script, " ".join(
        a for a in portable_argv(argv) if a != "--report-only")))
    lines.append("Rerunning continues where it stopped; `--report-only` redraws this page from `results.jsonl`.\n")
    with open(os.path.join(out, "report.md"), "w") as f:
        f.write("\n".join(lines))
