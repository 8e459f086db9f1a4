#!/usr/bin/python3
"""Study 6 of the paper: Radix-k vs binary swap.

The same frames composited twice: with radixk's Radix-k and `--k auto`
(each machine's target-k table), and with `--algorithm binary-swap` (k = 2
in every round, the same bounding boxes and RLE). The same load-balancing
option in both. Per machine, p and zoom:

  improvement factor = binary-swap total_s / Radix-k total_s
                       (> 1: Radix-k is faster)

Workloads (--workload):
  volume     (default) the paper's: one frame of radixk-sim's volume
             renderer, with study 5's settings (radixk_exp/volume.py:
             procedural 256^3 field, 64 MP, zoom 1.0, 1.5 and 2.0, modeled
             footprints from the visible sub-bricks, --lb auto = the
             paper's rule). One frame per point (no placements); each
             simulation spends about 7 s evaluating the field. L is
             measured over each algorithm's own groups: binary swap's k = 2
             groups give L ~0.2, so the rule never balances it while it
             balances Radix-k at most points (--lb off: the algorithms alone).
  synthetic  the stand-in used before the volume workload existed:
             synthetic checkerboard images at random placements, --lb off
             (the algorithms alone).

Variants, volume:
  --quick   p in {8,16,32,64} on all four machines, 3 zooms (96
            simulations, about 12 minutes with 1 job)
  (full)    every machine's Table 1 rows (p = 8 .. 32K on intrepid and
            jaguar, 8 .. 128 on lens and eureka), 3 zooms. Many hours above
            p = 64; resumable.
Variants, synthetic:
  --quick   4 MP, zoom 1.0 and 1.5, lens and eureka p in {8,16,32,64},
            intrepid p in {8,64,256}, 2 placements, modeled payload
            (88 simulations, a few minutes with 2 jobs)
  (full)    64 MP, zoom 0.5, 1.0 and 1.5, every machine's Table 1 rows
            (p = 8 .. 32K on intrepid and jaguar, 8 .. 128 on lens and
            eureka), 5 placements, modeled payload. Many hours; resumable.

Outputs (default experiments/results/bswap-volume[-quick]/, synthetic:
experiments/results/bswap[-quick]/):
  results.jsonl     one record per simulation (resumable)
  points.csv        per (machine, p, zoom[, seed]): both times and the factor
  summary.csv       per (machine, p, zoom): geometric mean factor, min, max
  bswap_factor.png  factor vs p, log-log, one panel per machine
  report.md
"""

import argparse
import csv
import math
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

from radixk_exp import paper, study, sweep, volume  # noqa: E402
from radixk_exp.study import num  # noqa: E402

MACHINES = ("intrepid", "jaguar", "lens", "eureka")
QUICK_PROCS = {"lens": [8, 16, 32, 64], "eureka": [8, 16, 32, 64], "intrepid": [8, 64, 256]}


def build_points(machines, procs, sizes, zooms, seeds, payload, lb):
    pts = []
    for m in machines:
        for p in procs[m]:
            for mp in sizes:
                for z in zooms:
                    for s in seeds:
                        base = {"machine": m, "procs": p, "megapixels": mp, "lb": lb, "seed": s, "zoom": z,
                                "payload": payload}
                        pts.append(dict(base, k="auto"))
                        pts.append(dict(base, algorithm="binary-swap"))
    return pts


def build_volume_points(machines, procs, sizes, zooms, vol, payload, lb):
    """Study 5's volume points (radixk_exp.volume), each with its binary-swap twin."""
    pts = []
    for m in machines:
        for p in procs[m]:
            for mp in sizes:
                for z in zooms:
                    rk = volume.point(m, p, megapixels=mp, zoom=z, volume=vol, payload=payload, lb=lb)
                    bs = dict(rk, algorithm="binary-swap")
                    del bs["k"]
                    pts += [rk, bs]
    return pts


def algo(pt):
    return pt.get("algorithm", "radixk")


def weight(pt):
    p = pt["procs"]
    w = 1.0 + (p * math.sqrt(p) / 64.0 if algo(pt) == "radixk" else p / 64.0)
    return w + (6.0 if pt.get("workload") == "volume" else 0.0)  # the field evaluation


