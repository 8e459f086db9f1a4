#!/usr/bin/python3
"""Study 4 of the paper: per-rank timelines, with and without balancing.

64 ranks, k = 8 (rounds 8 x 8), synthetic image, --lb off and --lb on, with
radixk-sim --trace. From each run's per-rank phase log (phases.csv) draws a
timeline in the manner of the paper's Jumpshot figure: one row per rank,
x = simulated time, colours for encode, composite, send, wait, redistribute,
other bookkeeping (validate, measure_L, gather_boxes, fold, gather) and idle
(no phase recorded).

Variants:
  --quick   intrepid model, 4 MP, real payload (about 20 s with 2 jobs)
  (full)    intrepid and lens models, 4 MP (real payload) and 32 MP (the
            load-balancing study's size; modeled payload, see --payload)

Outputs (default experiments/results/timeline[-quick]/):
  results.jsonl                      one record per run (resumable)
  <machine>-p64-k8-<MP>mp-lb<on|off>.png   one timeline per run
  <machine>-p64-k8-<MP>mp-compare.png      off and on on one time axis
  <machine>-p64-k8-<MP>mp-lb<on|off>.phases.csv  the phase log used
  report.md
SimGrid's Paje trace (trace.paje) stays in the run folder under
experiments/runs/ (not committed) for users of trace viewers (e.g. ViTE).
"""

import argparse
import os
import shutil
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

from radixk_exp import phases as ph  # noqa: E402
from radixk_exp import study, sweep  # noqa: E402

# Phase -> (legend label, colour). Colour-blind-friendly-ish, distinct.
STYLE = [
    ("encode", "encode (RLE)", "#8c564b"),
    ("composite", "composite", "#2ca02c"),
    ("send", "send (post)", "#1f77b4"),
    ("wait", "wait (messages)", "#d62728"),
    ("redistribute", "redistribute", "#ff7f0e"),
    ("other", "other (validate, L, boxes, fold, gather)", "#9467bd"),
]
OTHER = {"validate", "measure_L", "gather_boxes", "fold", "gather"}
IDLE = "#f0f0f0"


def stem(pt):
    mp = pt["megapixels"]
    return "%s-p%d-k%s-%gmp-lb%s" % (pt["machine"], pt["procs"], pt["k"], mp, pt["lb"])


def group_of(phase):
    return "other" if phase in OTHER else phase


def draw(ax, phases, t_end, ms=True):
    scale = 1e3 if ms else 1.0
    ranks = sorted(phases)
    for r in ranks:
        ax.broken_barh([(0, t_end * scale)], (r - 0.45, 0.9), facecolors=IDLE, linewidth=0)
        by = {}
        for name, _, s, e in phases[r]:
            by.setdefault(group_of(name), []).append((s * scale, max(e - s, 0.0) * scale))
        for g, _, col in STYLE:
            if g in by:
                ax.broken_barh(by[g], (r - 0.45, 0.9), facecolors=col, linewidth=0)
    starts = [s for r in ranks for name, _, s, _ in phases[r] if name == "validate"]
    if starts:  # radixk's total_s is timed from here (after encoding)
        ax.axvline(min(starts) * scale, color="black", linestyle="--", linewidth=0.8)
    ax.set_ylim(len(ranks) - 0.5, -0.5)
    ax.set_xlim(0, t_end * scale)
    ax.set_ylabel("rank")
    ax.set_xlabel("simulated time (ms)" if ms else "simulated time (s)")
    step = 8 if len(ranks) > 16 else 1
    ax.set_yticks(list(range(0, len(ranks), step)))


def legend_handles():
    from matplotlib.patches import Patch
    h = [Patch(facecolor=c, label=l) for _, l, c in STYLE]
    h.append(Patch(facecolor=IDLE, edgecolor="#bbbbbb", label="idle (no phase)"))
    from matplotlib.lines import Line2D
    h.append(Line2D([0], [0], color="black", linestyle="--", linewidth=0.8, label="total_s starts (after encoding)"))
    return h


