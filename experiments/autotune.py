#!/usr/bin/python3
"""Study 2: automatic k tuning for a new machine.

The sweep of study 1 (ktune.py) as a tool: for one machine (a built-in name
or a machine JSON, see docs/machines.md) it finds the target k for every
process count p and image size, and writes a target-k table file in the
format radixk-run's --ktable reads, so that

    radixk-sim --machine my.json --ktable <out>/ktable-<name>.json --k auto ...

uses it. Every simulation: synthetic images, bounding boxes and RLE on, load
balancing off, modeled payload (as study 1), one random box placement per
--seed; the target k of a cell (p, image size) is the candidate with the
lowest mean total_s over the placements.

Pruning (all of it optional, all of it reported):
  1. rows in order of p, smallest first;
  2. k values whose factorisation into rounds at this p equals a smaller
     candidate's (radixk's rule, e.g. 16 and 32 at p = 48 both run 24x2 ...)
     are simulated once (--no-dedupe to run them all);
  3. window: a row only tries candidates within a factor --window (default
     4) of the previous row's target at the same size; when the best of a
     cell lies on the edge of its window and candidates beyond exist, the
     next one is added and tried (repeatedly), so a trend is followed out of
     the window (--window 0: every candidate, every row);
  4. sizes: within a row, sizes run smallest first, and a larger size tries
     only the candidates the next smaller size kept (step 5), widening past
     the smaller size's window as in step 3 when the best is on its edge
     (--no-size-prune: every size gets the row's window). In study 1 the
     size never changed the order of the k values (times scale linearly);
  5. placement 1 first: every candidate of a cell runs with placement 1;
     candidates slower than the cell's best by more than --margin (default
     0.25 = 25%, same placement, so a paired comparison) are dropped before
     placements 2..N run (--margin -1: no dropping).
--compare-full also runs the rest of the full grid (every k <= p, every
placement, as study 1) into the same results.jsonl and reports how many
simulations pruning saved and whether it changed any target.

Outputs (<out> = experiments/results/autotune-<machine>[-quick]/):
  <out>/ktable-<machine>.json  the table (also --table PATH), written atomically
  <out>/results.jsonl          one record per simulation (resumable)
  <out>/cells.csv              per cell: target, runner-up, margin, what ran
  <out>/autotune.png           target k per cell, simulations per row
  <out>/report.md

Variants:
  --quick   p in {8, 16, 32} (those the machine holds), 4/8/16/32 MP,
            2 placements (lens: 74 simulations, 25 s with --jobs 1 here)
  (full)    p = powers of two from 8 up to the machine's capacity, capped at
            --max-procs (default 128: above it single simulations take
            minutes to hours, see experiments/README.md), plus any --procs

A candidate whose simulation fails or times out (--timeout) is treated as
lost and listed under Failures in the report; a row with a cell that has no
result is left out of the table. For p between or beyond the rows, --k auto
takes the nearest row and column (radixk's lookup, in log p and log size).

A rerun with the same options skips every simulation already recorded and
makes the same decisions (they depend only on the recorded times), so it
continues an interrupted run; --report-only rewrites table and report from
results.jsonl.
"""

import argparse
import csv
import json
import math
import os
import re
import shlex
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
sys.path.insert(0, HERE)

from radixk_exp import paper, study, sweep  # noqa: E402

BUILTIN_DIR = os.path.join(REPO, "platforms", "machines")


# -- the machine ---------------------------------------------------------------
def resolve_machine(arg):
    """(argument to pass to radixk-sim, machine JSON dict, file path).

    A built-in name stays a name; a file path becomes relative to the
    repository when it lies inside it (the sweep runs from there, so keys do
    not depend on where autotune was started), else absolute."""
    if os.path.exists(arg) or arg.endswith(".json"):
        path = os.path.abspath(arg)
        if not os.path.exists(path):
            raise SystemExit("autotune: machine file %s does not exist" % arg)
        rel = os.path.relpath(path, REPO)
        sim_arg = rel if not rel.startswith("..") else path
    else:
        path = os.path.join(BUILTIN_DIR, arg + ".json")
        if not os.path.exists(path):
            names = sorted(f[:-5] for f in os.listdir(BUILTIN_DIR) if f.endswith(".json"))
            raise SystemExit("autotune: unknown machine %r (built-in: %s; or give a machine JSON path)"
                             % (arg, ", ".join(names)))
        sim_arg = arg
    with open(path, "r", encoding="utf-8") as f:
        doc = json.load(f)
    return sim_arg, doc, path