def rows_of(recs):
    d = {}
    for pt, rec in recs:
        key = (pt["machine"], pt["procs"], pt["megapixels"], pt["zoom"], pt.get("seed", ""))
        d.setdefault(key, {})[algo(pt)] = rec["records"][0]
    rows = []
    for key in sorted(d):
        x = d[key]
        if "radixk" not in x or "binary-swap" not in x:
            continue
        rk, bs = x["radixk"], x["binary-swap"]
        rows.append({"machine": key[0], "procs": key[1], "megapixels": key[2], "zoom": key[3], "seed": key[4],
                     "radixk_s": rk["total_s"], "bswap_s": bs["total_s"],
                     "factor": bs["total_s"] / rk["total_s"], "radixk_ks": "x".join(map(str, rk["ks"])),
                     "bswap_rounds": len(bs["ks"]), "radixk_O": rk["overlap_O"], "bswap_O": bs["overlap_O"],
                     "radixk_C": rk["compression_ratio"], "bswap_C": bs["compression_ratio"],
                     "radixk_L": rk.get("L"), "bswap_L": bs.get("L"), "radixk_balanced": bool(rk.get("balanced")),
                     "bswap_balanced": bool(bs.get("balanced")), "radixk_bytes": rk.get("bytes_sent"),
                     "bswap_bytes": bs.get("bytes_sent")})
    return rows


def gmean(xs):
    return math.exp(sum(math.log(x) for x in xs) / len(xs))


def group(rows):
    g = {}
    for r in rows:
        g.setdefault((r["machine"], r["procs"], r["zoom"]), []).append(r)
    return g


def plot(out, rows, machines, workload, lb):
    plt = study.pyplot()
    from matplotlib.ticker import FixedLocator, FormatStrFormatter, NullLocator
    ms, zooms = study.present(rows, machines)
    marks, cols = study.MARKS, study.COLOURS
    fig, axes = study.machine_figure(plt, ms)
    for ax, m in zip(axes, ms):
        for zi, z in enumerate(zooms):
            rr = [r for r in rows if r["machine"] == m and r["zoom"] == z]
            if workload != "volume":  # volume: one frame per point, no placements to scatter
                ax.scatter([r["procs"] * (1 + 0.04 * (zi - 0.5)) for r in rr], [r["factor"] for r in rr],
                           marker=marks[zi % 4], color=cols[zi % 4], alpha=0.45, s=16)
            ps = sorted({r["procs"] for r in rr})
            ax.plot(ps, [gmean([r["factor"] for r in rr if r["procs"] == p]) for p in ps], marker=marks[zi % 4],
                    color=cols[zi % 4], label=("zoom %g" if workload == "volume" else "zoom %g (geo. mean)") % z)
        ax.axhline(1.0, color="black", linewidth=0.8, linestyle="--")
        ax.set_xscale("log", base=2)
        ax.set_yscale("log")
        ax.yaxis.set_major_formatter(FormatStrFormatter("%g"))
        ax.yaxis.set_minor_formatter(FormatStrFormatter("%.2g"))
        if workload == "volume":  # labelled ticks also inside a decade
            ax.yaxis.set_major_locator(FixedLocator([0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1, 1.25, 1.5, 2, 2.5, 3,
                                                     4, 5, 6, 8, 10, 15, 20]))
            ax.yaxis.set_minor_locator(NullLocator())
        ax.set_xlabel("p (ranks)")
        ax.set_ylabel("binary swap time / Radix-k time")
        ax.set_title(m)
        ax.legend(fontsize=7)
    if workload == "volume":
        fig.suptitle("Radix-k (--k auto) vs binary swap, volume renderer's footprints, --lb %s (> 1: Radix-k faster)"
                     % lb, fontsize=10)
    else:
        fig.suptitle("Radix-k (--k auto) vs binary swap, synthetic images (> 1: Radix-k faster); dots = placements",
                     fontsize=10)
    fig.savefig(os.path.join(out, "bswap_factor.png"), dpi=120)
    plt.close(fig)


