#!/usr/bin/python3
"""Study 3 of the paper: load balancing.

Synthetic images (zoom 1.0 and 0.5), several random box placements
(--seed), target k from each machine's table (--k auto), every machine and
p: each point runs three times, --lb off, --lb on (forced) and, the third
arm, --lb off --interlace rows:B (image interlacing, IceT's answer to the
same imbalance; --interlace-block B, default 1; 0 drops the arm). Per point:

  improvement factor = total_s with --lb off / total_s with --lb on
                       (> 1: balancing wins)
  interlace factor   = total_s with --lb off / total_s with interlacing
                       (> 1: interlacing wins); on_s / il_s > 1: interlacing
                       beats balancing
  L                  = the load measure radixk computes before deciding to
                       balance (null in --lb off runs, which skip it; we take
                       L from the --lb on run of the same point)
  L_il               = L of the interlaced frame (the interlacing run
                       measures it: what interlacing does to the load)

The off and on points keep their keys (committed results stay valid); the
interlacing points carry an extra key, interlace.

Per machine we fit the threshold on L that best separates wins from losses
(balance iff L > t, fewest misclassified points) and compare it with the
paper's rule: balance when p <= 512 and L > 0.5 (0.8 on eureka).

Variants:
  --quick   4 MP, lens and eureka p in {8,16,32}, intrepid p in {8,64},
            2 placements, modeled payload (64 simulations, ~1-2 min)
  (full)    32 MP, every machine's Table 1 rows (p = 8 .. 32K on intrepid
            and jaguar, 8 .. 128 on lens and eureka), 5 placements, modeled
            payload. Many hours; resumable (rerun to continue; --timeout
            records hopeless points as failures and moves on).

Outputs (default experiments/results/loadbalance[-quick]/):
  results.jsonl         one record per simulation (resumable)
  points.csv            per (machine, p, zoom, seed): L, off/on times, factor
  thresholds.csv        per machine: fitted threshold, errors, paper rule's errors
  loadbalance_factor.png  factor vs p, log-log, one panel per machine
  loadbalance_L.png     factor vs L, with fitted and paper thresholds
  loadbalance_arms.png  balancing and interlacing factors vs p (third arm)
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

from radixk_exp import paper, study, sweep  # noqa: E402
from radixk_exp.study import num  # noqa: E402

MACHINES = ("intrepid", "jaguar", "lens", "eureka")
QUICK_PROCS = {"lens": [8, 16, 32], "eureka": [8, 16, 32], "intrepid": [8, 64]}
PAPER_T = {"eureka": 0.8}  # else 0.5
PAPER_PMAX = 512


def paper_threshold(m):
    return PAPER_T.get(m, 0.5)


def build_points(machines, procs, sizes, zooms, seeds, payload, interlace_block=0):
    pts = []
    for m in machines:
        for p in procs[m]:
            for mp in sizes:
                for z in zooms:
                    for s in seeds:
                        for lb in ("off", "on"):
                            pts.append({"machine": m, "procs": p, "megapixels": mp, "k": "auto", "lb": lb,
                                        "seed": s, "zoom": z, "payload": payload})
                        if interlace_block > 0:
                            pts.append({"machine": m, "procs": p, "megapixels": mp, "k": "auto", "lb": "off",
                                        "interlace": "rows:%d" % interlace_block, "seed": s, "zoom": z,
                                        "payload": payload})
    return pts


def arm(pt):
    """off, on, or il (interlacing, lb off)."""
    return "il" if pt.get("interlace") else pt["lb"]


def weight(pt):
    return 1.0 + pt["procs"] * math.sqrt(pt["procs"]) / 64.0


def pair_up(recs):
    """{(m, p, mp, zoom, seed): {"off": rec, "on": rec}}."""
    d = {}
    for pt, rec in recs:
        key = (pt["machine"], pt["procs"], pt["megapixels"], pt["zoom"], pt["seed"])
        d.setdefault(key, {})[arm(pt)] = rec["records"][0]
    return d


def rows_of(pairs):
    rows = []
    for key in sorted(pairs):
        d = pairs[key]
        if "off" not in d or "on" not in d:
            continue
        off, on = d["off"], d["on"]
        L = off.get("L") if off.get("L") is not None else on.get("L")
        src = "off" if off.get("L") is not None else "on"
        f = off["total_s"] / on["total_s"]
        m, p = key[0], key[1]
        rule = p <= PAPER_PMAX and L is not None and L > paper_threshold(m)
        rows.append({"machine": m, "procs": p, "megapixels": key[2], "zoom": key[3], "seed": key[4],
                     "L": L, "L_from": src, "off_s": off["total_s"], "on_s": on["total_s"], "factor": f,
                     "win": f > 1.0, "paper_rule_balances": rule, "balanced_on": on.get("balanced"),
                     "ks": "x".join(map(str, on["ks"])), "redistribute_max_s": on.get("redistribute_max_s", 0.0)})
        il = d.get("il")
        rows[-1].update({"il_s": il["total_s"] if il else None, "L_il": il.get("L") if il else None,
                         "factor_il": off["total_s"] / il["total_s"] if il else None,
                         "on_over_il": on["total_s"] / il["total_s"] if il else None,
                         "il_restore_max_s": il["restore_max_s"] if il else None,
                         "il_permute_max_s": il.get("interlace_max_s") if il else None,
                         "il_restore_bytes": il.get("restore_bytes") if il else None})
    return rows


def fit_threshold(rows):
    """Threshold t (balance iff L > t) with the fewest misclassified points.
    Returns (errors, lo, hi): every t in (lo, hi) is equally good; the
    interval nearest the middle of the L range is kept among ties."""
    Ls = sorted({r["L"] for r in rows if r["L"] is not None})
    if not Ls:
        return None
    cuts = [Ls[0] - 1e-9] + [(a + b) / 2 for a, b in zip(Ls, Ls[1:])] + [Ls[-1] + 1e-9]
    bounds = [-math.inf] + Ls + [math.inf]
    best = None
    for i, t in enumerate(cuts):
        err = sum(1 for r in rows if r["L"] is not None and ((r["L"] > t) != r["win"]))
        lo, hi = bounds[i], bounds[i + 1]
        if best is None or err < best[0]:
            best = (err, lo, hi, t)
    return best


def rule_errors(rows, t, pmax=PAPER_PMAX):
    return sum(1 for r in rows if (r["procs"] <= pmax and r["L"] > t) != r["win"])


def time_ratio(rows, decide):
    """Sum of times with a policy / sum of times with balancing never used."""
    off = sum(r["off_s"] for r in rows)
    pol = sum(r["on_s"] if decide(r) else r["off_s"] for r in rows)
    return pol / off


def plain_y(ax):
    from matplotlib.ticker import FormatStrFormatter
    ax.yaxis.set_major_formatter(FormatStrFormatter("%g"))
    ax.yaxis.set_minor_formatter(FormatStrFormatter("%.2g"))


def plots(out, rows, machines):
    plt = study.pyplot()
    ms, zooms = study.present(rows, machines)
    marks, cols = study.MARKS, study.COLOURS
    # factor vs p
    fig, axes = study.machine_figure(plt, ms)
    for ax, m in zip(axes, ms):
        for zi, z in enumerate(zooms):
            rr = [r for r in rows if r["machine"] == m and r["zoom"] == z]
            ax.scatter([r["procs"] * (1 + 0.04 * (zi - 0.5)) for r in rr], [r["factor"] for r in rr],
                       marker=marks[zi % 4], color=cols[zi % 4], alpha=0.5, s=18)
            ps = sorted({r["procs"] for r in rr})
            gm = [math.exp(sum(math.log(r["factor"]) for r in rr if r["procs"] == p) /
                           len([r for r in rr if r["procs"] == p])) for p in ps]
            ax.plot(ps, gm, marker=marks[zi % 4], color=cols[zi % 4], label="zoom %g (geo. mean)" % z)
        ax.axhline(1.0, color="black", linewidth=0.8, linestyle="--")
        ax.set_xscale("log", base=2)
        ax.set_yscale("log")
        plain_y(ax)
        ax.set_xlabel("p (ranks)")
        ax.set_ylabel("time off / time on")
        ax.set_title(m)
        ax.legend(fontsize=7)
    fig.suptitle("Load balancing improvement factor (> 1: balancing wins); dots = placements", fontsize=10)
    fig.savefig(os.path.join(out, "loadbalance_factor.png"), dpi=120)
    plt.close(fig)
    # factor vs L
    fig, axes = study.machine_figure(plt, ms)
    for ax, m in zip(axes, ms):
        rr = [r for r in rows if r["machine"] == m]
        for zi, z in enumerate(zooms):
            q = [r for r in rr if r["zoom"] == z]
            ax.scatter([r["L"] for r in q], [r["factor"] for r in q], marker=marks[zi % 4], color=cols[zi % 4],
                       s=20, alpha=0.7, label="zoom %g" % z)
        fit = fit_threshold(rr)
        if fit:
            ax.axvline(fit[3], color="green", linestyle="-", linewidth=1, label="fitted t = %.2f" % fit[3])
        ax.axvline(paper_threshold(m), color="gray", linestyle=":", linewidth=1.2,
                   label="paper t = %.1f" % paper_threshold(m))
        ax.axhline(1.0, color="black", linewidth=0.8, linestyle="--")
        ax.set_yscale("log")
        plain_y(ax)
        ax.set_xlabel("L")
        ax.set_ylabel("time off / time on")
        ax.set_title(m)
        ax.legend(fontsize=7)
    fig.suptitle("Improvement factor vs L", fontsize=10)
    fig.savefig(os.path.join(out, "loadbalance_L.png"), dpi=120)
    plt.close(fig)
    arms_plot(plt, out, rows, ms, zooms)


def geo(xs):
    return math.exp(sum(math.log(x) for x in xs) / len(xs))


def arms_plot(plt, out, rows, ms, zooms):
    """Third arm: geometric-mean factor vs p of balancing (solid) and
    interlacing (dashed), per machine and zoom."""
    rows = [r for r in rows if r.get("factor_il") is not None]
    ms = [m for m in ms if any(r["machine"] == m for r in rows)]
    if not ms:
        return
    marks, cols = study.MARKS, study.COLOURS
    fig, axes = study.machine_figure(plt, ms)
    for ax, m in zip(axes, ms):
        for zi, z in enumerate(zooms):
            rr = [r for r in rows if r["machine"] == m and r["zoom"] == z]
            ps = sorted({r["procs"] for r in rr})
            if not ps:
                continue
            for key, style, name in (("factor", "-", "balancing"), ("factor_il", "--", "interlacing")):
                gm = [geo([r[key] for r in rr if r["procs"] == p]) for p in ps]
                ax.plot(ps, gm, linestyle=style, marker=marks[zi % 4], color=cols[zi % 4],
                        label="%s, zoom %g" % (name, z))
        ax.axhline(1.0, color="black", linewidth=0.8, linestyle=":")
        ax.set_xscale("log", base=2)
        ax.set_yscale("log")
        plain_y(ax)
        ax.set_xlabel("p (ranks)")
        ax.set_ylabel("time off / time with the arm")
        ax.set_title(m)
        ax.legend(fontsize=7)
    fig.suptitle("Balancing (solid) vs interlacing (dashed); > 1: beats neither", fontsize=10)
    fig.savefig(os.path.join(out, "loadbalance_arms.png"), dpi=120)
    plt.close(fig)


def write_csvs(out, rows, fits):
    cols = ["machine", "procs", "megapixels", "zoom", "seed", "L", "L_from", "off_s", "on_s", "factor", "win",
            "paper_rule_balances", "balanced_on", "ks", "redistribute_max_s",
            "il_s", "L_il", "factor_il", "on_over_il", "il_restore_max_s", "il_permute_max_s", "il_restore_bytes"]
    with open(os.path.join(out, "points.csv"), "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(cols)
        for r in rows:
            w.writerow([("%.6g" % r[c]) if isinstance(r[c], float) else ("" if r.get(c) is None else r[c])
                        for c in cols])
    with open(os.path.join(out, "thresholds.csv"), "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["machine", "points", "wins", "fitted_t", "fitted_lo", "fitted_hi", "fitted_errors",
                    "paper_t", "paper_rule_errors", "time_paper_rule_vs_off", "time_fitted_vs_off",
                    "time_best_vs_off"])
        for m, d in fits.items():
            w.writerow([m, d["n"], d["wins"], "%.4f" % d["t"], "%.4f" % d["lo"], "%.4f" % d["hi"], d["err"],
                        d["paper_t"], d["paper_err"], "%.4f" % d["time_rule"], "%.4f" % d["time_fit"],
                        "%.4f" % d["time_best"]])


def report(out, args, pts, rows, fits, machines, procs, sizes, zooms, seeds):
    L = []
    subset = any((args.machines, args.procs, args.max_procs, args.sizes, args.zooms, args.seeds))
    L.append("# Load balancing (study 3): %s\n" % (
        ("quick variant" + (" (options changed)" if subset else "")) if args.quick
        else ("a subset of the full grid" if subset else "full variant")))
    L.append("Generated by `experiments/loadbalance.py %s` on %s.\n" % (" ".join(args.argv),
                                                                      time.strftime("%Y-%m-%d %H:%M")))
    L.append("Setup: radixk-sim synthetic workload, %s MP, zoom %s, placements (seeds) %s, `--k auto` (each "
             "machine's target-k table), payload `%s`. Every point runs with `--lb off` and `--lb on` "
             "(balancing forced)%s. Factor = `total_s` off / `total_s` on (> 1: balancing wins). L is null in "
             "the `--lb off` runs (radixk does not measure it when balancing cannot be used), so L comes from "
             "the `--lb on` run of the same point (same image, same boxes). Process counts: %s.\n"
             % (",".join(map(str, sizes)), ", ".join(map(str, zooms)), ",".join(map(str, seeds)), args.payload,
                (" and with `--lb off --interlace rows:%d` (the third arm)" % args.interlace_block)
                if args.interlace_block > 0 else "",
                "; ".join("%s %s" % (m, ",".join(map(str, procs[m]))) for m in machines)))
    nrec = len(sweep.records_for(pts, os.path.join(out, "results.jsonl")))
    L.append("Simulations: %d of %d successful in `results.jsonl`; %d complete off/on pairs.\n"
             % (nrec, len(pts), len(rows)))
    L += study.invocations_md(out)
    L += study.coverage_md(out, pts)
    L.append("## Thresholds on L per machine\n")
    L.append("Fitted: balance iff L > t, t chosen to misclassify the fewest points (any t in (lo, hi) does "
             "equally well; t is the midpoint shown). Paper: balance iff p <= 512 and L > 0.5 (0.8 on eureka). "
             "Time columns: sum over the points of the frame times with that policy, divided by the sum with "
             "balancing never used (< 1 = the policy saves time; `best` = the oracle that picks the faster "
             "of off/on at every point).\n")
    L.append("| machine | points | wins | L range | fitted t (interval) | errors | paper t | paper rule errors | "
             "time: paper rule | fitted | best |")
    L.append("|---|---|---|---|---|---|---|---|---|---|---|")
    for m, d in fits.items():
        if d["lo"] == -math.inf:
            ft = "any t < %.2f (always balance)" % d["hi"]
        elif d["hi"] == math.inf:
            ft = "any t >= %.2f (never balance)" % d["lo"]
        else:
            ft = "%.2f (%.2f, %.2f)" % (d["t"], d["lo"], d["hi"])
        L.append("| %s | %d | %d | %.2f-%.2f | %s | %d | %.1f | %d | %.3f | %.3f | %.3f |" % (
            m, d["n"], d["wins"], d["Lmin"], d["Lmax"], ft, d["err"], d["paper_t"], d["paper_err"],
            d["time_rule"], d["time_fit"], d["time_best"]))
    L.append("")
    L.append("![factor vs p](loadbalance_factor.png)\n")
    L.append("![factor vs L](loadbalance_L.png)\n")
    L.append("## Per machine, p and zoom\n")
    L.append("Geometric mean of the factor over the placements (min-max), mean L, wins / placements.\n")
    L.append("| machine | p | k rounds | zoom | factor (min-max) | L (min-max) | wins | mean off (ms) | "
             "mean on (ms) |")
    L.append("|---|---|---|---|---|---|---|---|---|")
    groups = {}
    for r in rows:
        groups.setdefault((r["machine"], r["procs"], r["zoom"]), []).append(r)
    for (m, p, z) in sorted(groups, key=lambda k: (machines.index(k[0]), k[1], k[2])):
        g = groups[(m, p, z)]
        gm = math.exp(sum(math.log(r["factor"]) for r in g) / len(g))
        Ls = [r["L"] for r in g]
        L.append("| %s | %d | %s | %g | %.3f (%.3f-%.3f) | %.2f (%.2f-%.2f) | %d/%d | %.2f | %.2f |" % (
            m, p, g[0]["ks"], z, gm, min(r["factor"] for r in g), max(r["factor"] for r in g),
            sum(Ls) / len(Ls), min(Ls), max(Ls), sum(r["win"] for r in g), len(g),
            1e3 * sum(r["off_s"] for r in g) / len(g), 1e3 * sum(r["on_s"] for r in g) / len(g)))
    L.append("")
    L += interlace_md(rows, machines, args)
    L += study.failures_md(out, pts)
    study.write_report(out, L, "loadbalance.py", args.argv)


def interlace_md(rows, machines, args):
    """The third arm: balancing vs interlacing vs neither."""
    rr = [r for r in rows if r.get("factor_il") is not None]
    L = ["## Balancing vs interlacing vs neither (third arm)\n"]
    if not rr:
        L.append("No interlacing runs in this grid (`--interlace-block 0`, or none finished yet).\n")
        return L
    L.append("Interlacing: `--lb off --interlace rows:%d` (blocks of rows dealt over the frame before compositing, "
             "restored to their real owners by one more exchange after the last round; "
             "compositor/include/radixk/interlace.hpp). Per machine, p and zoom: geometric means over the "
             "placements of off / on (balancing) and off / interlaced (> 1: the arm beats neither), of on / "
             "interlaced (> 1: interlacing beats balancing); mean L of the real frame (from the `--lb on` run) and of "
             "the interlaced frame (measured by the interlacing run); the shares of the interlaced time spent "
             "permuting the input and in the restore (slowest rank of each), and the time without the restore "
             "over the balanced time; "
             "which arm is fastest at how many placements (neither / balancing / interlacing).\n"
             % args.interlace_block)
    L.append("| machine | p | zoom | balancing factor | interlacing factor | on / interlaced | L | L interlaced | "
             "permute share | restore share | (interlaced - restore) / on | fastest (off/on/il) | "
             "mean interlaced (ms) |")
    L.append("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    groups = {}
    for r in rr:
        groups.setdefault((r["machine"], r["procs"], r["zoom"]), []).append(r)
    for (m, p, z) in sorted(groups, key=lambda k: (machines.index(k[0]), k[1], k[2])):
        g = groups[(m, p, z)]
        best = [0, 0, 0]
        for r in g:
            t = [r["off_s"], r["on_s"], r["il_s"]]
            best[t.index(min(t))] += 1
        Li = [r["L_il"] for r in g if r["L_il"] is not None]
        perm = [r["il_permute_max_s"] for r in g if r.get("il_permute_max_s") is not None]
        L.append("| %s | %d | %g | %.3f | %.3f | %.3f | %.2f | %s | %s | %.2f | %.3f | %d/%d/%d | %.2f |" % (
            m, p, z, geo([r["factor"] for r in g]), geo([r["factor_il"] for r in g]),
            geo([r["on_over_il"] for r in g]), sum(r["L"] for r in g) / len(g),
            "%.2f" % (sum(Li) / len(Li)) if Li else "-",
            "%.2f" % (sum(perm) / sum(r["il_s"] for r in g)) if len(perm) == len(g) else "-",
            sum(r["il_restore_max_s"] for r in g) / sum(r["il_s"] for r in g),
            geo([(r["il_s"] - r["il_restore_max_s"]) / r["on_s"] for r in g]), best[0], best[1], best[2],
            1e3 * sum(r["il_s"] for r in g) / len(g)))
    L.append("")
    L.append("![balancing vs interlacing](loadbalance_arms.png)\n")
    return L


def main(argv=None, points_only=False):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="small grid (see above)")
    ap.add_argument("--machines", help="comma list (default: all four; quick: lens, eureka, intrepid)")
    ap.add_argument("--procs", help="comma list of p for every machine (default: the paper's rows)")
    study.max_procs_arg(ap)
    ap.add_argument("--sizes", help="comma list of image sizes in MP (default 32; quick 4)")
    ap.add_argument("--zooms", help="comma list of zoom levels (default 1.0,0.5)")
    ap.add_argument("--seeds", type=int, help="random placements per point (default 5; quick 2)")
    ap.add_argument("--interlace-block", type=int, default=1,
                    help="rows per block of the interlacing arm (default 1; 0: no interlacing arm)")
    study.common_args(ap)
    args = ap.parse_args(argv)
    args.raw_argv = sys.argv[1:] if argv is None else list(argv)
    args.argv = study.portable_argv(args.raw_argv)

    name = "loadbalance-quick" if args.quick else "loadbalance"
    name = study.engine_name(name, args)
    out = args.out or os.path.join(HERE, "results", name)
    runs = args.runs_dir or os.path.join(HERE, "runs", name)
    study.preflight(args, out, runs)
    ptab = paper.load_tables()
    if args.machines:
        machines = study.parse_list(args.machines, str)
    else:
        machines = ["lens", "eureka", "intrepid"] if args.quick else list(MACHINES)
    for m in machines:
        if m not in ptab:
            ap.error("unknown machine %r" % m)
    procs = study.procs_of(ap, args, machines,
                           lambda m: QUICK_PROCS.get(m, [8, 16, 32]) if args.quick else ptab[m])
    sizes = [num(s) for s in (study.parse_list(args.sizes, float) if args.sizes else [4 if args.quick else 32])]
    zooms = [float(z) for z in (study.parse_list(args.zooms, float) if args.zooms else [1.0, 0.5])]
    seeds = list(range(1, (args.seeds or (2 if args.quick else 5)) + 1))

    if args.interlace_block < 0:
        ap.error("--interlace-block %d: give B >= 1 rows per block, or 0 for no interlacing arm"
                 % args.interlace_block)
    pts = build_points(machines, procs, sizes, zooms, seeds, args.payload, args.interlace_block)
    pts = study.with_engine(pts, args)  # the keys radixk-sim's records carry (model: + engine)
    if points_only:  # the whole grid's points, for study.redraw_whole_grid
        return pts
    recs = study.run(pts, out, runs, args, weight=weight,
                     row=lambda p: "%s p=%d" % (p["machine"], p["procs"]))
    whole = study.redraw_whole_grid(ap, args, main, pts)
    if whole is not None:
        return whole
    rows = rows_of(pair_up(recs))
    if not rows:
        sys.stderr.write("no complete off/on pairs yet in %s\n" % out)
        return 1
    fits = {}
    for m in machines:
        rr = [r for r in rows if r["machine"] == m and r["L"] is not None]
        if not rr:
            continue
        err, lo, hi, t = fit_threshold(rr)
        pt = paper_threshold(m)
        fits[m] = {"n": len(rr), "wins": sum(r["win"] for r in rr), "t": t, "lo": lo, "hi": hi, "err": err,
                   "paper_t": pt, "paper_err": rule_errors(rr, pt),
                   "Lmin": min(r["L"] for r in rr), "Lmax": max(r["L"] for r in rr),
                   "time_rule": time_ratio(rr, lambda r, pt=pt: r["procs"] <= PAPER_PMAX and r["L"] > pt),
                   "time_fit": time_ratio(rr, lambda r, t=t: r["L"] > t),
                   "time_best": time_ratio(rr, lambda r: r["win"])}
    write_csvs(out, rows, fits)
    plots(out, rows, machines)
    report(out, args, pts, rows, fits, machines, procs, sizes, zooms, seeds)
    sys.stderr.write("report: %s\n" % os.path.join(out, "report.md"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
