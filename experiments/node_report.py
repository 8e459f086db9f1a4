#!/usr/bin/python3
"""Before and after the node model (issue 10, item 5), side by side with the paper.

Reads the records of studies 1, 3, 4, 5 and 6 simulated before the node
model (default experiments/results/before-node-model/<study>/results.jsonl)
and after it (default experiments/results/<study>/results.jsonl), keeps the
simulations present in both (the same options, so the same key: only the
model differs), and writes one Markdown page (default
experiments/results/node-model-report.md) with, per machine:

  study 1 (ktune)        target k per cell next to the paper's Table 1:
                         exact and within-2x cells, mean O at the target,
                         rows (p) whose target changes with image size
  study 3 (loadbalance)  points where balancing wins, geometric-mean factor,
                         the fitted threshold on L and the paper rule's errors
  study 4 (timeline)     total time and O with and without balancing
  study 5 (strongscale)  best p, time at the smallest p and the slope per zoom
  study 6 (bswap-volume) Radix-k over binary swap: pairs Radix-k wins,
                         geometric-mean factor

The numbers come from each study's own functions (ktune.aggregate and
targets, loadbalance.rows_of and fit_threshold, strongscale.rows_of and
slope, bswap.rows_of), applied to the same simulations before and after.
Every machine and every comparable cell is shown, whatever it does to the
agreement with the paper; cells present on one side only are counted, not
shown. No simulation runs.
"""

import argparse
import math
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

import bswap  # noqa: E402
import ktune  # noqa: E402
import loadbalance  # noqa: E402
import strongscale  # noqa: E402
from radixk_exp import paper, study, sweep  # noqa: E402

MACHINES = ("intrepid", "jaguar", "lens", "eureka")
STUDIES = ("ktune", "loadbalance", "timeline", "strongscale", "bswap-volume")
BEFORE = os.path.join(HERE, "results", "before-node-model")
AFTER = os.path.join(HERE, "results")
OUT = os.path.join(HERE, "results", "node-model-report.md")


def shown(path):
    """A path for the page: relative to the repository, else `<outside the repo>/NAME`."""
    rel = os.path.relpath(os.path.abspath(path), sweep.REPO)
    if rel.startswith(os.path.join("..", "shared") + os.sep):
        return rel  # the shared folder beside the clone, as the docs name it
    return sweep.portable_path(path)


def ok_records(path):
    """{key: record} of the successful records of a results file, keyed by the
    point without the engine's own options (so that a model engine's record of a point meets
    the SMPI record of the same point)."""
    out = {}
    for r in sweep.read_results(path).values():
        if r.get("status") == "ok" and r.get("records"):
            out[sweep.point_key(sweep.without_engine(r["point"]))] = r
    return out


ENGINE_CHOICES = ("auto", "smpi", "model")


def after_path(after_dir, name, engine):
    return os.path.join(after_dir, name + ("-model" if engine == "model" else ""), "results.jsonl")


def pick_engine(before_dir, after_dir, name, engine):
    """The engine whose after records are used: the one asked for, or (auto)
    the one with more simulations in common with the before records (SMPI on a tie)."""
    if engine != "auto":
        return engine
    b = set(ok_records(os.path.join(before_dir, name, "results.jsonl")))
    n = {e: len(b & set(ok_records(after_path(after_dir, name, e)))) for e in ("smpi", "model")}
    return "model" if n["model"] > n["smpi"] else "smpi"


def load_study(before_dir, after_dir, name, engine="smpi"):
    """(info, before pairs, after pairs) over the keys present in both; the
    after records are those of `engine` (<study>/ for SMPI, <study>-model/).
    pairs: [(point, record)] in the same (sorted key) order on both sides."""
    bp = os.path.join(before_dir, name, "results.jsonl")
    ap_ = after_path(after_dir, name, engine)
    b, a = ok_records(bp), ok_records(ap_)
    common = sorted(set(b) & set(a))
    fin = sorted(r.get("finished", "") for k, r in a.items() if k in common and r.get("finished"))
    same = sum(1 for k in common if [x.get("total_s") for x in b[k]["records"]] ==
               [x.get("total_s") for x in a[k]["records"]])
    info = {"name": name, "engine": engine, "before_path": shown(bp), "after_path": shown(ap_), "before": len(b), "after": len(a),
            "common": len(common), "same_total": same, "before_exists": os.path.exists(bp), "after_exists": os.path.exists(ap_),
            "after_finished": (fin[0], fin[-1]) if fin else None}
    return info, [(b[k]["point"], b[k]) for k in common], [(a[k]["point"], a[k]) for k in common]