def write_csvs(out, rows, workload):
    cols = ["machine", "procs", "megapixels", "zoom", "seed", "radixk_ks", "radixk_s", "bswap_s", "factor",
            "radixk_O", "bswap_O", "radixk_C", "bswap_C"]
    if workload == "volume":  # one frame per point: no seed; balancing is on by the rule
        cols = [c for c in cols if c != "seed"] + ["radixk_L", "bswap_L", "radixk_balanced", "bswap_balanced", "radixk_bytes",
                                                   "bswap_bytes"]
    with open(os.path.join(out, "points.csv"), "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(cols)
        for r in rows:
            w.writerow([("%.6g" % r[c]) if isinstance(r[c], float) else r[c] for c in cols])
    with open(os.path.join(out, "summary.csv"), "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["machine", "procs", "zoom", "radixk_ks", "placements", "gmean_factor", "min_factor",
                    "max_factor", "mean_radixk_s", "mean_bswap_s"])
        for (m, p, z), g in sorted(group(rows).items()):
            w.writerow([m, p, z, g[0]["radixk_ks"], len(g), "%.4f" % gmean([r["factor"] for r in g]),
                        "%.4f" % min(r["factor"] for r in g), "%.4f" % max(r["factor"] for r in g),
                        "%.6g" % (sum(r["radixk_s"] for r in g) / len(g)),
                        "%.6g" % (sum(r["bswap_s"] for r in g) / len(g))])