def title_of(pt, r):
    ks = "x".join(str(k) for k in r["ks"])
    lb = "on" if r["balanced"] else "off"
    return ("%s model, p = %d, k = %s, %g MP synthetic (seed %s), payload %s, balancing %s\n"
            "total %.2f ms, O = %.3f, compression %.1f%s" % (
                pt["machine"], pt["procs"], ks, pt["megapixels"], pt["seed"], pt["payload"], lb,
                r["total_s"] * 1e3, r["overlap_O"], r["compression_ratio"],
                ", L = %.2f" % r["L"] if r.get("L") is not None else ""))


def plot_one(path, pt, r, phases):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    _, t_end = ph.span(phases)
    fig, ax = plt.subplots(figsize=(12, 7.5), constrained_layout=True)
    draw(ax, phases, t_end)
    ax.set_title(title_of(pt, r), fontsize=10)
    ax.legend(handles=legend_handles(), loc="upper center", bbox_to_anchor=(0.5, -0.08), ncol=4, fontsize=8,
              frameon=False)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_compare(path, items):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    t_end = max(ph.span(p)[1] for _, _, p in items)
    n = len(items)
    fig = plt.figure(figsize=(7.5 * n, 8), constrained_layout=True)
    gs = fig.add_gridspec(2, n, height_ratios=[30, 1])
    first = None
    for i, (pt, r, p) in enumerate(items):
        ax = fig.add_subplot(gs[0, i], sharey=first)
        first = first or ax
        draw(ax, p, t_end)
        ax.set_title(title_of(pt, r), fontsize=9)
    lax = fig.add_subplot(gs[1, :])
    lax.axis("off")
    lax.legend(handles=legend_handles(), loc="center", ncol=8, fontsize=8, frameon=False)
    fig.suptitle("Same frame without and with load balancing (common time axis)", fontsize=11)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def phase_table(phases):
    """Rows (group, sum over ranks s, max per rank s, share of p * span),
    span = first phase start to last phase end (encoding included)."""
    per_rank = {}
    for rank, ivs in phases.items():
        d = per_rank.setdefault(rank, {})
        for name, _, s, e in ivs:
            g = group_of(name)
            d[g] = d.get(g, 0.0) + (e - s)
    n = len(phases)
    t_start, t_end = ph.span(phases)
    total_s = t_end - t_start
    rows = []
    for g, label, _ in STYLE:
        vals = [per_rank[r].get(g, 0.0) for r in per_rank]
        rows.append((label, sum(vals), max(vals), sum(vals) / (n * total_s)))
    busy = [sum(per_rank[r].values()) for r in per_rank]
    idle = [total_s - b for b in busy]
    rows.append(("idle (no phase)", sum(idle), max(idle), sum(idle) / (n * total_s)))
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="intrepid, 4 MP only")
    ap.add_argument("--machines", help="comma list (default intrepid; full: intrepid,lens)")
    ap.add_argument("--megapixels", help="comma list of image sizes (default 4; full: 4,32)")
    ap.add_argument("--procs", type=int, default=64, help="ranks (default 64, as the paper)")
    ap.add_argument("--k", default="8", help="target k or k list (default 8 -> 8x8)")
    ap.add_argument("--seed", type=int, default=1, help="box placement seed (default 1)")
    ap.add_argument("--zoom", type=float, default=1.0, help="zoom (default 1)")
    ap.add_argument("--payload", default="auto", choices=("auto", "real", "modeled"),
                    help="auto (default): real up to 8 MP, modeled above (64 ranks x 32 MP of real "
                         "pixels need about 20 GB: two at once ran out of memory on this 23 GB machine)")
    ap.add_argument("--jobs", type=int, default=2, help="concurrent simulations (default 2)")
    study.engine_args(ap)
    ap.add_argument("--out", help="output folder (default experiments/results/timeline[-quick])")
    ap.add_argument("--runs-dir", help="run folders (default experiments/runs/timeline[-quick])")
    ap.add_argument("--sim", help="radixk-sim executable (default $RADIXK_SIM, else the repository's own "
                                  "build/sim/radixk-sim)")
    args = ap.parse_args(argv)
    shown_argv = study.portable_argv(sys.argv[1:] if argv is None else argv)

    name = "timeline-quick" if args.quick else "timeline"
    name = study.engine_name(name, args)
    if args.engine == "model":
        study.fail("timeline: the timelines are drawn from SimGrid's Paje trace (radixk-sim --trace), which only "
                   "the SMPI engine writes; run this study with --engine smpi (the default)")
    out = args.out or os.path.join(HERE, "results", name)
    runs = args.runs_dir or os.path.join(HERE, "runs", name)
    study.preflight(args, out, runs)
    machines = args.machines.split(",") if args.machines else (["intrepid"] if args.quick else ["intrepid", "lens"])
    sizes = [float(x) for x in args.megapixels.split(",")] if args.megapixels else ([4] if args.quick else [4, 32])
    sizes = [int(s) if float(s).is_integer() else s for s in sizes]

    pts = []
    for m in machines:
        for mp in sizes:
            for lb in ("off", "on"):
                pts.append({"machine": m, "procs": args.procs, "megapixels": mp, "k": args.k, "lb": lb,
                            "seed": args.seed, "zoom": args.zoom if args.zoom != 1.0 else None,
                            "payload": args.payload if args.payload != "auto" else ("real" if mp <= 8 else "modeled"),
                            "trace": True})
    pts = study.with_engine(pts, args)
    results = os.path.join(out, "results.jsonl")

    # A record whose phase log is gone (run folder deleted, copy missing)
    # must be rerun: drop it from the results file (temp file + rename).
    done = sweep.read_results(results)
    stale = [sweep.point_key(p) for p in pts if sweep.point_key(p) in done
             and not os.path.exists(os.path.join(out, stem(p) + ".phases.csv"))]
    if stale:
        keep = {k: r for k, r in done.items() if k not in stale}
        tmp = results + ".tmp"
        with open(tmp, "w") as f:
            for r in keep.values():
                f.write(sweep.json.dumps(r, sort_keys=True, separators=(",", ":")) + "\n")
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, results)

    t0 = time.time()
    started = time.strftime("%Y-%m-%dT%H:%M:%S")
    try:
        summ = sweep.Sweep(pts, results, runs, jobs=args.jobs, sim=args.sim, keep_runs=True).run()
    except sweep.RunnerError as e:
        study.fail("%s\n(nothing was recorded for that point; fix the cause and rerun the same command)" % e)
    summ.update({"started": started, "wall_s": round(time.time() - t0, 1), "jobs": args.jobs, "key": started})
    if summ.get("ran"):
        sweep.append_record(os.path.join(out, "invocations.jsonl"), summ)
    inv = list(sweep.read_results(os.path.join(out, "invocations.jsonl")).values())

    got = {}
    for pt, rec in sweep.records_for(pts, results):
        dst = os.path.join(out, stem(pt) + ".phases.csv")
        src = os.path.join(sweep.run_dir_of(rec, results) or "", "phases.csv")
        if os.path.exists(src):  # the record's own run (a point run again replaces the old log)
            shutil.copyfile(src, dst)
        if not os.path.exists(dst):
            sys.stderr.write("no phase log for %s\n" % stem(pt))
            continue
        r = rec["records"][0]
        phases = ph.read_phases(dst)
        plot_one(os.path.join(out, stem(pt) + ".png"), pt, r, phases)
        got[sweep.point_key(pt)] = (pt, rec, r, phases)

    L = ["# Timelines (study 4): %s variant\n" % ("quick" if args.quick else "full"),
         "Generated by `experiments/timeline.py %s` on %s. Sweep wall time on this machine (%d job(s)): "
         "%s over %d invocation(s) that ran simulations (`invocations.jsonl`).\n" % (
             " ".join(shown_argv), time.strftime("%Y-%m-%d %H:%M"), args.jobs,
             sweep._fmt_time(sum(i.get("wall_s", 0) for i in inv)), len(inv)),
         "Setup: p = %d, k = %s, synthetic checkerboard images (nonempty area i/p^(2/3) per rank, zoom %g, "
         "seed %d), payload %s (auto = real up to 8 MP, modeled above), radixk-sim `--trace`; the same run with `--lb off` and `--lb on` "
         "(forced, whatever L says). Each row of a picture is a rank; x is simulated time from the "
         "start of the frame. The tables below count each phase over the whole span (first phase start to last phase end, encoding included). Idle is time in no recorded phase (inside MPI collectives between phases, "
         "or finished). The dashed line marks where radixk's `total_s` starts (after encoding the input, which the timeline shows but the total leaves out). Waits are recorded per message, so short waits between composites look like thin "
         "red slivers.\n" % (args.procs, args.k, args.zoom, args.seed, args.payload)]
    for m in machines:
        for mp in sizes:
            pair = [got[sweep.point_key(p)] for p in pts
                    if p["machine"] == m and p["megapixels"] == mp and sweep.point_key(p) in got]
            if not pair:
                continue
            base = "%s-p%d-k%s-%gmp" % (m, args.procs, args.k, mp)
            if len(pair) == 2:
                plot_compare(os.path.join(out, base + "-compare.png"), [(a[0], a[2], a[3]) for a in pair])
            L.append("## %s, %g MP\n" % (m, mp))
            if len(pair) == 2:
                L.append("![%s off vs on](%s-compare.png)\n" % (base, base))
            L.append("| | balancing off | balancing on |")
            L.append("|---|---|---|")
            rs = {a[0]["lb"]: a for a in pair}

            def cell(lb, f):
                return f(rs[lb]) if lb in rs else "—"
            L.append("| total (ms) | %s | %s |" % tuple(cell(lb, lambda a: "%.2f" % (a[2]["total_s"] * 1e3))
                                                     for lb in ("off", "on")))
            L.append("| O | %s | %s |" % tuple(cell(lb, lambda a: "%.3f" % a[2]["overlap_O"]) for lb in ("off", "on")))
            L.append("| compression | %s | %s |" % tuple(cell(lb, lambda a: "%.2f" % a[2]["compression_ratio"])
                                                      for lb in ("off", "on")))
            L.append("| L | %s | %s |" % tuple(cell(lb, lambda a: "%.3f" % a[2]["L"] if a[2].get("L") is not None
                                                    else "not measured") for lb in ("off", "on")))
            L.append("| measured imbalance (max/mean compute) | %s | %s |" % tuple(
                cell(lb, lambda a: "%.2f" % a[2]["measured_imbalance"]) for lb in ("off", "on")))
            L.append("| redistribution max (ms) | %s | %s |" % tuple(
                cell(lb, lambda a: "%.3f" % (a[2].get("redistribute_max_s", 0.0) * 1e3)) for lb in ("off", "on")))
            L.append("| bytes sent | %s | %s |" % tuple(cell(lb, lambda a: "%d" % a[2]["bytes_sent"])
                                                     for lb in ("off", "on")))
            L.append("| simulation wall time (s) | %s | %s |" % tuple(cell(lb, lambda a: "%.0f" % a[1]["wall_s"])
                                                                   for lb in ("off", "on")))
            L.append("")
            for a in pair:
                pt, rec, r, phases = a
                L.append("**balancing %s** — [%s.png](%s.png); phase log `%s.phases.csv`; Paje trace `%s`\n"
                         % (pt["lb"], stem(pt), stem(pt), stem(pt),
                            os.path.relpath(os.path.join(sweep.run_dir_of(rec, results) or "?", "trace.paje"),
                                            HERE)))
                L.append("| phase | sum over ranks (ms) | max on one rank (ms) | share of p x span |")
                L.append("|---|---|---|---|")
                for label, s, mx, share in phase_table(phases):
                    L.append("| %s | %.3f | %.3f | %.1f%% |" % (label, s * 1e3, mx * 1e3, 100 * share))
                L.append("")
    with open(os.path.join(out, "report.md"), "w") as f:
        f.write("\n".join(L))
    sys.stderr.write("report: %s\n" % os.path.join(out, "report.md"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