def _val(fig, default=None):
    if isinstance(fig, dict):
        return fig.get("value", default)
    return fig if fig is not None else default


def capacity(doc):
    """Largest p the machine description can hold (nodes, or the largest
    torus partition, times the default ranks per node)."""
    rpn = int(_val(doc.get("node", {}).get("ranks_per_node"), 1))
    nodes = int(_val(doc.get("nodes"), 1))
    topo = doc.get("network", {}).get("topology", {})
    parts = topo.get("partitions")
    if parts:
        nodes = min(nodes, max(int(pp["nodes"]) for pp in parts))
    return nodes * rpn


def default_procs(cap, quick, max_procs):
    if quick:
        return [p for p in (8, 16, 32) if p <= cap]
    out, p = [], 8
    while p <= min(cap, max_procs):
        out.append(p)
        p *= 2
    return out


# -- candidates ----------------------------------------------------------------
def candidates(p, kvals, dedupe):
    """(candidates to simulate, {k: k it duplicates}) for row p."""
    ks = [k for k in sorted(kvals) if k <= p]
    if not ks:  # p smaller than every k: direct-send is all there is
        ks = [max(2, p)] if p >= 2 else []
    if not dedupe:
        return ks, {}
    seen, keep, dup = {}, [], {}
    for k in ks:
        f = tuple(paper.factor_target_k(p, k))
        if f in seen:
            dup[k] = seen[f]
        else:
            seen[f] = k
            keep.append(k)
    return keep, dup


def initial_window(cands, prev, window):
    if prev is None or window is None or window <= 1:
        return list(cands)
    w = [k for k in cands if prev / window <= k <= prev * window]
    if not w:  # the previous target is far outside this row's range: nearest candidate
        w = [min(cands, key=lambda k: abs(math.log2(k) - math.log2(prev)))]
    return w


def point(machine, p, mp, k, seed, payload, engine="smpi"):
    """A simulation of the search, as radixk-sim runs it and as it is keyed in results.jsonl
    (with the model engine, "engine": "model"; SMPI points keep the keys they always had)."""
    pt = {"machine": machine, "procs": p, "megapixels": mp, "k": k, "lb": "off", "seed": seed,
          "payload": payload}
    return study.with_engine([pt], argparse.Namespace(engine=engine))[0]


def weight(pt):
    p, k, mp = pt["procs"], pt["k"], pt["megapixels"]
    return 1.0 + p * (k - 1) * (mp / 4.0) ** 0.5 / 64.0


# -- running ---------------------------------------------------------------------
class Runner:
    """Runs batches of points through radixk_exp.sweep into one results file
    and adds up what each batch ran (one invocation record in the end)."""

    def __init__(self, results, runs, args):
        self.results, self.runs, self.args = results, runs, args
        self.ran = self.failed = self.skipped = 0
        self.wall = 0.0
        self.requested = set()

    def run(self, pts):
        keys = [sweep.point_key(p) for p in pts]
        self.requested.update(keys)
        if self.args.report_only or not pts:
            return self.times(pts)
        sw = sweep.Sweep(pts, self.results, self.runs, jobs=self.args.jobs, sim=self.args.sim,
                         timeout=self.args.timeout, weight=weight, retry_failed=self.args.retry_failed,
                         backend=study.backend(self.args, "autotune"))
        s = sw.run()
        self.ran += s.get("ran", 0)
        self.failed += s.get("failed", 0)
        self.skipped += s.get("skipped", 0)
        self.wall += s.get("wall_s", 0.0)
        return self.times(pts)

    def times(self, pts):
        """{key: (total_s, ks, record)} of the points that succeeded."""
        done = sweep.read_results(self.results)
        out = {}
        for p in pts:
            r = done.get(sweep.point_key(p))
            if r is not None and r.get("status") == "ok":
                rec = r["records"][0]
                out[sweep.point_key(p)] = (rec["total_s"], rec.get("ks"), r)
        return out