def report(out, args, pts, rows, machines, procs, sizes, zooms, seeds):
    L = []
    vol = args.workload == "volume"
    subset = any((args.machines, args.procs, args.max_procs, args.sizes, args.zooms, args.seeds, args.volume))
    L.append("# Radix-k vs binary swap (study 6): %s\n" % (
        ("quick variant" + (" (options changed)" if subset else "")) if args.quick
        else ("a subset of the full grid" if subset else "full variant")))
    L.append("Generated by `experiments/bswap.py %s` on %s.\n" % (" ".join(args.argv),
                                                                time.strftime("%Y-%m-%d %H:%M")))
    if vol:
        L.append("Setup: %s, %s MP, zoom %s, load balancing `%s` in both (`auto`: the paper's rule, balance when "
                 "p <= 512 and L > the machine's threshold; L is measured over each algorithm's own round groups, "
                 "so binary swap's k = 2 groups give a lower L and it may stay unbalanced where Radix-k balances; "
                 "`--lb off` compares the algorithms alone). Radix-k: `--k auto` (each machine's Table 1; 64 MP uses its 32 MP column). Binary swap: "
                 "`--algorithm binary-swap` (k = 2 in every round, same bounding boxes and RLE). Factor = "
                 "binary-swap `total_s` / Radix-k `total_s` (> 1: Radix-k faster); `total_s` is the composite "
                 "alone (rendering is not charged). Process counts: %s.\n"
                 % (volume.setup_md(args.volume or volume.VOLUME), ",".join(map(str, sizes)),
                    ", ".join("%g" % z for z in zooms), args.lb,
                    "; ".join("%s %s" % (m, ",".join(map(str, procs[m]))) for m in machines)))
    else:
        L.append("Setup: radixk-sim **synthetic** workload (the paper used its volume renderer's images at 64 MP; "
             "this is the stand-in used before radixk-sim had one; the default is now `--workload volume`), "
             "%s MP, zoom %s, "
             "placements (seeds) %s, payload `%s`, load balancing `%s` in both. Radix-k: `--k auto` (each "
             "machine's target-k table). Binary swap: `--algorithm binary-swap` (k = 2 in every round, same "
             "bounding boxes and RLE). Factor = binary-swap `total_s` / Radix-k `total_s` (> 1: Radix-k "
             "faster). Process counts: %s.\n"
             % (",".join(map(str, sizes)), ", ".join("%g" % z for z in zooms), ",".join(map(str, seeds)),
                args.payload, args.lb, "; ".join("%s %s" % (m, ",".join(map(str, procs[m]))) for m in machines)))
    nrec = len(sweep.records_for(pts, os.path.join(out, "results.jsonl")))
    L.append("Simulations: %d of %d successful in `results.jsonl`; %d complete pairs.\n"
             % (nrec, len(pts), len(rows)))
    L += study.invocations_md(out)
    L += study.coverage_md(out, pts)
    L.append("## Per machine\n")
    L.append("| machine | pairs | Radix-k faster | geo. mean factor | min | max |")
    L.append("|---|---|---|---|---|---|")
    for m in machines:
        rr = [r for r in rows if r["machine"] == m]
        if rr:
            f = [r["factor"] for r in rr]
            L.append("| %s | %d | %d | %.3f | %.3f | %.3f |" % (m, len(rr), sum(x > 1 for x in f), gmean(f),
                                                             min(f), max(f)))
    L.append("")
    L.append("![factor vs p](bswap_factor.png)\n")
    if vol:
        zs = sorted({r["zoom"] for r in rows})
        L.append("## Factor per machine, p and zoom\n")
        L.append("| machine | p | Radix-k rounds | " + " | ".join("zoom %g" % z for z in zs) + " |")
        L.append("|---|---|---|" + "---|" * len(zs))
        byk = {(r["machine"], r["procs"], r["zoom"]): r for r in rows}
        for m in machines:
            for p in procs[m]:
                cells = [byk.get((m, p, z)) for z in zs]
                if not any(cells):
                    continue
                ks = next(c for c in cells if c)["radixk_ks"]
                L.append("| %s | %d | %s | %s |" % (m, p, ks, " | ".join(
                    "%.2f" % c["factor"] if c else "-" for c in cells)))
        L.append("")
        L.append("## Every point\n")
        L.append("| machine | p | Radix-k rounds | zoom | L (rk / bs) | balanced (rk / bs) | factor | Radix-k (ms) | "
                 "binary swap (ms) | MB sent (rk / bs) | O radix-k / bswap |")
        L.append("|---|---|---|---|---|---|---|---|---|---|---|")
        for r in sorted(rows, key=lambda r: (machines.index(r["machine"]), r["procs"], r["zoom"])):
            L.append("| %s | %d | %s | %g | %s / %s | %s / %s | %.3f | %.2f | %.2f | %s / %s | %.2f / %.2f |" % (
                r["machine"], r["procs"], r["radixk_ks"], r["zoom"],
                "%.3f" % r["radixk_L"] if r["radixk_L"] is not None else "-",
                "%.3f" % r["bswap_L"] if r["bswap_L"] is not None else "-", "yes" if r["radixk_balanced"] else "no",
                "yes" if r["bswap_balanced"] else "no", r["factor"], 1e3 * r["radixk_s"], 1e3 * r["bswap_s"],
                "%.1f" % (r["radixk_bytes"] / 1e6) if r["radixk_bytes"] is not None else "-",
                "%.1f" % (r["bswap_bytes"] / 1e6) if r["bswap_bytes"] is not None else "-",
                r["radixk_O"], r["bswap_O"]))
        L.append("")
        L += study.unpublished_md("k = 2 with the same RLE, 64 MP, three zoom levels, all machines", "factors", 6)
        L += study.failures_md(out, pts)
        study.write_report(out, L, "bswap.py", args.argv)
        return
    L.append("## Per machine, p and zoom\n")
    L.append("| machine | p | Radix-k rounds | zoom | factor geo. mean (min-max) | Radix-k (ms) | binary swap (ms) | "
             "O radix-k / bswap |")
    L.append("|---|---|---|---|---|---|---|---|")
    for (m, p, z), g in sorted(group(rows).items(), key=lambda kv: (machines.index(kv[0][0]), kv[0][1], kv[0][2])):
        f = [r["factor"] for r in g]
        L.append("| %s | %d | %s | %g | %.3f (%.3f-%.3f) | %.2f | %.2f | %.2f / %.2f |" % (
            m, p, g[0]["radixk_ks"], z, gmean(f), min(f), max(f), 1e3 * sum(r["radixk_s"] for r in g) / len(g),
            1e3 * sum(r["bswap_s"] for r in g) / len(g), sum(r["radixk_O"] for r in g) / len(g),
            sum(r["bswap_O"] for r in g) / len(g)))
    L.append("")
    L += study.failures_md(out, pts)
    study.write_report(out, L, "bswap.py", args.argv)


