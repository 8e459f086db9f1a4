#!/usr/bin/python3
"""Study 1 of the paper (Table 1): k tuning.

For each machine, process count p and image size, composite synthetic
images with every k in {2,4,8,16,32,64,128} that can factor p (k <= p),
bounding boxes and RLE on (always on in radixk), load balancing off, over
several random box placements (--seed). The k with the lowest mean time over
the placements is the target k. Writes:

  <out>/results.jsonl    one record per simulation (resumable, see below)
  <out>/summary.csv      per (machine, p, MP, k): mean/min/max time, O,
                         compression ratio, the k list that ran
  <out>/targets.csv      per (machine, p, MP): simulated target k, its O and
                         compression ratio, the paper's target k
  <out>/ktune_heatmap.png  paper vs simulation, one pair of panels per machine
  <out>/report.md

Variants:
  --quick   every machine, p in {8, 16, 32}, 4/8/16/32 MP, 2 placements,
            modeled payload (384 simulations, about 2 minutes with 2 jobs
            on this machine)
  (full)    the paper's grid: every machine's Table 1 rows (p = 8 .. 32K on
            intrepid and jaguar, 8 .. 128 on lens and eureka), 4/8/16/32 MP,
            5 placements, modeled payload. Many hours (days for the 16K/32K
            rows); resumable: rerun the same command to continue.

A rerun skips every simulation already in results.jsonl, so Ctrl-C or a
crash loses only what was running. --report-only redraws the report from
what is there. Rows (machine, p) run in order, smallest p first, so the
table fills row by row.
"""

import argparse
import csv
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

from radixk_exp import paper, study  # noqa: E402

MACHINES = ("intrepid", "jaguar", "lens", "eureka")


def parse_list(s, conv=int):
    return [conv(x) for x in s.split(",") if x.strip()]


def build_points(machines, procs_by_machine, sizes, kvals, seeds, payload):
    pts = []
    for m in machines:
        for p in procs_by_machine[m]:
            for mp in sizes:
                for k in paper.k_values_for(p, kvals):
                    for s in seeds:
                        pts.append({"machine": m, "procs": p, "megapixels": mp, "k": k,
                                    "lb": "off", "seed": s, "payload": payload})
    return pts


def weight(pt):
    # Rough relative cost for the time-left estimate: SimGrid's solver time
    # grows with concurrent flows (about p * (k - 1)) and with message size.
    p, k, mp = pt["procs"], pt["k"], pt["megapixels"]
    return 1.0 + p * (k - 1) * (mp / 4.0) ** 0.5 / 64.0


def aggregate(recs):
    """{(m, p, mp): {k: stats}} from (point, record) pairs."""
    cells = {}
    for pt, rec in recs:
        r = rec["records"][0]
        key = (pt["machine"], pt["procs"], pt["megapixels"])
        d = cells.setdefault(key, {}).setdefault(pt["k"], {"t": [], "O": [], "C": [], "ks": None, "wall": []})
        d["t"].append(r["total_s"])
        d["O"].append(r["overlap_O"])
        d["C"].append(r["compression_ratio"])
        d["ks"] = r["ks"]
        d["wall"].append(rec.get("wall_s", 0.0))
    for key in cells:
        for k, d in cells[key].items():
            n = len(d["t"])
            d["n"] = n
            d["mean"] = sum(d["t"]) / n
            d["min"], d["max"] = min(d["t"]), max(d["t"])
            d["O_mean"] = sum(d["O"]) / n
            d["C_mean"] = sum(d["C"]) / n
    return cells


def targets(cells, expected):
    """Per cell: the target k, if every expected k has all its placements."""
    out = {}
    for key, byk in cells.items():
        need = expected.get(key)
        complete = need is not None and all(k in byk and byk[k]["n"] >= need[1] for k in need[0])
        best = min(byk, key=lambda k: byk[k]["mean"])
        ranked = sorted(byk, key=lambda k: byk[k]["mean"])
        second = ranked[1] if len(ranked) > 1 else None
        out[key] = {"k": best, "complete": complete, "stats": byk[best],
                    "margin": (byk[second]["mean"] / byk[best]["mean"] - 1.0) if second else None,
                    "second": second}
    return out


def fmt_ks(ks):
    return "x".join(str(k) for k in ks)


