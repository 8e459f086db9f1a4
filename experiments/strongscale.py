#!/usr/bin/python3
"""Study 5 of the paper: strong scaling with the volume renderer.

One 64 MP image of the volume workload (`--workload volume`: the procedural
supernova-like field cut into p kd blocks, rank r owns block r, the
visibility order comes from the kd tree and the view direction) at three
zoom levels, composited with the paper's settings: k from each machine's
target-k table (`--k auto`) and load balancing by the paper's rule (`--lb
auto`: balance when p <= 512 and L > the machine's threshold). Payload
modeled: no rendering; each rank's bounding box and per-row spans are the
union of the projected convex hulls of its block's 4^3-voxel sub-bricks that
the transfer function may make visible (models/footprint.hpp: each rank
evaluates its block's voxels, about 7 s per simulation at 256^3), so the
messages are those of the visible footprints (about 1.3-1.4x a real
render's bytes at 1 MP, 128^3; the whole block's hull, --footprint-brick 0,
gave about 4x). Rendering is not part of
the time: `total_s` is the composite alone. The image and the volume are
fixed while p grows (strong scaling); per machine we report compositing
time vs p.

Variants:
  --quick   p in {8, 16, 32, 64}, all four machines, 64 MP, zoom 1.0, 1.5,
            2.0 (48 simulations, about 6 minutes with 1 job)
  (full)    each machine's Table 1 rows (p = 8 .. 32K on intrepid and
            jaguar, 8 .. 128 on lens and eureka), same sizes and zooms.
            Many hours above p = 64 (see experiments/README.md, study 1);
            resumable (rerun to continue; --timeout records hopeless points
            as failures and moves on).

Outputs (default experiments/results/strongscale[-quick]/):
  results.jsonl     one record per simulation (resumable)
  points.csv        per (machine, zoom, p): rounds, balanced, L, time,
                    speedup and efficiency vs the smallest p
  strongscale.png   compositing time vs p, log-log, one panel per machine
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
QUICK_PROCS = list(volume.QUICK_PROCS)
ZOOMS = volume.ZOOMS  # the paper's middle level is 1.5; the outer two are ours (models/camera.hpp)


def build_points(machines, procs, sizes, zooms, vol, payload):
    pts = []
    for m in machines:
        for p in procs[m]:
            for mp in sizes:
                for z in zooms:
                    pts.append(volume.point(m, p, megapixels=mp, zoom=z, volume=vol, payload=payload))
    return pts


def weight(pt):
    p = pt["procs"]
    return 1.0 + p * math.sqrt(p) / 64.0


def rows_of(recs):
    rows = []
    for pt, rec in recs:
        r = rec["records"][0]
        rows.append({"machine": pt["machine"], "procs": pt["procs"], "megapixels": pt["megapixels"],
                     "zoom": pt["zoom"], "ks": "x".join(map(str, r["ks"])), "balanced": r.get("balanced"),
                     "L": r.get("L"), "total_s": r["total_s"], "O": r["overlap_O"],
                     "compression": r["compression_ratio"], "bytes_sent": r["bytes_sent"],
                     "messages": r["messages"], "redistribute_max_s": r.get("redistribute_max_s", 0.0)})
    base = {}
    for r in rows:
        k = (r["machine"], r["megapixels"], r["zoom"])
        if k not in base or r["procs"] < base[k]["procs"]:
            base[k] = r
    for r in rows:
        b = base[(r["machine"], r["megapixels"], r["zoom"])]
        r["p0"] = b["procs"]
        r["speedup"] = b["total_s"] / r["total_s"]
        r["efficiency"] = r["speedup"] / (r["procs"] / b["procs"])
    rows.sort(key=lambda r: (r["machine"], r["megapixels"], r["zoom"], r["procs"]))
    return rows


def slope(rr):
    """Least-squares slope of log(time) vs log(p): -1 is ideal strong scaling."""
    if len(rr) < 2:
        return None
    xs = [math.log(r["procs"]) for r in rr]
    ys = [math.log(r["total_s"]) for r in rr]
    mx, my = sum(xs) / len(xs), sum(ys) / len(ys)
    sxx = sum((x - mx) ** 2 for x in xs)
    return sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sxx if sxx > 0 else None


def plot(out, rows, machines):
    plt = study.pyplot()
    from matplotlib.ticker import FormatStrFormatter, NullFormatter
    ms, zooms = study.present(rows, machines)
    marks, cols = study.MARKS, study.COLOURS
    fig, axes = study.machine_figure(plt, ms)
    for ax, m in zip(axes, ms):
        for zi, z in enumerate(zooms):
            rr = sorted((r for r in rows if r["machine"] == m and r["zoom"] == z), key=lambda r: r["procs"])
            if not rr:
                continue
            ax.plot([r["procs"] for r in rr], [1e3 * r["total_s"] for r in rr], marker=marks[zi % 4],
                    color=cols[zi % 4], label="zoom %g" % z)
            for r in rr:
                if r["balanced"]:
                    ax.scatter([r["procs"]], [1e3 * r["total_s"]], s=70, facecolors="none",
                               edgecolors=cols[zi % 4])
            if zi == 0:
                p0, t0 = rr[0]["procs"], 1e3 * rr[0]["total_s"]
                ps = [r["procs"] for r in rr]
                ax.plot(ps, [t0 * p0 / p for p in ps], color="grey", linestyle=":", label="ideal (1/p)")
        ax.set_xscale("log", base=2)
        ax.set_yscale("log")
        ax.yaxis.set_major_formatter(FormatStrFormatter("%g"))
        ax.yaxis.set_minor_formatter(NullFormatter())
        ax.set_xlabel("p (ranks)")
        ax.set_ylabel("compositing time (ms, simulated)")
        ax.set_title(m)
        ax.legend(fontsize=7)
    fig.suptitle("Strong scaling, volume renderer's footprints, 64 MP, --k auto, --lb auto "
                 "(circled: balanced)", fontsize=10)
    fig.savefig(os.path.join(out, "strongscale.png"), dpi=120)
    plt.close(fig)


def write_csv(out, rows):
    cols = ["machine", "megapixels", "zoom", "procs", "ks", "balanced", "L", "total_s", "speedup", "efficiency",
            "O", "compression", "bytes_sent", "messages", "redistribute_max_s"]
    with open(os.path.join(out, "points.csv"), "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(cols)
        for r in rows:
            w.writerow([("%.6g" % r[c]) if isinstance(r[c], float) else r[c] for c in cols])


def report(out, args, pts, rows, machines, procs, sizes, zooms):
    L = []
    subset = any((args.machines, args.procs, args.max_procs, args.sizes, args.zooms))
    L.append("# Strong scaling with the volume renderer (study 5): %s\n" % (
        ("quick variant" + (" (options changed)" if subset else "")) if args.quick
        else ("a subset of the full grid" if subset else "full variant")))
    L.append("Generated by `experiments/strongscale.py %s` on %s.\n" % (" ".join(args.argv),
                                                                      time.strftime("%Y-%m-%d %H:%M")))
    L.append("Setup: radixk-sim `--workload volume` (procedural supernova-like field, %s voxels, kd-partitioned "
             "into p blocks, rank r = block r, visibility order from the kd tree and the default view), %s MP, "
             "zoom %s, `--k auto` (each machine's Table 1; 64 MP uses its 32 MP column), `--lb auto` (the "
             "paper's rule), payload `%s` (modeled: each rank's box and row spans are the union of the projected "
             "convex hulls of its block's 4^3 sub-bricks the transfer function may make visible, no pixels "
             "rendered). Time = radixk's `total_s` (the composite; rendering "
             "is not part of it and not charged). Process counts: %s.\n"
             % (args.volume, ",".join(map(str, sizes)), ", ".join("%g" % z for z in zooms), args.payload,
                "; ".join("%s %s" % (m, ",".join(map(str, procs[m]))) for m in machines)))
    nrec = len(sweep.records_for(pts, os.path.join(out, "results.jsonl")))
    L.append("Simulations: %d of %d successful in `results.jsonl`.\n" % (nrec, len(pts)))
    L += study.invocations_md(out)
    L += study.coverage_md(out, pts)
    L.append("![time vs p](strongscale.png)\n")
    L.append("## Per machine and zoom\n")
    L.append("Slope = least-squares slope of log(time) vs log(p) (-1 = ideal strong scaling, 0 = flat); "
             "efficiency = speedup / (p / p_min).\n")
    L.append("| machine | zoom | p range | time at p_min (ms) | best p | best time (ms) | time at p_max (ms) | "
             "slope | efficiency at p_max |")
    L.append("|---|---|---|---|---|---|---|---|---|")
    for m in machines:
        for z in zooms:
            rr = [r for r in rows if r["machine"] == m and r["zoom"] == z]
            if not rr:
                continue
            best = min(rr, key=lambda r: r["total_s"])
            s = slope(rr)
            L.append("| %s | %g | %d-%d | %.2f | %d | %.2f | %.2f | %s | %.2f |" % (
                m, z, rr[0]["procs"], rr[-1]["procs"], 1e3 * rr[0]["total_s"], best["procs"],
                1e3 * best["total_s"], 1e3 * rr[-1]["total_s"], "%.2f" % s if s is not None else "-",
                rr[-1]["efficiency"]))
    L.append("")
    L.append("## Every point\n")
    L.append("| machine | zoom | p | rounds | L | balanced | time (ms) | speedup | O | compression | "
             "redistribution max (ms) |")
    L.append("|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        L.append("| %s | %g | %d | %s | %s | %s | %.3f | %.2f | %.2f | %.2f | %.2f |" % (
            r["machine"], r["zoom"], r["procs"], r["ks"], "%.3f" % r["L"] if r["L"] is not None else "-",
            "yes" if r["balanced"] else "no", 1e3 * r["total_s"], r["speedup"], r["O"], r["compression"],
            1e3 * r["redistribute_max_s"]))
    L.append("")
    L += study.unpublished_md("64 MP, three zoom levels, k from the tables, balancing by the rule, strong scaling",
                              "times", 5, " for what these results show")
    L += study.failures_md(out, pts)
    study.write_report(out, L, "strongscale.py", args.argv)


def main(argv=None, points_only=False):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="p <= 64 on all four machines (see above)")
    ap.add_argument("--machines", help="comma list (default: all four)")
    ap.add_argument("--procs", help="comma list of p for every machine (default: the paper's rows; quick 8..64)")
    study.max_procs_arg(ap)
    ap.add_argument("--sizes", help="comma list of image sizes in MP (default 64)")
    ap.add_argument("--zooms", help="comma list of zoom levels (default 1.0,1.5,2.0)")
    ap.add_argument("--volume", default=volume.VOLUME,
                    help="procedural volume resolution N or NXxNYxNZ (default %s)" % volume.VOLUME)
    ap.add_argument("--no-reuse", action="store_true",
                    help="simulate every point even if the other volume study (5 or 6) holds the same "
                         "simulation (by default its record is copied, marked reused_from)")
    study.common_args(ap)
    args = ap.parse_args(argv)
    args.raw_argv = sys.argv[1:] if argv is None else list(argv)
    args.argv = study.portable_argv(args.raw_argv)

    name = "strongscale-quick" if args.quick else "strongscale"
    name = study.engine_name(name, args)
    out = args.out or os.path.join(HERE, "results", name)
    runs = args.runs_dir or os.path.join(HERE, "runs", name)
    study.preflight(args, out, runs)
    ptab = paper.load_tables()
    machines = study.parse_list(args.machines, str) if args.machines else list(MACHINES)
    for m in machines:
        if m not in ptab:
            ap.error("unknown machine %r" % m)
    procs = study.procs_of(ap, args, machines, lambda m: QUICK_PROCS if args.quick else ptab[m])
    sizes = [num(s) for s in (study.parse_list(args.sizes, float) if args.sizes else [volume.MEGAPIXELS])]
    zooms = [float(z) for z in (study.parse_list(args.zooms, float) if args.zooms else ZOOMS)]

    pts = build_points(machines, procs, sizes, zooms, args.volume, args.payload)
    pts = study.with_engine(pts, args)  # the keys radixk-sim's records carry (model: + engine)
    if points_only:  # the whole grid's points, for study.redraw_whole_grid
        return pts
    recs = study.run(pts, out, runs, args, weight=weight,
                     row=lambda p: "%s p=%d" % (p["machine"], p["procs"]), reuse=volume.sibling_results(HERE, args.engine))
    whole = study.redraw_whole_grid(ap, args, main, pts)
    if whole is not None:
        return whole
    rows = rows_of(recs)
    if not rows:
        sys.stderr.write("no results yet in %s\n" % out)
        return 1
    write_csv(out, rows)
    plot(out, rows, machines)
    report(out, args, pts, rows, machines, procs, sizes, zooms)
    sys.stderr.write("report: %s\n" % os.path.join(out, "report.md"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