def gmean(xs):
    return math.exp(sum(math.log(x) for x in xs) / len(xs)) if xs else None


def order(machines_seen):
    return [m for m in MACHINES if m in machines_seen] + sorted(m for m in machines_seen if m not in MACHINES)


# -- study 1 ----------------------------------------------------------------------

def comparable_ktune(pairs, kvals=paper.K_VALUES):
    """The pairs of the cells (machine, p, MP) that have every k <= p, each
    with the seeds every k of the cell has (so every k is averaged over the
    same box placements); {cell: seeds} of those cells."""
    by = {}
    for pt, rec in pairs:
        cell = (pt["machine"], pt["procs"], pt["megapixels"])
        by.setdefault(cell, {}).setdefault(pt["k"], set()).add(pt["seed"])
    keep = {}
    for cell, ks in by.items():
        need = paper.k_values_for(cell[1], kvals)
        if not all(k in ks for k in need):
            continue
        seeds = set.intersection(*(ks[k] for k in need))
        if seeds:
            keep[cell] = seeds
    out = [(pt, rec) for pt, rec in pairs
           if (pt["machine"], pt["procs"], pt["megapixels"]) in keep
           and pt["seed"] in keep[(pt["machine"], pt["procs"], pt["megapixels"])]
           and pt["k"] in paper.k_values_for(pt["procs"], kvals)]
    return out, keep


def ktune_targets(pairs, keep, kvals=paper.K_VALUES):
    """{cell: target} by ktune.aggregate and ktune.targets."""
    cells = ktune.aggregate(pairs)
    expected = {c: (paper.k_values_for(c[1], kvals), len(keep[c])) for c in cells}
    return ktune.targets(cells, expected)


def ktune_summary(tg, ptab, machine):
    """exact, within 2x, cells with a paper k, mean O at the target, rows whose
    target changes with size / rows with 2 or more sizes, the same for the paper."""
    cells = [c for c in tg if c[0] == machine]
    with_paper = [c for c in cells if ptab.get(machine, {}).get(c[1], {}).get(c[2]) is not None]
    exact = sum(tg[c]["k"] == ptab[machine][c[1]][c[2]] for c in with_paper)
    within = sum(0.5 <= tg[c]["k"] / ptab[machine][c[1]][c[2]] <= 2 for c in with_paper)
    O = [tg[c]["stats"]["O_mean"] for c in cells]
    rows = {}
    for c in cells:
        rows.setdefault(c[1], []).append(c)
    multi = {p: cs for p, cs in rows.items() if len(cs) >= 2}
    moved = sum(len({tg[c]["k"] for c in cs}) > 1 for cs in multi.values())
    pmoved = sum(len({ptab.get(machine, {}).get(p, {}).get(c[2]) for c in cs}) > 1 for p, cs in multi.items()
                 if all(ptab.get(machine, {}).get(p, {}).get(c[2]) is not None for c in cs))
    prows = sum(1 for p, cs in multi.items() if all(ptab.get(machine, {}).get(p, {}).get(c[2]) is not None for c in cs))
    return {"cells": len(cells), "paper_cells": len(with_paper), "exact": exact, "within": within,
            "O": sum(O) / len(O) if O else None, "rows": len(multi), "size_moves": moved,
            "paper_rows": prows, "paper_size_moves": pmoved}