def tune(machine, procs, sizes, kvals, seeds, args, runner, log):
    """The pruned search. Returns {(p, mp): cell dict} in row order.

    Per row (smallest p first) and size (smallest first), a cell runs stage 1
    (placement 1 of every candidate in its window, widening the window while
    the best lies on its edge), drops candidates slower than the best by more
    than the margin, then runs stage 2 (the other placements of the rest)."""
    margin = args.margin
    cells = {}
    prev = {}  # mp -> target of the previous row

    def key(p, mp, k, s):
        return sweep.point_key(point(machine, p, mp, k, s, args.payload, args.engine))

    for p in procs:
        cands, dup = candidates(p, kvals, not args.no_dedupe)
        if len(cands) == 1:
            for mp in sizes:
                cells[(p, mp)] = {"p": p, "mp": mp, "k": cands[0], "ks": paper.factor_target_k(p, cands[0]),
                                  "candidates": cands, "duplicates": dup, "tried": [], "survivors": cands,
                                  "window": cands, "t1": {}, "means": {}, "n": {}, "runner_up": None,
                                  "margin": None, "margin_basis": "single candidate, nothing simulated"}
                prev[mp] = cands[0]
            log("row p=%d: a single candidate k=%d, nothing to simulate" % (p, cands[0]))
            continue
        last = None  # the previous size's cell in this row
        for mp in sizes:
            if last is not None and args.size_prune and last["survivors"]:
                # the smaller size's survivors; its window's range bounds the widening
                window = list(last["survivors"])
                lo, hi = min(last["window"]), max(last["window"])
            else:
                window = initial_window(cands, prev.get(mp), args.window)
                lo, hi = min(window), max(window)
            tried, t1 = [], {}
            while True:
                todo = [k for k in window if k not in tried]
                if not todo:
                    break
                res = runner.run([point(machine, p, mp, k, seeds[0], args.payload, args.engine) for k in todo])
                for k in todo:
                    tried.append(k)
                    r = res.get(key(p, mp, k, seeds[0]))
                    if r is not None:
                        t1[k] = r[0]
                if not t1:
                    break
                best = min(t1, key=t1.get)
                i = cands.index(best)
                if best <= lo and i > 0 and cands[i - 1] not in window:
                    window.append(cands[i - 1])
                    lo = cands[i - 1]
                if best >= hi and i + 1 < len(cands) and cands[i + 1] not in window:
                    window.append(cands[i + 1])
                    hi = cands[i + 1]
            surv = []
            if t1:
                b = min(t1.values())
                surv = sorted(k for k, t in t1.items() if margin < 0 or t <= (1.0 + margin) * b)
            res = runner.run([point(machine, p, mp, k, s, args.payload, args.engine)
                              for k in surv for s in seeds[1:]])
            means, n = {}, {}
            for k in surv:
                ts = [res[kk][0] for kk in (key(p, mp, k, s) for s in seeds[1:]) if kk in res] + [t1[k]]
                if len(ts) == len(seeds):  # a candidate missing a placement (failed) is not compared
                    means[k] = sum(ts) / len(ts)
                    n[k] = len(ts)
            cell = {"p": p, "mp": mp, "candidates": cands, "duplicates": dup, "tried": sorted(tried),
                    "window": sorted(set(window) | {lo, hi}), "t1": t1, "survivors": surv, "means": means, "n": n}
            cells[(p, mp)] = cell
            last = cell
            if not means:
                cell.update({"k": None, "ks": None, "runner_up": None, "margin": None,
                             "margin_basis": "no candidate completed"})
                continue
            ranked = sorted(means, key=means.get)
            best = ranked[0]
            cell["k"] = best
            cell["ks"] = paper.factor_target_k(p, best)
            cell["mean_total_s"] = means[best]
            if len(ranked) > 1:
                cell["runner_up"] = ranked[1]
                cell["margin"] = means[ranked[1]] / means[best] - 1.0
                cell["margin_basis"] = "mean over %d placements" % len(seeds)
            else:
                others = {k: t for k, t in t1.items() if k != best}
                if others:
                    ru = min(others, key=others.get)
                    cell["runner_up"] = ru
                    cell["margin"] = others[ru] / t1[best] - 1.0
                    cell["margin_basis"] = "placement 1 only (the runner-up was pruned)"
                else:
                    cell["runner_up"], cell["margin"], cell["margin_basis"] = None, None, "no other candidate ran"
            prev[mp] = best
        log("row p=%d: targets %s" % (p, ", ".join("%gMP->%s" % (mp, cells[(p, mp)]["k"]) for mp in sizes)))
    return cells


def full_grid_points(machine, procs, sizes, kvals, seeds, payload, engine="smpi"):
    pts = []
    for p in procs:
        ks = [k for k in sorted(kvals) if k <= p] or [max(2, p)]
        for mp in sizes:
            for k in ks:
                for s in seeds:
                    pts.append(point(machine, p, mp, k, s, payload, engine))
    return pts