def write_csvs(out, cells, tg, ptab):
    with open(os.path.join(out, "summary.csv"), "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["machine", "procs", "megapixels", "k", "ks_ran", "placements", "mean_total_s",
                    "min_total_s", "max_total_s", "overlap_O", "compression_ratio"])
        for key in sorted(cells):
            for k in sorted(cells[key]):
                d = cells[key][k]
                w.writerow([key[0], key[1], key[2], k, fmt_ks(d["ks"]), d["n"], "%.6g" % d["mean"],
                            "%.6g" % d["min"], "%.6g" % d["max"], "%.4f" % d["O_mean"], "%.3f" % d["C_mean"]])
    with open(os.path.join(out, "targets.csv"), "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["machine", "procs", "megapixels", "sim_target_k", "sim_ks", "paper_target_k",
                    "exact", "within_2x", "overlap_O", "compression_ratio", "mean_total_s",
                    "paper_k_slowdown", "margin_to_second", "complete"])
        for key in sorted(tg):
            t = tg[key]
            pk = ptab.get(key[0], {}).get(key[1], {}).get(key[2])
            slow = ""
            if pk is not None and pk in cells[key]:
                slow = "%.3f" % (cells[key][pk]["mean"] / t["stats"]["mean"])
            w.writerow([key[0], key[1], key[2], t["k"], fmt_ks(t["stats"]["ks"]), pk if pk else "",
                        int(pk == t["k"]) if pk else "", int(pk is not None and 0.5 <= t["k"] / pk <= 2) if pk else "",
                        "%.4f" % t["stats"]["O_mean"], "%.3f" % t["stats"]["C_mean"],
                        "%.6g" % t["stats"]["mean"], slow,
                        "%.3f" % t["margin"] if t["margin"] is not None else "", int(t["complete"])])


def heatmap(path, machines, tg, ptab, sizes_all, procs_by_machine):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import BoundaryNorm, ListedColormap

    kv = list(paper.K_VALUES)
    cmap = ListedColormap(plt.get_cmap("viridis")(
        [i / (len(kv) - 1) for i in range(len(kv))]))
    cmap.set_bad("#dddddd")
    norm = BoundaryNorm([0.5 + i for i in range(len(kv) + 1)], len(kv))
    idx = {k: i + 1 for i, k in enumerate(kv)}
    nrow = max(len(procs_by_machine[m]) for m in machines)
    fig, axes = plt.subplots(len(machines), 2, figsize=(9, 1.0 + (0.3 * nrow + 0.9) * len(machines)),
                             squeeze=False, constrained_layout=True)
    for i, m in enumerate(machines):
        procs = sorted(procs_by_machine[m])
        for j, (title, getk) in enumerate((
                ("paper (Table 1)", lambda p, s: ptab.get(m, {}).get(p, {}).get(s)),
                ("simulation", lambda p, s: tg[(m, p, s)]["k"] if (m, p, s) in tg else None))):
            ax = axes[i][j]
            grid = [[getk(p, s) for s in sizes_all] for p in procs]
            vals = [[idx[v] if v in idx else float("nan") for v in row] for row in grid]
            ax.imshow(vals, cmap=cmap, norm=norm, aspect="auto", interpolation="nearest")
            for r, row in enumerate(grid):
                for c, v in enumerate(row):
                    if v is None:
                        ax.text(c, r, "not run" if j else "", ha="center", va="center", fontsize=6, color="#777777")
                        continue
                    txt = str(v)
                    if j == 1:
                        pk = ptab.get(m, {}).get(procs[r], {}).get(sizes_all[c])
                        if pk is not None and pk == v:
                            txt += " ="
                        elif pk is not None and 0.5 <= v / pk <= 2:
                            txt += " ~"
                        if not tg[(m, procs[r], sizes_all[c])]["complete"]:
                            txt += "*"
                    ax.text(c, r, txt, ha="center", va="center", fontsize=7,
                            color="white" if idx.get(v, 4) <= 3 else "black")
            ax.set_xticks(range(len(sizes_all)))
            ax.set_xticklabels(["%g MP" % s for s in sizes_all], fontsize=7)
            ax.set_yticks(range(len(procs)))
            ax.set_yticklabels([str(p) for p in procs], fontsize=7)
            ax.set_ylabel("p", fontsize=8)
            ax.set_title("%s: %s" % (m, title), fontsize=9)
    sm = plt.cm.ScalarMappable(cmap=cmap, norm=norm)
    cb = fig.colorbar(sm, ax=axes, ticks=range(1, len(kv) + 1), fraction=0.04, pad=0.02, aspect=40)
    cb.set_ticklabels([str(k) for k in kv])
    cb.set_label("target k")
    fig.suptitle("Target k: paper vs simulation ('=' exact, '~' within 2x, '*' incomplete)", fontsize=10)
    fig.savefig(path, dpi=130, bbox_inches="tight")
    plt.close(fig)