def ktune_md(info, bpairs, apairs, ptab):
    L = ["## Study 1: target k (Table 1)\n"]
    bcomp, keep = comparable_ktune(bpairs)
    acomp, _ = comparable_ktune(apairs)
    if not keep:
        L.append("No cell (machine, p, size) has every k <= p in both the before and the after records yet.\n")
        return L
    bt, at = ktune_targets(bcomp, keep), ktune_targets(acomp, keep)
    nseeds = sorted({len(s) for s in keep.values()})
    allcells = {(pt["machine"], pt["procs"], pt["megapixels"]) for pt, _ in bpairs}
    L.append("Cells (machine, p, image size) with every k <= p among the simulations present in both: **%d** "
             "(seeds per cell: %s; each k averaged over the same seeds before and after). %d more cell(s) have "
             "some of their simulations in both and are left out until every k has run. The target k is "
             "`ktune.targets` (lowest mean `total_s`); the paper's k is Table 1 (`%s`).\n"
             % (len(keep), "-".join(str(n) for n in (nseeds[0], nseeds[-1])) if len(nseeds) > 1 else nseeds[0],
                len(allcells - set(keep)), shown(paper.tables_path())))
    if len(nseeds) > 1:
        few = sorted((c for c in keep if len(keep[c]) < nseeds[-1]),
                     key=lambda c: (MACHINES.index(c[0]) if c[0] in MACHINES else 99, c[0], c[1], c[2]))
        L.append("Cells with fewer seeds than %d (the seeds every k has in both): %s%s.\n" % (
            nseeds[-1], ", ".join("%s p = %d %g MP (%d)" % (c[0], c[1], c[2], len(keep[c])) for c in few[:30]),
            " and %d more" % (len(few) - 30) if len(few) > 30 else ""))
    ms = order({c[0] for c in keep})
    L.append("| machine | cells | exact before | exact after | within 2x before | within 2x after | mean O at "
             "target before | after | rows where size changes the target: paper | before | after |")
    L.append("|---|---|---|---|---|---|---|---|---|---|---|")
    for m in ms:
        b, a = ktune_summary(bt, ptab, m), ktune_summary(at, ptab, m)
        n = b["paper_cells"]

        def frac(x):
            return "%d/%d" % (x, n) if n else "-"
        L.append("| %s | %d | %s | %s | %s | %s | %s | %s | %s | %s | %s |" % (
            m, b["cells"], frac(b["exact"]), frac(a["exact"]), frac(b["within"]), frac(a["within"]),
            "%.3f" % b["O"], "%.3f" % a["O"], "%d/%d" % (b["paper_size_moves"], b["paper_rows"]),
            "%d/%d" % (b["size_moves"], b["rows"]), "%d/%d" % (a["size_moves"], a["rows"])))
    L.append("")
    L.append("Rows where size changes the target: rows p with two or more comparable sizes whose targets are not "
             "all the same (the paper's column: the same rows in Table 1).\n")
    L.append("Per cell: paper k / before k (O at it) / after k (O at it); `*` marks a cell whose target "
             "changed.\n")
    for m in ms:
        sizes = sorted({c[2] for c in keep if c[0] == m})
        procs = sorted({c[1] for c in keep if c[0] == m})
        L.append("### %s\n" % m)
        L.append("| p | " + " | ".join("%g MP" % s for s in sizes) + " |")
        L.append("|---|" + "---|" * len(sizes))
        for p in procs:
            row = []
            for s in sizes:
                c = (m, p, s)
                if c not in keep:
                    row.append("")
                    continue
                pk = ptab.get(m, {}).get(p, {}).get(s)
                row.append("%s / %d (%.2f) / %d (%.2f)%s" % (
                    pk if pk is not None else "?", bt[c]["k"], bt[c]["stats"]["O_mean"], at[c]["k"],
                    at[c]["stats"]["O_mean"], " *" if bt[c]["k"] != at[c]["k"] else ""))
            L.append("| %d | %s |" % (p, " | ".join(row)))
        L.append("")
    return L


# -- study 3 ----------------------------------------------------------------------

def loadbalance_summary(rows):
    """Per machine: points, wins, geo. mean factor, fitted threshold (t, errors),
    the paper rule's errors and time ratio (loadbalance's own functions)."""
    out = {}
    for m in order({r["machine"] for r in rows}):
        rr = [r for r in rows if r["machine"] == m and r["L"] is not None]
        if not rr:
            continue
        err, lo, hi, t = loadbalance.fit_threshold(rr)
        pt = loadbalance.paper_threshold(m)
        out[m] = {"n": len(rr), "wins": sum(r["win"] for r in rr), "gm": gmean([r["factor"] for r in rr]),
                  "t": t, "lo": lo, "hi": hi, "err": err, "paper_t": pt,
                  "paper_err": loadbalance.rule_errors(rr, pt),
                  "time_rule": loadbalance.time_ratio(
                      rr, lambda r, pt=pt: r["procs"] <= loadbalance.PAPER_PMAX and r["L"] > pt)}
    return out