def full_grid_targets(machine, procs, sizes, kvals, seeds, payload, runner, engine="smpi"):
    """{(p, mp): (k, ks, mean, complete)} by study 1's rule on the full grid."""
    out = {}
    for p in procs:
        ks = [k for k in sorted(kvals) if k <= p] or [max(2, p)]
        for mp in sizes:
            pts = [point(machine, p, mp, k, s, payload, engine) for k in ks for s in seeds]
            res = runner.times(pts)
            means = {}
            for k in ks:
                keys = [sweep.point_key(point(machine, p, mp, k, s, payload, engine)) for s in seeds]
                ts = [res[kk][0] for kk in keys if kk in res]
                if ts:
                    means[k] = (sum(ts) / len(ts), len(ts))
            if not means:
                continue
            best = min(means, key=lambda k: means[k][0])
            out[(p, mp)] = {"k": best, "ks": paper.factor_target_k(p, best), "mean": means[best][0],
                            "means": {k: v[0] for k, v in means.items()},
                            "complete": all(k in means and means[k][1] == len(seeds) for k in ks)}
    return out


def sim_seconds(keys, results):
    done = sweep.read_results(results)
    return sum(done[k].get("wall_s", 0.0) for k in keys if k in done)


# -- outputs ----------------------------------------------------------------------
def write_json_atomic(path, doc):
    d = os.path.dirname(os.path.abspath(path))
    os.makedirs(d, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=".ktable-", suffix=".tmp", dir=d)
    try:
        text = json.dumps(doc, indent=1)
        # lists of numbers on one line (rows read as rows)
        text = re.sub(r"\[\s*(-?[\d.eE+-]+(?:,\s*-?[\d.eE+-]+)*)\s*\]",
                      lambda m: "[" + ", ".join(x.strip() for x in m.group(1).split(",")) + "]", text)
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text + "\n")
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def table_doc(name, mdoc, mpath, procs, sizes, cells, args, stats):
    rows, meta = {}, {}
    for p in procs:
        ks = [cells.get((p, mp), {}).get("k") for mp in sizes]
        if any(k is None for k in ks):
            continue  # a cell without a result: the row is left out (listed in the report)
        rows[str(p)] = ks
        meta[str(p)] = [{"k": cells[(p, mp)]["k"], "ks": cells[(p, mp)]["ks"],
                         "mean_total_s": cells[(p, mp)].get("mean_total_s"),
                         "runner_up": cells[(p, mp)]["runner_up"],
                         "margin": None if cells[(p, mp)]["margin"] is None else round(cells[(p, mp)]["margin"], 4),
                         "margin_basis": cells[(p, mp)]["margin_basis"],
                         "tried": cells[(p, mp)]["tried"], "survivors": cells[(p, mp)]["survivors"]}
                        for mp in sizes]
    L = _val(mdoc.get("lb_threshold_L"), 0.5)
    return {
        "source": "radixk experiments/autotune.py: simulated k sweep (SimGrid SMPI) of machine '%s' (%s)"
                  % (name, os.path.relpath(mpath, REPO) if not os.path.relpath(mpath, REPO).startswith("..") else mpath),
        "meaning": "Target k per process count p (rows) and image size in megapixels (columns): the k with the "
                   "lowest mean simulated total_s over %d random bounding-box placements of synthetic images, "
                   "bounding boxes and RLE on, load balancing off, payload %s; candidates pruned as recorded in "
                   "'autotune'. lb_threshold_L is the machine file's, not fitted." % (len(args.seeds_list), args.payload),
        "image_megapixels": list(sizes),
        "platforms": {name: {"machine": mdoc.get("description", name), "lb_threshold_L": L, "rows": rows}},
        "autotune": {
            "date": time.strftime("%Y-%m-%dT%H:%M:%S"),
            "command": "/usr/bin/python3 experiments/autotune.py " + " ".join(
                shlex.quote(a) for a in args.argv if a != "--report-only"),
            "machine_file": os.path.relpath(mpath, REPO) if not os.path.relpath(mpath, REPO).startswith("..") else mpath,
            "k_candidates": sorted(args.kvals), "placements": args.seeds_list,
            "pruning": {"margin": args.margin, "window": args.window, "dedupe": not args.no_dedupe,
                        "size_prune": args.size_prune},
            "simulations": stats,
            "cells": meta,
        },
    }