def report(out, args, pts, machines, procs_by_machine, sizes, seeds, kvals, cells, tg, ptab):
    L = []
    subset = any((args.machines, args.procs, args.max_procs, args.sizes, args.seeds, args.k))
    L.append("# k tuning (Table 1): %s\n" % ("quick variant" + (" (options changed)" if subset else "")
                                            if args.quick else ("a subset of the full grid" if subset
                                                                else "full variant")))
    L.append("Generated by `experiments/ktune.py%s` on %s.\n" % (" --quick" if args.quick else "",
                                                               time.strftime("%Y-%m-%d %H:%M")))
    L.append("Setup: synthetic checkerboard images (nonempty area i/p^(2/3) per rank at a random place, "
             "zoom 1), bounding boxes and RLE on, load balancing off, payload `%s`, "
             "%d placement(s) (seeds %s) per cell; the target k is the k with the lowest mean "
             "`total_s` over the placements. k values tried: those of %s that are <= p. "
             "Each k is factored into rounds by radixk's rule (the target while it divides what "
             "remains, else the closest divisor); the lists that ran are in `summary.csv` (column `ks_ran`).\n"
             % (args.payload, len(seeds), ",".join(map(str, seeds)), "{" + ",".join(map(str, kvals)) + "}"))
    nrec = sum(d["n"] for c in cells.values() for d in c.values())
    L.append("Simulations: %d successful in `results.jsonl`; sum of per-simulation wall times %.0f s "
             "(%d job(s) ran concurrently).\n"
             % (nrec, sum(w for c in cells.values() for d in c.values() for w in d["wall"]), args.jobs))
    L += study.invocations_md(out)
    L += study.coverage_md(out, pts)
    # agreement: over the cells whose every k ran with every placement; the
    # incomplete ones (a target among the k that ran so far) counted apart
    per_m = {}
    for key, t in tg.items():
        pk = ptab.get(key[0], {}).get(key[1], {}).get(key[2])
        if pk is None:
            continue
        a = per_m.setdefault(key[0], [0, 0, 0, 0, 0])  # exact, within 2x, cells; incomplete: cells, exact
        if not t["complete"]:
            a[3] += 1
            a[4] += int(pk == t["k"])
            continue
        a[0] += int(pk == t["k"])
        a[1] += int(0.5 <= t["k"] / pk <= 2)
        a[2] += 1
    L.append("## Agreement with the paper\n")
    L.append("Complete cells only (every k <= p with every placement). Incomplete cells (some k or placements "
             "not run yet) are counted apart: their target is the best of what ran, so it can still change.\n")
    L.append("| machine | cells | exact | within 2x | incomplete cells (exact so far) |")
    L.append("|---|---|---|---|---|")

    def pct(x, n):
        return "%d (%.0f%%)" % (x, 100.0 * x / n) if n else "-"
    rows_m = [(m, per_m[m]) for m in machines if m in per_m]
    if len(rows_m) > 1:
        rows_m.append(("all", [sum(a[i] for _, a in rows_m) for i in range(5)]))
    for m, a in rows_m:
        L.append("| %s | %d | %s | %s | %s |" % (m, a[2], pct(a[0], a[2]), pct(a[1], a[2]),
                                                "%d (%d)" % (a[3], a[4]) if a[3] else "0"))
    L.append("")
    L.append("![heat map](ktune_heatmap.png)\n")
    L.append("## Tables\n")
    L.append("Each cell: **simulated target k** (paper's k) — O, compression ratio; then `paper-k x` = how much "
             "slower the paper's k is than the best k in our simulation (1.00 when they agree) and `next` = how much "
             "slower the runner-up k is (a small margin means the choice is a near tie).\n")
    for m in machines:
        rows = sorted(p for p in procs_by_machine.get(m, []))
        if not rows:
            continue
        L.append("### %s\n" % m)
        L.append("| p | " + " | ".join("%g MP" % s for s in sizes) + " |")
        L.append("|---|" + "---|" * len(sizes))
        for p in rows:
            cellstr = []
            for s in sizes:
                key = (m, p, s)
                if key not in tg:
                    cellstr.append("—")
                    continue
                t = tg[key]
                pk = ptab.get(m, {}).get(p, {}).get(s)
                st = t["stats"]
                slow = ""
                if pk is not None and pk in cells[key]:
                    slow = ", paper-k x%.2f" % (cells[key][pk]["mean"] / st["mean"])
                nxt = ", next x%.2f" % (1 + t["margin"]) if t["margin"] is not None else ""
                cellstr.append("**%d** (%s) — O %.2f, C %.1f%s%s%s" % (
                    t["k"], pk if pk else "?", st["O_mean"], st["C_mean"], slow, nxt,
                    "" if t["complete"] else " (incomplete)"))
            L.append("| %d | %s |" % (p, " | ".join(cellstr)))
        L.append("")
    L += study.failures_md(out, pts)
    study.write_report(out, L, "ktune.py", args.argv)