def _threshold(d):
    if d["lo"] == -math.inf:
        return "any t < %.2f" % d["hi"]
    if d["hi"] == math.inf:
        return "any t >= %.2f" % d["lo"]
    return "%.2f" % d["t"]


def loadbalance_md(info, bpairs, apairs):
    L = ["## Study 3: load balancing\n"]
    brows = loadbalance.rows_of(loadbalance.pair_up(bpairs))
    arows = loadbalance.rows_of(loadbalance.pair_up(apairs))
    if not brows:
        L.append("No off/on pair is present in both the before and the after records yet.\n")
        return L
    L.append("Off/on pairs (same image, `--lb off` and `--lb on`) present in both: **%d**. Factor = time off / "
             "time on (> 1: balancing wins), by `loadbalance.rows_of`; the fitted threshold is "
             "`loadbalance.fit_threshold` (balance iff L > t, fewest misclassified points). The paper's rule: "
             "balance iff p <= %d and L > 0.5 (0.8 on eureka); `rule time` = the sum of frame times with the "
             "rule / with balancing never used (< 1: the rule saves time).\n" % (len(brows), loadbalance.PAPER_PMAX))
    b, a = loadbalance_summary(brows), loadbalance_summary(arows)
    L.append("| machine | pairs | wins before | after | geo. mean factor before | after | fitted t before | after | "
             "paper t | paper rule errors before | after | rule time before | after |")
    L.append("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for m in b:
        x, y = b[m], a[m]
        L.append("| %s | %d | %d | %d | %.3f | %.3f | %s | %s | %.1f | %d | %d | %.3f | %.3f |" % (
            m, x["n"], x["wins"], y["wins"], x["gm"], y["gm"], _threshold(x), _threshold(y), x["paper_t"],
            x["paper_err"], y["paper_err"], x["time_rule"], y["time_rule"]))
    L.append("")
    procs = {}
    for r in brows:
        procs.setdefault(r["machine"], set()).add(r["procs"])
    L.append("Pairs per machine by p: %s.\n" % "; ".join(
        "%s %s" % (m, ",".join(str(p) for p in sorted(procs[m]))) for m in order(set(procs))))
    return L


# -- study 4 ----------------------------------------------------------------------

def timeline_md(info, bpairs, apairs):
    L = ["## Study 4: timelines (p = 64, k = 8, balancing off and on)\n"]
    if not bpairs:
        L.append("No timeline run is present in both the before and the after records yet.\n")
        return L
    L.append("The same runs before and after (%d). Time = `total_s`; the pictures are in each study's own "
             "folder.\n" % len(bpairs))
    L.append("| machine | MP | balancing | total before (ms) | after (ms) | after / before | O before | O after |")
    L.append("|---|---|---|---|---|---|---|---|")
    arec = {sweep.point_key(pt): rec for pt, rec in apairs}
    rows = sorted(bpairs, key=lambda x: (MACHINES.index(x[0]["machine"]) if x[0]["machine"] in MACHINES else 99,
                                         x[0]["machine"], x[0]["megapixels"], x[0]["lb"]))
    for pt, rec in rows:
        b = rec["records"][0]
        a = arec[sweep.point_key(pt)]["records"][0]
        L.append("| %s | %g | %s | %.2f | %.2f | %.2f | %.3f | %.3f |" % (
            pt["machine"], pt["megapixels"], pt["lb"], 1e3 * b["total_s"], 1e3 * a["total_s"],
            a["total_s"] / b["total_s"], b["overlap_O"], a["overlap_O"]))
    L.append("")
    return L


# -- study 5 ----------------------------------------------------------------------

def strongscale_summary(rows):
    """{(machine, zoom): (p range, time at p_min, best p, best time, slope)}."""
    out = {}
    groups = {}
    for r in rows:
        groups.setdefault((r["machine"], r["zoom"]), []).append(r)
    for key, rr in groups.items():
        rr = sorted(rr, key=lambda r: r["procs"])
        best = min(rr, key=lambda r: r["total_s"])
        out[key] = {"p0": rr[0]["procs"], "p1": rr[-1]["procs"], "t0": rr[0]["total_s"], "best_p": best["procs"],
                    "best_t": best["total_s"], "slope": strongscale.slope(rr)}
    return out


def strongscale_md(info, bpairs, apairs):
    L = ["## Study 5: strong scaling (volume renderer, 64 MP)\n"]
    if not bpairs:
        L.append("No strong-scaling point is present in both the before and the after records yet.\n")
        return L
    b = strongscale_summary(strongscale.rows_of(bpairs))
    a = strongscale_summary(strongscale.rows_of(apairs))
    L.append("Points present in both: **%d**. Per machine and zoom over the same p (`strongscale.rows_of`, "
             "`strongscale.slope`: least-squares slope of log time vs log p, -1 = ideal, 0 = flat).\n" % len(bpairs))
    L.append("| machine | zoom | p | time at p_min before (ms) | after (ms) | best p before | after | best time before "
             "(ms) | after (ms) | slope before | after |")
    L.append("|---|---|---|---|---|---|---|---|---|---|---|")

    def sl(x):
        return "%.2f" % x if x is not None else "-"
    for key in sorted(b, key=lambda k: (MACHINES.index(k[0]) if k[0] in MACHINES else 99, k[0], k[1])):
        x, y = b[key], a[key]
        L.append("| %s | %g | %d-%d | %.2f | %.2f | %d | %d | %.2f | %.2f | %s | %s |" % (
            key[0], key[1], x["p0"], x["p1"], 1e3 * x["t0"], 1e3 * y["t0"], x["best_p"], y["best_p"],
            1e3 * x["best_t"], 1e3 * y["best_t"], sl(x["slope"]), sl(y["slope"])))
    L.append("")
    return L


# -- study 6 ----------------------------------------------------------------------

def bswap_summary(rows):
    out = {}
    for m in order({r["machine"] for r in rows}):
        f = [r["factor"] for r in rows if r["machine"] == m]
        out[m] = {"n": len(f), "wins": sum(x > 1 for x in f), "gm": bswap.gmean(f), "min": min(f), "max": max(f)}
    return out


def bswap_md(info, bpairs, apairs):
    L = ["## Study 6: Radix-k over binary swap (volume renderer, 64 MP)\n"]
    brows, arows = bswap.rows_of(bpairs), bswap.rows_of(apairs)
    if not brows:
        L.append("No Radix-k / binary-swap pair is present in both the before and the after records yet.\n")
        return L
    L.append("Pairs (the same frame with `--k auto` and `--algorithm binary-swap`) present in both: **%d**. "
             "Factor = binary-swap time / Radix-k time (> 1: Radix-k faster), `bswap.rows_of`.\n" % len(brows))
    b, a = bswap_summary(brows), bswap_summary(arows)
    L.append("| machine | pairs | Radix-k faster before | after | geo. mean factor before | after | range before | "
             "after |")
    L.append("|---|---|---|---|---|---|---|---|")
    for m in b:
        x, y = b[m], a[m]
        L.append("| %s | %d | %d | %d | %.3f | %.3f | %.2f-%.2f | %.2f-%.2f |" % (
            m, x["n"], x["wins"], y["wins"], x["gm"], y["gm"], x["min"], x["max"], y["min"], y["max"]))
    L.append("")
    return L


# -- the page ---------------------------------------------------------------------

def report(before_dir, after_dir, ptab, studies=STUDIES, engine="auto"):
    loaded = {s: load_study(before_dir, after_dir, s, pick_engine(before_dir, after_dir, s, engine)) for s in studies}
    L = ["# Before and after the node model, next to the paper\n",
         "Generated by `experiments/node_report.py` on %s from the records of the studies simulated before the "
         "node model of `radixk-machine/2` (`%s/<study>/results.jsonl`, all drawn by SMPI) and after it "
         "(`%s/<study>/results.jsonl` where SMPI drew them, `<study>-model/` where the model engine did: the "
         "`after: engine` column says which; the model engine agrees with SMPI on the node model within 1.9%% "
         "of total_s, see `experiments/results/validate-model-records/report.md`). "
         "Only simulations present in both are compared (same options, same key: the node model, and for "
         "model-engine rows the engine, are the only differences); the counts below say how many. Every machine and cell that is present in both is shown, "
         "whatever it does to the agreement with the paper. The node model and the machine figures it uses "
         "(with their sources) are described in `docs/cost_model.md` and `docs/machines.md`.\n"
         % (time.strftime("%Y-%m-%d %H:%M"), shown(before_dir), shown(after_dir)),
         "| study | after: engine | before: records | after: records | in both | of them with the same `total_s` | "
         "after: finished between |",
         "|---|---|---|---|---|---|---|"]
    for s in studies:
        info = loaded[s][0]
        L.append("| %s | %s | %s | %s | %d | %d | %s |" % (
            s, info["engine"], info["before"] if info["before_exists"] else "no file", info["after"] if info["after_exists"] else "no file",
            info["common"], info["same_total"], "%s and %s" % info["after_finished"] if info["after_finished"] else "-"))
    L.append("")
    L.append("`same total_s`: simulations whose time did not change at all; if that is every one of a study, its "
             "after folder may hold records of the old model (keys do not say which model drew a record).\n")
    L.append("The paper's numbers: Table 1's target k (study 1) and the balancing rule (study 3). Our copy of "
             "Table 1 has the target k only (not the paper's O or compression ratios), and our notes on the paper "
             "(`../shared/paper/METHOD.md`) give no measured times or factors for studies 3-6, so for those only "
             "before and after are shown.\n")
    pls = [os.path.join(after_dir, d, "report.md") for d in ("placement", "placement-model")]
    pls = ["`%s` (%s)" % (shown(x), "model engine" if x.endswith(os.path.join("placement-model", "report.md"))
                                    else "SMPI") for x in pls if os.path.exists(x)]
    L.append("Placement comparison (block, cyclic and each machine's default, study 1's cells under the node "
             "model, `experiments/placement.py`): %s.\n" % (" and ".join(pls) if pls else
                                                         "not in the after folder (`experiments/placement.py` writes it)"))
    parts = {"ktune": lambda i, b, a: ktune_md(i, b, a, ptab), "loadbalance": loadbalance_md,
             "timeline": timeline_md, "strongscale": strongscale_md, "bswap-volume": bswap_md}
    for s in studies:
        info, b, a = loaded[s]
        L += parts[s](info, b, a)
    return L


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--before", default=BEFORE, help="folder of the studies' folders before the node model "
                    "(default experiments/results/before-node-model)")
    ap.add_argument("--after", default=AFTER, help="folder of the studies' folders after it (default "
                    "experiments/results)")
    ap.add_argument("--out", default=OUT, help="the page to write (default experiments/results/node-model-report.md)")
    ap.add_argument("--studies", help="comma list of %s (default: all)" % ", ".join(STUDIES))
    ap.add_argument("--after-engine", choices=ENGINE_CHOICES, default="auto",
                    help="which engine's after records: smpi (<study>/), model (<study>-model/) or auto (default: "
                         "per study, the one with more simulations in common with the before records)")
    args = ap.parse_args(argv)
    studies = study.parse_list(args.studies, str) if args.studies else list(STUDIES)
    bad = [s for s in studies if s not in STUDIES]
    if bad:
        ap.error("unknown study %s: choose from %s" % (", ".join(bad), ", ".join(STUDIES)))
    for d, opt in ((args.before, "--before"), (args.after, "--after")):
        if not os.path.isdir(d):
            study.fail("%s %s is not a folder: pass the folder that holds the studies' folders (ktune/, "
                       "loadbalance/, ...)" % (opt, d))
    if os.path.abspath(args.before) == os.path.abspath(args.after):
        study.fail("--before and --after are the same folder (%s): give the records of the two models" % args.before)
    try:
        ptab = paper.load_tables()
    except FileNotFoundError as e:
        study.fail(str(e))
    L = report(args.before, args.after, ptab, studies, args.after_engine)
    out = os.path.abspath(args.out)
    os.makedirs(os.path.dirname(out), exist_ok=True)
    tmp = out + ".tmp"
    with open(tmp, "w", encoding="utf-8") as f:
        f.write("\n".join(L))
    os.replace(tmp, out)
    sys.stderr.write("report: %s\n" % out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