def write_cells_csv(path, procs, sizes, cells, full):
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["procs", "megapixels", "target_k", "ks", "mean_total_s", "runner_up", "margin", "margin_basis",
                    "candidates", "duplicates", "tried_placement1", "survivors", "full_grid_k", "same_as_full"])
        for p in procs:
            for mp in sizes:
                c = cells.get((p, mp))
                if c is None:
                    continue
                fk = full.get((p, mp)) if full else None
                w.writerow([p, mp, c["k"], "x".join(map(str, c["ks"] or [])),
                            "%.6g" % c["mean_total_s"] if c.get("mean_total_s") else "", c["runner_up"] or "",
                            "%.4f" % c["margin"] if c["margin"] is not None else "", c["margin_basis"],
                            " ".join(map(str, c["candidates"])),
                            " ".join("%d=%d" % kv for kv in sorted(c["duplicates"].items())),
                            " ".join(map(str, c["tried"])), " ".join(map(str, c["survivors"])),
                            fk["k"] if fk else "", (int(fk["ks"] == c["ks"]) if fk and c["ks"] else "")])


def plot(path, name, procs, sizes, cells, row_stats):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    kv = list(paper.K_VALUES)
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 1.6 + 0.45 * len(procs)), constrained_layout=True)
    grid = [[math.log2(cells[(p, mp)]["k"]) if cells.get((p, mp), {}).get("k") else float("nan") for mp in sizes]
            for p in procs]
    im = a1.imshow(grid, cmap="viridis", vmin=1, vmax=math.log2(kv[-1]), aspect="auto", interpolation="nearest")
    for r, p in enumerate(procs):
        for c, mp in enumerate(sizes):
            cell = cells.get((p, mp))
            if not cell or not cell.get("k"):
                a1.text(c, r, "none", ha="center", va="center", fontsize=7)
                continue
            m = cell["margin"]
            a1.text(c, r, "%d\n%s" % (cell["k"], "+%.0f%%" % (100 * m) if m is not None else ""),
                    ha="center", va="center", fontsize=7, color="white" if cell["k"] <= 8 else "black")
    a1.set_xticks(range(len(sizes)))
    a1.set_xticklabels(["%g MP" % s for s in sizes], fontsize=8)
    a1.set_yticks(range(len(procs)))
    a1.set_yticklabels([str(p) for p in procs], fontsize=8)
    a1.set_ylabel("p")
    a1.set_title("%s: target k (margin to runner-up)" % name, fontsize=9)
    cb = fig.colorbar(im, ax=a1, ticks=[math.log2(k) for k in kv])
    cb.set_ticklabels([str(k) for k in kv])
    y = range(len(procs))
    a2.barh([i + 0.2 for i in y], [row_stats[p]["full"] for p in procs], height=0.4, color="#bbbbbb",
            label="full grid (study 1)")
    a2.barh([i - 0.2 for i in y], [row_stats[p]["pruned"] for p in procs], height=0.4, color="#2a788e",
            label="pruned (what ran)")
    a2.set_yticks(list(y))
    a2.set_yticklabels([str(p) for p in procs], fontsize=8)
    a2.invert_yaxis()
    a1.set_ylim(len(procs) - 0.5, -0.5)
    a2.set_xlabel("simulations per row")
    a2.legend(fontsize=7, loc="best")
    a2.set_title("simulations: pruned vs full grid", fontsize=9)
    fig.savefig(path, dpi=130, bbox_inches="tight")
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--machine", default="lens", help="built-in name or machine JSON path (default lens)")
    ap.add_argument("--quick", action="store_true", help="p in {8,16,32} only (see above)")
    ap.add_argument("--procs", help="comma list of p, any integers (default: powers of two from 8 to the "
                                    "machine's capacity, at most --max-procs; quick: 8,16,32)")
    ap.add_argument("--max-procs", type=int, default=128, help="cap of the default p list (default 128)")
    ap.add_argument("--sizes", help="comma list of image sizes in MP (default 4,8,16,32)")
    ap.add_argument("--k", help="comma list of k candidates (default 2,4,8,16,32,64,128; those <= p are tried)")
    ap.add_argument("--seeds", type=int, help="random placements per cell (default 2)")
    ap.add_argument("--margin", type=float, default=0.25,
                    help="after placement 1, drop candidates slower than the cell's best by more than this "
                         "fraction (default 0.25; negative: never drop)")
    ap.add_argument("--window", type=float, default=4,
                    help="try only candidates within this factor of the previous row's target, widening while "
                         "the best is on the window's edge (default 4; 0: every candidate)")
    ap.add_argument("--no-size-prune", dest="size_prune", action="store_false",
                    help="give every image size the row's window (default: a larger size tries only the "
                         "candidates the next smaller size kept, widening at the edge as above)")
    ap.add_argument("--no-dedupe", action="store_true",
                    help="also simulate k values whose rounds at this p equal a smaller candidate's")
    ap.add_argument("--compare-full", action="store_true",
                    help="then run the rest of the full grid and report what pruning saved and changed")
    ap.add_argument("--table", help="where to write the k table (default <out>/ktable-<machine>.json)")
    study.common_args(ap)
    args = ap.parse_args(argv)
    args.argv = study.portable_argv(sys.argv[1:] if argv is None else argv)
    if args.window is not None and args.window <= 1:
        args.window = None
    if args.sim:
        args.sim = os.path.abspath(args.sim)

    sim_machine, mdoc, mpath = resolve_machine(args.machine)
    name = mdoc.get("name") or os.path.splitext(os.path.basename(mpath))[0]
    cap = capacity(mdoc)
    procs = sorted(set(study.parse_list(args.procs) if args.procs else default_procs(cap, args.quick, args.max_procs)))
    too_big = [p for p in procs if p > cap]
    if too_big:
        ap.error("p = %s exceed(s) what %s holds (%d ranks)" % (",".join(map(str, too_big)), name, cap))
    if not procs or procs[0] < 2:
        ap.error("need p >= 2")
    sizes = [study.num(s) for s in (study.parse_list(args.sizes, float) if args.sizes else paper.SIZES_MP)]
    sizes = sorted(set(sizes))
    args.kvals = study.parse_list(args.k) if args.k else list(paper.K_VALUES)
    if any(k < 2 for k in args.kvals):
        ap.error("every k must be >= 2")
    args.seeds_list = list(range(1, (args.seeds or 2) + 1))

    tag = study.engine_name("autotune-" + name + ("-quick" if args.quick else ""), args)
    out = os.path.abspath(args.out) if args.out else os.path.join(HERE, "results", tag)
    runs = os.path.abspath(args.runs_dir) if args.runs_dir else os.path.join(HERE, "runs", tag)
    table_path = os.path.abspath(args.table) if args.table else os.path.join(out, "ktable-%s.json" % name)
    study.preflight(args, out, runs, modules=())  # the plot is optional here (the table matters)
    if getattr(args, "backend", "local") == "slurm" and not args.slurm_wait:
        sys.stderr.write("autotune: --backend slurm follows each batch (--slurm-wait): the search needs its times\n")
        args.slurm_wait = True
    results = os.path.join(out, "results.jsonl")
    os.chdir(REPO)  # machine paths in the points are relative to the repository

    def log(msg):
        sys.stderr.write("autotune: " + msg + "\n")
        sys.stderr.flush()

    log("machine %s (%s), capacity %d ranks; p %s; sizes %s MP; k %s; %d placement(s); margin %s, window %s%s%s"
        % (name, sim_machine, cap, ",".join(map(str, procs)), ",".join("%g" % s for s in sizes),
           ",".join(map(str, args.kvals)), len(args.seeds_list),
           "off" if args.margin < 0 else "%g" % args.margin, args.window or "off",
           "" if not args.no_dedupe else ", no dedupe", "" if args.size_prune else ", no size pruning"))
    runner = Runner(results, runs, args)
    started = time.strftime("%Y-%m-%dT%H:%M:%S")
    t0 = time.time()
    interrupted = False
    cells, full, t_tune, t_full = {}, None, None, None
    fr = None
    try:
        cells = tune(sim_machine, procs, sizes, args.kvals, args.seeds_list, args, runner, log)
        t_tune = time.time() - t0
        if args.compare_full:
            log("comparing with the full grid (the simulations pruning skipped)")
            t1 = time.time()
            fr = Runner(results, runs, args)
            fr.run(full_grid_points(sim_machine, procs, sizes, args.kvals, args.seeds_list, args.payload, args.engine))
            t_full = time.time() - t1
            full = full_grid_targets(sim_machine, procs, sizes, args.kvals, args.seeds_list, args.payload, fr,
                                     args.engine)
    except KeyboardInterrupt:
        interrupted = True
        log("interrupted: writing what finished")
    except sweep.RunnerError as e:
        study.fail("%s\n(nothing was recorded for that point; fix the cause and rerun the same command)" % e)
    wall = time.time() - t0
    if not args.report_only:
        inv = {"started": started, "wall_s": round(wall, 1), "ran": runner.ran + (fr.ran if fr else 0),
               "failed": runner.failed + (fr.failed if fr else 0), "skipped": runner.skipped,
               "jobs": args.jobs, "argv": args.argv, "tune_wall_s": round(t_tune, 1) if t_tune is not None else None,
               "tune_ran": runner.ran, "full_extra_ran": fr.ran if fr else None,
               "full_extra_wall_s": round(t_full, 1) if t_full is not None else None, "interrupted": interrupted}
        sweep.append_record(os.path.join(out, "invocations.jsonl"), dict(inv, key=started))
    if interrupted or not cells:
        return 130 if interrupted else 1

    # counts: what the pruned search asked for vs the full grid
    row_stats = {}
    for p in procs:
        nk = len([k for k in args.kvals if k <= p] or [max(2, p)])
        pr = sum(len(cells[(p, mp)]["tried"]) + len(cells[(p, mp)]["survivors"]) * (len(args.seeds_list) - 1)
                 for mp in sizes if (p, mp) in cells and cells[(p, mp)]["tried"])
        row_stats[p] = {"full": nk * len(sizes) * len(args.seeds_list), "pruned": pr}
    n_pruned = sum(r["pruned"] for r in row_stats.values())
    n_full = sum(r["full"] for r in row_stats.values())
    pruned_keys = {sweep.point_key(point(sim_machine, p, mp, k, s, args.payload, args.engine))
                   for (p, mp), c in cells.items() for k in c["tried"]
                   for s in (args.seeds_list if k in c["survivors"] else args.seeds_list[:1])}
    full_keys = {sweep.point_key(q) for q in full_grid_points(sim_machine, procs, sizes, args.kvals,
                                                              args.seeds_list, args.payload, args.engine)}
    stats = {"pruned": n_pruned, "full_grid": n_full, "saved": n_full - n_pruned,
             "simulated_seconds_pruned": round(sim_seconds(pruned_keys, results), 1)}
    if full is not None:
        stats["simulated_seconds_full_grid"] = round(sim_seconds(full_keys, results), 1)
        stats["targets_changed_by_pruning"] = sum(1 for key, c in cells.items()
                                                  if key in full and c["ks"] != full[key]["ks"])
    doc = table_doc(name, mdoc, mpath, procs, sizes, cells, args, stats)
    if not doc["platforms"][name]["rows"]:
        log("no row has a target in every size (failures, or nothing run yet): no table written")
        return 1
    write_json_atomic(table_path, doc)
    write_cells_csv(os.path.join(out, "cells.csv"), procs, sizes, cells, full)
    try:
        plot(os.path.join(out, "autotune.png"), name, procs, sizes, cells, row_stats)
    except ImportError as e:  # pyenv python without matplotlib: the table matters more
        log("no plot (%s); run with /usr/bin/python3 for the PNG" % e)
    report(out, args, name, sim_machine, mdoc, procs, sizes, cells, full, row_stats, stats, table_path)
    log("table: %s  (%d simulations needed instead of %d; %s this invocation)"
        % (table_path, n_pruned, n_full, sweep._fmt_time(wall)))
    log("report: %s" % os.path.join(out, "report.md"))
    return 0