def main(argv=None, points_only=False):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="small p rows only (see above)")
    ap.add_argument("--machines", help="comma list (default: all four)")
    ap.add_argument("--procs", help="comma list of p for every machine (default: the paper's rows; quick: 8,16,32)")
    study.max_procs_arg(ap)
    ap.add_argument("--sizes", help="comma list of image sizes in MP (default 4,8,16,32)")
    ap.add_argument("--k", help="comma list of k to try (default 2,4,8,16,32,64,128)")
    ap.add_argument("--seeds", type=int, help="random placements per cell (default 5; quick 2)")
    study.common_args(ap)
    args = ap.parse_args(argv)
    args.raw_argv = sys.argv[1:] if argv is None else list(argv)
    args.argv = study.portable_argv(args.raw_argv)

    name = "ktune-quick" if args.quick else "ktune"
    name = study.engine_name(name, args)
    out = args.out or os.path.join(HERE, "results", name)
    runs = args.runs_dir or os.path.join(HERE, "runs", name)
    study.preflight(args, out, runs)
    ptab = paper.load_tables()
    machines = parse_list(args.machines, str) if args.machines else list(MACHINES)
    for m in machines:
        if m not in ptab:
            ap.error("unknown machine %r (the paper's tables have %s)" % (m, ", ".join(sorted(ptab))))
    sizes = parse_list(args.sizes, float) if args.sizes else list(paper.SIZES_MP)
    sizes = [int(s) if float(s).is_integer() else s for s in sizes]
    kvals = parse_list(args.k) if args.k else list(paper.K_VALUES)
    nseeds = args.seeds or (2 if args.quick else 5)
    seeds = list(range(1, nseeds + 1))
    procs_by_machine = study.procs_of(ap, args, machines, lambda m: [8, 16, 32] if args.quick else ptab[m])

    pts = build_points(machines, procs_by_machine, sizes, kvals, seeds, args.payload)
    pts = study.with_engine(pts, args)  # the keys radixk-sim's records carry (model: + engine)
    if points_only:  # the whole grid's points, for study.redraw_whole_grid
        return pts
    results = os.path.join(out, "results.jsonl")
    recs = study.run(pts, out, runs, args, weight=weight, row=lambda p: "%s p=%d" % (p["machine"], p["procs"]))
    whole = study.redraw_whole_grid(ap, args, main, pts)
    if whole is not None:
        return whole
    if not recs:
        sys.stderr.write("no results yet in %s\n" % results)
        return 1
    cells = aggregate(recs)
    expected = {}
    for m in machines:
        for p in procs_by_machine[m]:
            for s in sizes:
                expected[(m, p, s)] = (paper.k_values_for(p, kvals), nseeds)
    tg = targets(cells, expected)
    write_csvs(out, cells, tg, ptab)
    sizes_all = sorted(set(paper.SIZES_MP) | set(sizes))
    heatmap(os.path.join(out, "ktune_heatmap.png"), [m for m in machines if any(k[0] == m for k in tg)],
            tg, ptab, sizes_all, procs_by_machine)
    report(out, args, pts, machines, procs_by_machine, sizes, seeds, kvals, cells, tg, ptab)
    sys.stderr.write("report: %s\n" % os.path.join(out, "report.md"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