def main(argv=None, points_only=False):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="small grid (see above)")
    ap.add_argument("--workload", default="volume", choices=("volume", "synthetic"),
                    help="volume (default: study 5's volume frames) or synthetic (random checkerboard images)")
    ap.add_argument("--machines", help="comma list (default: all four; synthetic quick: lens, eureka, intrepid)")
    ap.add_argument("--procs", help="comma list of p for every machine (default: the paper's rows; volume quick "
                    "8..64)")
    study.max_procs_arg(ap)
    ap.add_argument("--sizes", help="comma list of image sizes in MP (default 64; synthetic quick 4)")
    ap.add_argument("--zooms", help="comma list of zoom levels (volume: default 1.0,1.5,2.0; synthetic: default "
                    "0.5,1.0,1.5, quick 1.0,1.5)")
    ap.add_argument("--seeds", type=int, help="synthetic only: random placements per point (default 5; quick 2)")
    ap.add_argument("--volume", help="volume only: procedural volume resolution N or NXxNYxNZ (default %s)"
                    % volume.VOLUME)
    ap.add_argument("--lb", choices=("off", "on", "auto"),
                    help="load balancing in both algorithms (default: volume %s as study 5, synthetic off)"
                    % volume.LB)
    ap.add_argument("--no-reuse", action="store_true",
                    help="simulate every point even if the other volume study (5 or 6) holds the same "
                         "simulation (by default its record is copied, marked reused_from)")
    study.common_args(ap)
    args = ap.parse_args(argv)
    args.raw_argv = sys.argv[1:] if argv is None else list(argv)
    args.argv = study.portable_argv(args.raw_argv)

    vol = args.workload == "volume"
    if vol and args.seeds:
        ap.error("--seeds is for --workload synthetic (a volume point is one frame)")
    if not vol and args.volume:
        ap.error("--volume is for --workload volume")
    if args.lb is None:
        args.lb = volume.LB if vol else "off"
    name = ("bswap-volume" if vol else "bswap") + ("-quick" if args.quick else "")
    name = study.engine_name(name, args)
    out = args.out or os.path.join(HERE, "results", name)
    runs = args.runs_dir or os.path.join(HERE, "runs", name)
    study.preflight(args, out, runs)
    ptab = paper.load_tables()
    if args.machines:
        machines = study.parse_list(args.machines, str)
    else:
        machines = ["lens", "eureka", "intrepid"] if args.quick and not vol else list(MACHINES)
    for m in machines:
        if m not in ptab:
            ap.error("unknown machine %r" % m)
    procs = study.procs_of(ap, args, machines,
                           lambda m: (volume.QUICK_PROCS if vol else QUICK_PROCS.get(m, [8, 16, 32, 64]))
                           if args.quick else ptab[m])
    if vol:
        sizes = [num(s) for s in (study.parse_list(args.sizes, float) if args.sizes else [volume.MEGAPIXELS])]
        zooms = [float(z) for z in (study.parse_list(args.zooms, float) if args.zooms else volume.ZOOMS)]
        seeds = []
        pts = build_volume_points(machines, procs, sizes, zooms, args.volume or volume.VOLUME, args.payload,
                                  args.lb)
    else:
        sizes = [num(s) for s in (study.parse_list(args.sizes, float) if args.sizes
                                  else [4 if args.quick else 64])]
        zooms = [float(z) for z in (study.parse_list(args.zooms, float) if args.zooms
                                    else ([1.0, 1.5] if args.quick else [0.5, 1.0, 1.5]))]
        seeds = list(range(1, (args.seeds or (2 if args.quick else 5)) + 1))
        pts = build_points(machines, procs, sizes, zooms, seeds, args.payload, args.lb)
    pts = study.with_engine(pts, args)  # the keys radixk-sim's records carry (model: + engine)
    if points_only:  # the whole grid's points, for study.redraw_whole_grid
        return pts
    recs = study.run(pts, out, runs, args, weight=weight,
                     row=lambda p: "%s p=%d" % (p["machine"], p["procs"]),
                     reuse=volume.sibling_results(HERE, args.engine) if vol else ())
    whole = study.redraw_whole_grid(ap, args, main, pts)
    if whole is not None:
        return whole
    rows = rows_of(recs)
    if not rows:
        sys.stderr.write("no complete pairs yet in %s\n" % out)
        return 1
    write_csvs(out, rows, args.workload)
    plot(out, rows, machines, args.workload, args.lb)
    report(out, args, pts, rows, machines, procs, sizes, zooms, seeds)
    sys.stderr.write("report: %s\n" % os.path.join(out, "report.md"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