def timing_md(out):
    """The split of each invocation: the pruned search vs the rest of the full grid."""
    rows = []
    ip = os.path.join(out, "invocations.jsonl")
    if os.path.exists(ip):
        with open(ip) as f:
            for line in f:
                try:
                    i = json.loads(line)
                except ValueError:
                    continue
                rows.append("| %s | %s simulations, %s | %s |" % (
                    i.get("started"), i.get("tune_ran", "?"), sweep._fmt_time(i.get("tune_wall_s")),
                    "—" if i.get("full_extra_ran") is None else "%s simulations, %s" % (
                        i["full_extra_ran"], sweep._fmt_time(i.get("full_extra_wall_s")))))
    if not rows:
        return []
    return ["| started | pruned search: ran, wall | rest of the full grid (`--compare-full`): ran, wall |",
            "|---|---|---|"] + rows + [""]


def report(out, args, name, sim_machine, mdoc, procs, sizes, cells, full, row_stats, stats, table_path):
    L = ["# Study 2: automatic k tuning of `%s`%s\n" % (name, " (quick variant)" if args.quick else "")]
    L.append("Generated by `experiments/autotune.py %s` on %s.\n" % (" ".join(args.argv), time.strftime("%Y-%m-%d %H:%M")))
    L.append("Machine: `%s` — %s. Setup as study 1: synthetic checkerboard images, bounding boxes and RLE on, "
             "load balancing off, payload `%s`, %d placement(s) per cell (seeds %s); target k = the candidate "
             "with the lowest mean `total_s`. Candidates: %s, those <= p.\n"
             % (sim_machine, mdoc.get("description", ""), args.payload, len(args.seeds_list),
                ",".join(map(str, args.seeds_list)), "{" + ",".join(map(str, sorted(args.kvals))) + "}"))
    L.append("Pruning: rows smallest p first; duplicate factorisations simulated once: %s; window: %s; "
             "larger sizes start from the smaller size's survivors: %s; "
             "drop after placement 1 if slower than the best by more than %s.\n"
             % ("no" if args.no_dedupe else "yes",
                "off" if not args.window else "factor %g of the previous row's target, widened while the best is on its edge" % args.window,
                "yes" if args.size_prune else "no",
                "(never)" if args.margin < 0 else "%g%%" % (100 * args.margin)))
    rel = os.path.relpath(table_path, REPO)
    L.append("**Table written**: `%s` (use: `radixk-sim --machine %s --ktable %s --k auto ...`).\n"
             % (rel if not rel.startswith("..") else table_path, sim_machine, rel if not rel.startswith("..") else table_path))
    L += study.invocations_md(out)
    L += timing_md(out)
    L.append("Simulations: **%d** with pruning instead of **%d** for the full grid (%.0f%% saved); "
             "sum of their wall times %.0f s%s.\n"
             % (stats["pruned"], stats["full_grid"], 100.0 * stats["saved"] / max(1, stats["full_grid"]),
                stats["simulated_seconds_pruned"],
                ("; the full grid's %.0f s" % stats["simulated_seconds_full_grid"]) if full is not None else ""))
    L.append("## Target k\n")
    L.append("Each cell: **target k** (rounds) — runner-up and how much slower it is (`+x%%`; `p1` = from "
             "placement 1 only, because the runner-up was pruned)%s.\n"
             % ("; `full: k` where the full grid picks a different k" if full is not None else ""))
    L.append("| p | " + " | ".join("%g MP" % s for s in sizes) + " |")
    L.append("|---|" + "---|" * len(sizes))
    for p in procs:
        row = []
        for mp in sizes:
            c = cells.get((p, mp))
            if not c or c["k"] is None:
                row.append("none (failed)")
                continue
            s = "**%d** (%s)" % (c["k"], "x".join(map(str, c["ks"])))
            if c["runner_up"] is not None:
                s += " — %d +%.0f%%%s" % (c["runner_up"], 100 * c["margin"], " p1" if "placement 1" in c["margin_basis"] else "")
            if full is not None and (p, mp) in full and full[(p, mp)]["ks"] != c["ks"]:
                f = full[(p, mp)]
                s += "; full: %d (pruned choice x%.3f)" % (f["k"], f["means"].get(c["k"], float("nan")) / f["mean"])
            row.append(s)
        L.append("| %d | %s |" % (p, " | ".join(row)))
    L.append("")
    L.append("![targets and simulations](autotune.png)\n")
    L.append("## What pruning did\n")
    L.append("| p | candidates | duplicates | tried (placement 1), per size | kept for all placements | sims | full grid |")
    L.append("|---|---|---|---|---|---|---|")
    for p in procs:
        cs = [cells[(p, mp)] for mp in sizes if (p, mp) in cells]
        if not cs:
            continue
        L.append("| %d | %s | %s | %s | %s | %d | %d |" % (
            p, ",".join(map(str, cs[0]["candidates"])),
            ",".join("%d=%d" % kv for kv in sorted(cs[0]["duplicates"].items())) or "—",
            " / ".join(",".join(map(str, c["tried"])) or "—" for c in cs),
            " / ".join(",".join(map(str, c["survivors"])) for c in cs),
            row_stats[p]["pruned"], row_stats[p]["full"]))
    L.append("")
    if full is not None:
        changed = [(key, c) for key, c in cells.items() if key in full and c["ks"] != full[key]["ks"]]
        L.append("Full-grid check (`--compare-full`): the full grid was also run; pruning changed **%d of %d** "
                 "targets.%s\n" % (len(changed), len(cells),
                                   "" if not changed else " Changed cells: " + "; ".join(
                                       "p=%d %g MP: pruned %d, full %d (the pruned k is x%.3f the best mean)"
                                       % (key[0], key[1], c["k"], full[key]["k"],
                                          full[key]["means"].get(c["k"], float("nan")) / full[key]["mean"])
                                       for key, c in changed)))
    L.append("The load-balance threshold is not tuned: the table carries the machine file's lb_threshold_L (%s).\n"
             % _val(mdoc.get("lb_threshold_L"), 0.5))
    L += study.failures_md(out, [q for q in full_grid_points(sim_machine, procs, sizes, args.kvals,
                                                              args.seeds_list, args.payload, args.engine)])
    study.write_report(out, L, "autotune.py", args.argv)


if __name__ == "__main__":
    sys.exit(main())
