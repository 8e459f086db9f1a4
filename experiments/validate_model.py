#!/usr/bin/python3
"""Validation of the model engine against SMPI (issue 13, item 3).

Runs `radixk-sim --engine smpi` (SimGrid SMPI, the ground truth) and
`radixk-sim --engine model` (the round-level model) on the same points and
compares them. A point is one radixk-sim run (a sweep point, see
radixk_exp/sweep.py) with "engine" among its options, so the two engines'
records are keyed apart in one results.jsonl. The grid:

  machines   intrepid, jaguar (p = 8, 32, 128, 512, 1024), lens, eureka
             (p = 8, 32, 128), as far as each machine holds p
  k          every candidate of study 1 that is <= p (paper.k_values_for)
  workloads  synthetic (study 1's checkerboards) at 8 and 32 MP, seeds
             1..--seeds (placements); volume (studies 5 and 6's frame:
             64 MP, zoom 1.0, 256^3), seeds 1..--volume-seeds (fields)
  balancing  --lb off and --lb on (forced)
  payload    modeled

--smpi-records FILE (repeatable) adds SMPI records other studies already
hold: a study's results.jsonl (records without "engine" are SMPI's), or the
scale benchmark's docs/scale-results.jsonl (intrepid, synthetic 64 MP,
k auto, lb auto, modeled: the command of sim/bench/scale_benchmark.py). A
record of a grid point fills that point's SMPI side (not simulated again);
the others are compared too, the model running the same options.

Reported (<out>/report.md, points.csv, cells.csv, lb.csv, model_vs_smpi.png):
  - error of total_s, err = model / smpi - 1 per point (both engines, same
    options): median, 95th percentile and worst of |err|, overall and per
    machine, workload, balancing and source;
  - per cell (machine, p, MP, workload, lb): the best k of each engine (the
    lowest mean total_s over the seeds both engines ran) and, where they
    differ, how much slower SMPI finds the model's k than its own;
  - per (machine, p, MP, workload, k): the balancing decision of each
    engine (on when --lb on is faster than --lb off) and, for --lb auto
    records, whether both engines balanced;
  - the targets of issue 13 (median <= 5%, p95 <= 15%, same best k in >= 90%
    of cells, differing k within 3% in SMPI, same decision in >= 90%) with
    PASS/FAIL, the worst points and cells, and each engine's wall time.

Variants:
  --quick   lens and intrepid, p = 8 and 32, 8 MP, synthetic, lb off, 1 seed:
            16 points per engine (2-3 minutes of SMPI with 2 jobs here)
  (full)    the grid above (many hours of SMPI at p = 512 and 1024: run it in
            pieces with --machines/--procs, the keys add up)

Resumable like every study: a rerun skips what results.jsonl holds;
--report-only redraws the report.
"""

import argparse
import csv
import json
import math
import os
import re
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

from radixk_exp import paper, study, sweep, volume  # noqa: E402

MACHINES = ("intrepid", "jaguar", "lens", "eureka")
PROCS = {"intrepid": (8, 32, 128, 512, 1024), "jaguar": (8, 32, 128, 512, 1024),
         "lens": (8, 32, 128), "eureka": (8, 32, 128)}
QUICK_MACHINES = ("lens", "intrepid")
QUICK_PROCS = (8, 32)
SIZES = (8, 32)
WORKLOADS = ("synthetic", "volume")
LBS = ("off", "on")
ENGINES = ("smpi", "model")
VOLUME_MP = volume.MEGAPIXELS
VOLUME_ZOOM = 1.0

# issue 13's targets
TARGET_MEDIAN = 0.05
TARGET_P95 = 0.15
TARGET_SAME_K = 0.90
TARGET_K_GAP = 0.03
TARGET_SAME_LB = 0.90

# options the model engine does not honour (radixk-sim --engine model refuses them: Paje traces,
# SimGrid options, real pixels); recorded SMPI runs with them are left out
MODEL_REFUSES = ("trace", "cfg")


def model_can_run(pt):
    return not any(pt.get(o) for o in MODEL_REFUSES) and pt.get("payload", "modeled") == "modeled"


# -- points ---------------------------------------------------------------------
def synthetic_point(machine, p, mp, k, lb, seed, payload):
    """Study 1's point (ktune.py) with any lb."""
    return {"machine": machine, "procs": p, "megapixels": mp, "k": k, "lb": lb, "seed": seed, "payload": payload}


def volume_point(machine, p, k, lb, seed, payload):
    """Studies 5 and 6's frame (radixk_exp/volume.py) at zoom 1.0 with a given k, lb and field seed."""
    return volume.point(machine, p, megapixels=VOLUME_MP, zoom=VOLUME_ZOOM, payload=payload, lb=lb, k=k, seed=seed)


def build_grid(machines, procs_by_machine, sizes, kvals, seeds, volume_seeds, workloads, lbs, payload):
    """The grid's points without "engine" (one per simulation and engine later),
    in table order: machine, p, workload, size, lb, k, seed."""
    pts = []
    for m in machines:
        for p in procs_by_machine[m]:
            for wl in workloads:
                for mp in (sizes if wl == "synthetic" else (VOLUME_MP,)):
                    for lb in lbs:
                        for k in paper.k_values_for(p, kvals):
                            for s in (seeds if wl == "synthetic" else volume_seeds):
                                pts.append(synthetic_point(m, p, mp, k, lb, s, payload) if wl == "synthetic"
                                           else volume_point(m, p, k, lb, s, payload))
    return pts


def with_engine(pt, engine, extra=None):
    """The point as `engine` runs it; `extra`: the model's own options (e.g. model_resolve_fraction)."""
    q = sweep.without_engine(pt)
    q["engine"] = engine
    if extra:
        q.update(extra)
    return q


def bare(pt):
    """The point's options without "engine" and the model's own options (SMPI's when they are absent)."""
    return sweep.canonical(sweep.without_engine(pt))


def weight(pt):
    """Relative cost for the time-left estimate (as ktune's: SimGrid's solver
    time grows with the concurrent flows); the model is far cheaper."""
    p, k = pt["procs"], pt["k"] if isinstance(pt["k"], int) else 16
    w = 1.0 + p * (k - 1) * (pt["megapixels"] / 4.0) ** 0.5 / 64.0
    return w * (0.02 if pt.get("engine") == "model" else 1.0)


# -- records of other studies ---------------------------------------------------
def scale_point(rec):
    """The run point of a docs/scale-results.jsonl record: the command of
    sim/bench/scale_benchmark.py (intrepid unless the record names a machine)."""
    return {"machine": rec.get("machine", "intrepid"), "procs": int(rec["procs"]),
            "megapixels": study.num(rec["megapixels"]), "k": "auto", "lb": "auto", "payload": "modeled"}


def read_smpi_records(paths):
    """{bare canonical point: entry} of the SMPI records in the files, where an
    entry is {"point", "total_s", "wall_s", "ks", "balanced", "source"}. Files
    are a study's results.jsonl (successful records whose point has no
    "engine" or engine "smpi") or scale-benchmark records ("procs",
    "simulated_total_s", rc 0). Raises ValueError naming a file that holds
    neither."""
    out = {}
    for path in paths:
        if not os.path.exists(path):
            raise ValueError("--smpi-records %s: no such file (give a study's results.jsonl or "
                             "docs/scale-results.jsonl)" % sweep.shown(path))
        n = n_stale = 0
        src = study.portable_argv([path])[0]
        for rec in sweep.read_results(path).values():  # the study format (records with "key")
            pt = rec.get("point")
            if rec.get("status") != "ok" or not isinstance(pt, dict) or pt.get("engine", "smpi") != "smpi":
                continue
            if sweep.stale(rec):  # made from other machine or calibration files than today's
                n_stale += 1
                continue
            r = (rec.get("records") or [{}])[0]
            if "total_s" not in r:
                continue
            pt = {k: v for k, v in pt.items() if k != "engine"}
            out[bare(pt)] = {"point": pt, "total_s": r["total_s"], "wall_s": rec.get("wall_s"),
                             "ks": r.get("ks"), "balanced": r.get("balanced"), "source": src,
                             "date": rec.get("finished")}
            n += 1
        with open(path, "r", encoding="utf-8") as f:
            for line in f:
                try:
                    rec = json.loads(line)
                except ValueError:
                    continue
                if not isinstance(rec, dict) or "key" in rec or "procs" not in rec:
                    continue
                if rec.get("rc", 0) != 0 or rec.get("simulated_total_s") is None:
                    continue
                pt = scale_point(rec)
                out[bare(pt)] = {"point": pt, "total_s": rec["simulated_total_s"], "wall_s": rec.get("wall_s"),
                                 "ks": rec.get("ks"), "balanced": None, "source": src, "date": rec.get("date")}
                n += 1
        if n_stale:
            sys.stderr.write("--smpi-records %s: %d record(s) left out, made from other input files (machine, "
                             "calibration) than the current ones; rerun their study to compare them\n"
                             % (sweep.shown(path), n_stale))
        if n == 0:
            raise ValueError("--smpi-records %s holds no successful SMPI record (neither a study's results.jsonl "
                             "records nor scale-benchmark records with procs and simulated_total_s)"
                             % sweep.shown(path))
    return out


# -- the simulator ----------------------------------------------------------------
def check_engines(sim, engines):
    """SetupError unless the simulator's --help offers --engine (issue 13's
    model engine); SMPI runs are asked for with --engine smpi too."""
    try:
        text = subprocess.run([sim, "--help"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                              timeout=60).stdout.decode("utf-8", "replace")
    except (OSError, subprocess.TimeoutExpired) as e:
        raise sweep.SetupError("radixk-sim at %s does not start (%s)" % (sweep.shown(sim), e))
    if not re.search(r"--engine\b", text):
        raise sweep.SetupError("radixk-sim at %s has no --engine option (the model engine of issue 13), so it "
                               "cannot run the %s engine(s) this study asks for: build a radixk-sim that has it "
                               "(bash scripts/build.sh) or pass --sim" % (sweep.shown(sim), "/".join(engines)))


# -- statistics -------------------------------------------------------------------
def percentile(xs, q):
    """The q-th percentile (0..100) of xs, linear between order statistics
    (numpy's default): position (n - 1) q / 100."""
    s = sorted(xs)
    if not s:
        return None
    pos = (len(s) - 1) * q / 100.0
    lo = int(math.floor(pos))
    hi = min(lo + 1, len(s) - 1)
    return s[lo] + (s[hi] - s[lo]) * (pos - lo)


def err_stats(pairs):
    """n, median, p95 and worst of |err|, the worst pair and the mean signed err."""
    if not pairs:
        return None
    a = [abs(x["err"]) for x in pairs]
    worst = max(pairs, key=lambda x: abs(x["err"]))
    return {"n": len(pairs), "median": percentile(a, 50), "p95": percentile(a, 95), "worst": abs(worst["err"]),
            "worst_pair": worst, "bias": sum(x["err"] for x in pairs) / len(pairs)}


def mean(xs):
    return sum(xs) / len(xs)


def make_pairs(entries):
    """Pairs of SMPI and model results of the same options. entries: list of
    (bare point, smpi entry or None, model entry or None, source, in_grid)."""
    out = []
    for pt, sm, mo, source, in_grid in entries:
        if sm is None or mo is None:
            continue
        out.append({"machine": pt["machine"], "procs": pt["procs"], "megapixels": pt["megapixels"],
                    "workload": pt.get("workload", "synthetic"), "lb": pt["lb"], "k": pt["k"],
                    "seed": pt.get("seed", 1), "smpi_s": sm["total_s"], "model_s": mo["total_s"],
                    "err": mo["total_s"] / sm["total_s"] - 1.0, "smpi_wall_s": sm.get("wall_s"),
                    "model_wall_s": mo.get("wall_s"), "smpi_ks": sm.get("ks"), "model_ks": mo.get("ks"),
                    "smpi_balanced": sm.get("balanced"), "model_balanced": mo.get("balanced"),
                    "source": source, "in_grid": in_grid, "smpi_date": sm.get("date")})
    return out


def cell_of(x):
    return (x["machine"], x["procs"], x["megapixels"], x["workload"], x["lb"])


def k_cells(pairs, expected):
    """Per cell (machine, p, MP, workload, lb) with integer k values: each
    engine's best k (lowest mean over the seeds both ran), same or not (the
    same rounds count as the same: two targets that factor p alike run the
    same simulation), and where they differ SMPI's gap (SMPI's mean at the
    model's k / at its own, - 1). expected: {cell: (k list, seeds)} of the
    grid; a cell is complete when every k has every seed in both engines
    (outside the grid: when every k candidate of p has the same seeds)."""
    by = {}
    for x in pairs:
        if not isinstance(x["k"], int):
            continue
        by.setdefault(cell_of(x), {}).setdefault(x["k"], []).append(x)
    out = []
    for cell, byk in sorted(by.items(), key=lambda kv: tuple(str(v) for v in kv[0])):
        sm = {k: mean([x["smpi_s"] for x in xs]) for k, xs in byk.items()}
        mo = {k: mean([x["model_s"] for x in xs]) for k, xs in byk.items()}
        ks = {k: tuple(xs[0]["smpi_ks"] or ()) for k, xs in byk.items()}
        ksort = sorted(byk)
        ks_best = min(ksort, key=lambda k: sm[k])
        km_best = min(ksort, key=lambda k: mo[k])
        same = ks_best == km_best or (ks[ks_best] and ks[ks_best] == ks[km_best])
        exp = expected.get(cell)
        if exp is not None:
            complete = all(k in byk and {x["seed"] for x in byk[k]} >= set(exp[1]) for k in exp[0])
        else:  # recorded runs outside the grid: every k candidate of p, each with the same seeds
            seeds = [frozenset(x["seed"] for x in xs) for xs in byk.values()]
            complete = set(paper.k_values_for(cell[1])) <= set(byk) and len(set(seeds)) == 1
        out.append({"cell": cell, "n_k": len(byk), "smpi_k": ks_best, "model_k": km_best, "same": bool(same),
                    "smpi_best_s": sm[ks_best], "model_best_s": mo[km_best],
                    "smpi_gap": sm[km_best] / sm[ks_best] - 1.0, "model_gap": mo[ks_best] / mo[km_best] - 1.0,
                    "smpi_ks": ks[ks_best], "model_ks": ks[km_best], "complete": complete,
                    "in_grid": exp is not None})
    return [c for c in out if c["n_k"] > 1]


def lb_units(pairs):
    """Per (machine, p, MP, workload, k) with both --lb off and --lb on pairs:
    each engine's decision (on when on is faster, means over the seeds both
    ran with both settings), same or not, and SMPI's margin between them."""
    by = {}
    for x in pairs:
        if x["lb"] not in ("on", "off"):
            continue
        u = (x["machine"], x["procs"], x["megapixels"], x["workload"], x["k"])
        by.setdefault(u, {}).setdefault(x["seed"], {})[x["lb"]] = x
    out = []
    for u, byseed in sorted(by.items(), key=lambda kv: tuple(str(v) for v in kv[0])):
        both = [d for d in byseed.values() if "on" in d and "off" in d]
        if not both:
            continue
        s_on, s_off = mean([d["on"]["smpi_s"] for d in both]), mean([d["off"]["smpi_s"] for d in both])
        m_on, m_off = mean([d["on"]["model_s"] for d in both]), mean([d["off"]["model_s"] for d in both])
        sd, md = ("on" if s_on < s_off else "off"), ("on" if m_on < m_off else "off")
        out.append({"unit": u, "seeds": len(both), "smpi": sd, "model": md, "same": sd == md,
                    "smpi_on_s": s_on, "smpi_off_s": s_off, "model_on_s": m_on, "model_off_s": m_off,
                    "smpi_margin": abs(s_on / s_off - 1.0), "model_margin": abs(m_on / m_off - 1.0)})
    return out


def auto_decisions(pairs):
    """--lb auto pairs whose records both say whether they balanced."""
    return [x for x in pairs if x["lb"] == "auto" and x["smpi_balanced"] is not None
            and x["model_balanced"] is not None]


def targets(stats, cells, lbs):
    """[(name, value text, target text, PASS/FAIL/n/a)] of issue 13's targets."""
    def row(name, ok, val, tgt):
        return (name, val, tgt, "n/a" if ok is None else ("PASS" if ok else "FAIL"))
    out = []
    if stats:
        out.append(row("median \\|error\\| of total_s", stats["median"] <= TARGET_MEDIAN, "%.2f%%" % (100 * stats["median"]),
                       "<= %g%%" % (100 * TARGET_MEDIAN)))
        out.append(row("95th percentile of \\|error\\|", stats["p95"] <= TARGET_P95, "%.2f%%" % (100 * stats["p95"]),
                       "<= %g%%" % (100 * TARGET_P95)))
    else:
        out.append(row("median \\|error\\| of total_s", None, "no pairs", "<= %g%%" % (100 * TARGET_MEDIAN)))
        out.append(row("95th percentile of \\|error\\|", None, "no pairs", "<= %g%%" % (100 * TARGET_P95)))
    cc = [c for c in cells if c["complete"]]
    if cc:
        same = sum(c["same"] for c in cc)
        out.append(row("same best k (complete cells)", same >= TARGET_SAME_K * len(cc),
                       "%d/%d (%.0f%%)" % (same, len(cc), 100.0 * same / len(cc)), ">= %g%%" % (100 * TARGET_SAME_K)))
        diff = [c for c in cc if not c["same"]]
        worst = max((c["smpi_gap"] for c in diff), default=0.0)
        out.append(row("where the k differ: SMPI's gap between the two", worst <= TARGET_K_GAP,
                       "worst %.2f%% (%d cells)" % (100 * worst, len(diff)) if diff else "no cell differs",
                       "<= %g%%" % (100 * TARGET_K_GAP)))
    else:
        out.append(row("same best k (complete cells)", None, "no complete cell", ">= %g%%" % (100 * TARGET_SAME_K)))
        out.append(row("where the k differ: SMPI's gap between the two", None, "no complete cell",
                       "<= %g%%" % (100 * TARGET_K_GAP)))
    if lbs:
        same = sum(u["same"] for u in lbs)
        out.append(row("same balancing decision (lb on vs off)", same >= TARGET_SAME_LB * len(lbs),
                       "%d/%d (%.0f%%)" % (same, len(lbs), 100.0 * same / len(lbs)), ">= %g%%" % (100 * TARGET_SAME_LB)))
    else:
        out.append(row("same balancing decision (lb on vs off)", None, "no on/off pair", ">= %g%%" % (100 * TARGET_SAME_LB)))
    return out


# -- outputs ------------------------------------------------------------------------
def pct(x):
    return "" if x is None else "%.2f%%" % (100.0 * x)


def g6(x):
    return "" if x is None else "%.6g" % x


def fmt_k(k, ks):
    return "%s (%s)" % (k, "x".join(str(v) for v in ks)) if ks else str(k)


def where(x):
    return "%s p=%d %g MP %s lb %s k %s seed %s" % (x["machine"], x["procs"], x["megapixels"], x["workload"],
                                                    x["lb"], x["k"], x["seed"])


def write_csvs(out, pairs, cells, lbs):
    with open(os.path.join(out, "points.csv"), "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["machine", "procs", "megapixels", "workload", "lb", "k", "seed", "smpi_total_s", "model_total_s",
                    "error", "smpi_wall_s", "model_wall_s", "smpi_ks", "model_ks", "smpi_balanced", "model_balanced",
                    "source"])
        for x in pairs:
            w.writerow([x["machine"], x["procs"], x["megapixels"], x["workload"], x["lb"], x["k"], x["seed"],
                        g6(x["smpi_s"]), g6(x["model_s"]), "%.6f" % x["err"], g6(x["smpi_wall_s"]),
                        g6(x["model_wall_s"]), "x".join(map(str, x["smpi_ks"] or [])),
                        "x".join(map(str, x["model_ks"] or [])), x["smpi_balanced"], x["model_balanced"],
                        x["source"]])
    with open(os.path.join(out, "cells.csv"), "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["machine", "procs", "megapixels", "workload", "lb", "k_values", "smpi_best_k", "model_best_k",
                    "same", "smpi_gap", "model_gap", "smpi_best_mean_s", "model_best_mean_s", "complete"])
        for c in cells:
            w.writerow(list(c["cell"]) + [c["n_k"], c["smpi_k"], c["model_k"], int(c["same"]), "%.6f" % c["smpi_gap"],
                                          "%.6f" % c["model_gap"], g6(c["smpi_best_s"]), g6(c["model_best_s"]),
                                          int(c["complete"])])
    with open(os.path.join(out, "lb.csv"), "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["machine", "procs", "megapixels", "workload", "k", "seeds", "smpi_decision", "model_decision",
                    "same", "smpi_on_s", "smpi_off_s", "model_on_s", "model_off_s", "smpi_margin", "model_margin"])
        for u in lbs:
            w.writerow(list(u["unit"]) + [u["seeds"], u["smpi"], u["model"], int(u["same"]), g6(u["smpi_on_s"]),
                                          g6(u["smpi_off_s"]), g6(u["model_on_s"]), g6(u["model_off_s"]),
                                          "%.6f" % u["smpi_margin"], "%.6f" % u["model_margin"]])


def figure(path, pairs, machines):
    plt = study.pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.6), constrained_layout=True)
    ax = axes[0]
    ms = [m for m in machines if any(x["machine"] == m for x in pairs)]
    ms += sorted({x["machine"] for x in pairs} - set(ms))
    lo = min(min(x["smpi_s"], x["model_s"]) for x in pairs)
    hi = max(max(x["smpi_s"], x["model_s"]) for x in pairs)
    for i, m in enumerate(ms):
        for j, wl in enumerate(WORKLOADS):
            xs = [x for x in pairs if x["machine"] == m and x["workload"] == wl]
            if xs:
                ax.scatter([x["smpi_s"] for x in xs], [x["model_s"] for x in xs], s=14, alpha=0.7,
                           marker=study.MARKS[j % len(study.MARKS)], color=study.COLOURS[i % len(study.COLOURS)],
                           label="%s %s" % (m, wl))
    ax.plot([lo, hi], [lo, hi], "k-", lw=0.8, label="model = SMPI")
    for f, ls in ((1.15, ":"), (1 / 1.15, ":")):
        ax.plot([lo, hi], [lo * f, hi * f], "k" + ls, lw=0.8)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("SMPI total_s (s)")
    ax.set_ylabel("model total_s (s)")
    ax.set_title("model vs SMPI, every point (dotted: +-15%)", fontsize=9)
    ax.legend(fontsize=6)
    ax = axes[1]
    for i, m in enumerate(ms):
        xs = [x for x in pairs if x["machine"] == m]
        ax.scatter([x["procs"] for x in xs], [100 * x["err"] for x in xs], s=12, alpha=0.6,
                   color=study.COLOURS[i % len(study.COLOURS)], label=m)
    ax.axhline(0, color="k", lw=0.8)
    for y in (5, -5, 15, -15):
        ax.axhline(y, color="k", lw=0.6, ls=":" if abs(y) == 15 else "--")
    ax.set_xscale("log", base=2)
    ax.set_xlabel("p")
    ax.set_ylabel("model / SMPI - 1 (%)")
    ax.set_title("error of total_s by p (dashed +-5%, dotted +-15%)", fontsize=9)
    ax.legend(fontsize=7)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def stats_rows(label, groups):
    L = ["| %s | points | median \\|err\\| | p95 | worst | mean err (bias) | worst point |" % label,
         "|---|---|---|---|---|---|---|"]
    for name, xs in groups:
        s = err_stats(xs)
        if s is None:
            continue
        L.append("| %s | %d | %s | %s | %s | %+.2f%% | %s |" % (name, s["n"], pct(s["median"]), pct(s["p95"]),
                                                             pct(s["worst"]), 100 * s["bias"], where(s["worst_pair"])))
    L.append("")
    return L


def wall_md(pairs, entries):
    """Per machine and p: each engine's median and summed wall time per point."""
    rows = {}
    for pt, sm, mo, source, in_grid in entries:
        key = (pt["machine"], pt["procs"])
        d = rows.setdefault(key, {"smpi": [], "model": []})
        for eng, e in (("smpi", sm), ("model", mo)):
            if e is not None and e.get("wall_s") is not None:
                d[eng].append(e["wall_s"])
    if not rows:
        return []
    L = ["## Wall time per point\n",
         "Each simulation's wall time (`wall_s` of its record: the whole radixk-sim run, on this shared machine "
         "with other simulations beside it, so upper bounds; records copied from other studies keep theirs).\n",
         "| machine | p | SMPI runs | SMPI median | SMPI sum | model runs | model median | model sum | "
         "SMPI / model (medians) |", "|---|---|---|---|---|---|---|---|---|"]

    def med(xs):
        return "%.3g s" % percentile(xs, 50) if xs else "-"
    tot = {"smpi": 0.0, "model": 0.0}
    for key in sorted(rows, key=lambda k: (k[0], k[1])):
        d = rows[key]
        tot["smpi"] += sum(d["smpi"])
        tot["model"] += sum(d["model"])
        ratio = ("%.0fx" % (percentile(d["smpi"], 50) / percentile(d["model"], 50))
                 if d["smpi"] and d["model"] and percentile(d["model"], 50) > 0 else "-")
        L.append("| %s | %d | %d | %s | %.1f s | %d | %s | %.1f s | %s |" % (
            key[0], key[1], len(d["smpi"]), med(d["smpi"]), sum(d["smpi"]), len(d["model"]), med(d["model"]),
            sum(d["model"]), ratio))
    L.append("| **all** | | | | **%.1f s** | | | **%.1f s** | |\n" % (tot["smpi"], tot["model"]))
    return L


def report(out, args, grid_pts, entries, pairs, cells, lbs, machines, setup):
    stats = err_stats(pairs)
    L = ["# Model engine vs SMPI (issue 13, item 3): %s\n" % setup["variant"],
         "Generated by `experiments/validate_model.py` on %s.\n" % time.strftime("%Y-%m-%d %H:%M"),
         "Setup: %s\n" % setup["text"]]
    n_s = sum(1 for e in entries if e[1] is not None)
    n_m = sum(1 for e in entries if e[2] is not None)
    L.append("Points: %d requested (%d in the grid, %d from --smpi-records outside it); SMPI results for %d, "
             "model results for %d, both for %d (the pairs compared below). error = model total_s / SMPI total_s "
             "- 1 of the same options; statistics are of \\|error\\|; the 95th percentile interpolates "
             "linearly between order statistics.\n"
             % (len(entries), sum(1 for e in entries if e[4]), sum(1 for e in entries if not e[4]), n_s, n_m,
                len(pairs)))
    L.append("## Targets\n")
    L.append("| target | value | goal | |")
    L.append("|---|---|---|---|")
    for name, val, tgt, res in targets(stats, cells, lbs):
        L.append("| %s | %s | %s | **%s** |" % (name, val, tgt, res))
    L.append("")
    if pairs:
        L.append("![model vs SMPI](model_vs_smpi.png)\n")
        L.append("## Error of total_s\n")
        L += stats_rows("group", [("all", pairs)])
        L += stats_rows("machine", [(m, [x for x in pairs if x["machine"] == m])
                                    for m in machines + sorted({x["machine"] for x in pairs} - set(machines))])
        L += stats_rows("workload", [(w, [x for x in pairs if x["workload"] == w]) for w in WORKLOADS])
        L += stats_rows("lb", [(b, [x for x in pairs if x["lb"] == b]) for b in ("off", "on", "auto")])
        L += stats_rows("p", [(str(p), [x for x in pairs if x["procs"] == p])
                              for p in sorted({x["procs"] for x in pairs})])
        L += stats_rows("source", [(s, [x for x in pairs if x["source"] == s])
                                   for s in sorted({x["source"] for x in pairs})])
        L.append("### The worst cells\n")
        L.append("Cells (machine, p, MP, workload, lb) by their worst \\|error\\| over their k and seeds:\n")
        L.append("| machine | p | MP | workload | lb | points | median \\|err\\| | worst | mean err (bias) |")
        L.append("|---|---|---|---|---|---|---|---|---|")
        byc = {}
        for x in pairs:
            byc.setdefault(cell_of(x), []).append(x)
        for c, xs in sorted(byc.items(), key=lambda kv: -err_stats(kv[1])["worst"])[:args.worst]:
            s_ = err_stats(xs)
            L.append("| %s | %d | %g | %s | %s | %d | %s | %s | %+.2f%% |" % (
                c + (s_["n"], pct(s_["median"]), pct(s_["worst"]), 100 * s_["bias"])))
        L.append("")
        L.append("### The worst points\n")
        L.append("| point | SMPI total_s | model total_s | error | SMPI k list | model k list |")
        L.append("|---|---|---|---|---|---|")
        for x in sorted(pairs, key=lambda x: -abs(x["err"]))[:args.worst]:
            L.append("| %s | %.6g | %.6g | %+.2f%% | %s | %s |" % (
                where(x), x["smpi_s"], x["model_s"], 100 * x["err"], "x".join(map(str, x["smpi_ks"] or [])),
                "x".join(map(str, x["model_ks"] or []))))
        L.append("")
    recorded = [x for x in pairs if not x["in_grid"]]
    if recorded:
        L.append("## Recorded SMPI runs outside the grid (`--smpi-records`)\n")
        L.append("SMPI's records keep the date they were simulated: a record from before a change of the "
                 "models (e.g. the node model of 2026-12-15, `experiments/README.md`) compares the model with an "
                 "older SMPI.\n")
        L.append("| point | source (date) | SMPI k list | model k list | SMPI total_s | model total_s | error | "
                 "SMPI wall | model wall |")
        L.append("|---|---|---|---|---|---|---|---|---|")
        for x in sorted(recorded, key=lambda x: (x["machine"], x["procs"], str(x["k"]))):
            L.append("| %s | `%s` (%s) | %s | %s | %.6g | %.6g | %+.2f%% | %s | %s |" % (
                where(x), x["source"], x["smpi_date"] or "?", "x".join(map(str, x["smpi_ks"] or [])),
                "x".join(map(str, x["model_ks"] or [])), x["smpi_s"], x["model_s"], 100 * x["err"],
                "%.0f s" % x["smpi_wall_s"] if x["smpi_wall_s"] is not None else "?",
                "%.2f s" % x["model_wall_s"] if x["model_wall_s"] is not None else "?"))
        L.append("")
    L.append("## Best k per cell\n")
    L.append("Cell = (machine, p, MP, workload, lb); each engine's best k is the k with the lowest mean total_s "
             "over the seeds both engines ran (two targets that factor p into the same rounds count as the "
             "same). `SMPI gap`: how much slower SMPI finds the model's k than its own (the cost of trusting "
             "the model); `model gap`: the same seen from the model. Only complete cells (every k and seed of "
             "the grid in both engines; for recorded runs outside the grid, every k candidate of p with the same "
             "seeds) count towards the target; the others are listed with `(incomplete)`.\n")
    if cells:
        cc = [c for c in cells if c["complete"]]
        same = sum(c["same"] for c in cc)
        L.append("%d complete cells, the same best k in %d%s; %d incomplete.\n"
                 % (len(cc), same, " (%.0f%%)" % (100.0 * same / len(cc)) if cc else "", len(cells) - len(cc)))
        groups = {}
        for c in cc:
            for g in (c["cell"][0], c["cell"][3], "lb " + c["cell"][4]):
                a = groups.setdefault(g, [0, 0])
                a[0] += int(c["same"])
                a[1] += 1
        if groups:
            L.append("| group | cells | same best k |")
            L.append("|---|---|---|")
            for g in sorted(groups):
                L.append("| %s | %d | %d (%.0f%%) |" % (g, groups[g][1], groups[g][0], 100.0 * groups[g][0] / groups[g][1]))
            L.append("")
        diff = sorted([c for c in cells if not c["same"]], key=lambda c: -c["smpi_gap"])
        if diff:
            L.append("Cells where the engines pick different k (worst SMPI gap first):\n")
            L.append("| machine | p | MP | workload | lb | SMPI's k | model's k | SMPI gap | model gap | |")
            L.append("|---|---|---|---|---|---|---|---|---|---|")
            for c in diff:
                m, p, mp, wl, lb = c["cell"]
                L.append("| %s | %d | %g | %s | %s | %s | %s | %s | %s | %s |" % (
                    m, p, mp, wl, lb, fmt_k(c["smpi_k"], c["smpi_ks"]), fmt_k(c["model_k"], c["model_ks"]),
                    pct(c["smpi_gap"]), pct(c["model_gap"]),
                    ("within %g%%" % (100 * TARGET_K_GAP) if c["smpi_gap"] <= TARGET_K_GAP else "**over %g%%**"
                     % (100 * TARGET_K_GAP)) + ("" if c["complete"] else " (incomplete)")))
            L.append("")
        else:
            L.append("Both engines pick the same k in every cell.\n")
    else:
        L.append("No cell with more than one k has results of both engines yet.\n")
    L.append("## Balancing decisions\n")
    L.append("Per (machine, p, MP, workload, k) with both `--lb off` and `--lb on` in both engines: each engine "
             "decides `on` when the mean total_s with balancing is lower (means over the seeds both settings ran). "
             "`SMPI margin`: \\|on / off - 1\\| in SMPI (a small one is a near tie).\n")
    if lbs:
        same = sum(u["same"] for u in lbs)
        L.append("%d decisions, the same in %d (%.0f%%); SMPI chose `on` in %d, the model in %d.\n"
                 % (len(lbs), same, 100.0 * same / len(lbs), sum(u["smpi"] == "on" for u in lbs),
                    sum(u["model"] == "on" for u in lbs)))
        diff = sorted([u for u in lbs if not u["same"]], key=lambda u: -u["smpi_margin"])
        if diff:
            L.append("| machine | p | MP | workload | k | SMPI | model | SMPI margin | model margin |")
            L.append("|---|---|---|---|---|---|---|---|---|")
            for u in diff[:args.worst * 3]:
                m, p, mp, wl, k = u["unit"]
                L.append("| %s | %d | %g | %s | %s | %s | %s | %s | %s |" % (
                    m, p, mp, wl, k, u["smpi"], u["model"], pct(u["smpi_margin"]), pct(u["model_margin"])))
            if len(diff) > args.worst * 3:
                L.append("\n(%d more in `lb.csv`)" % (len(diff) - args.worst * 3))
            L.append("")
    else:
        L.append("No point has both `--lb off` and `--lb on` in both engines.\n")
    auto = auto_decisions(pairs)
    if auto:
        same = sum(x["smpi_balanced"] == x["model_balanced"] for x in auto)
        L.append("`--lb auto` points (the paper's rule, from the image's L): both engines balanced alike in %d of "
                 "%d.\n" % (same, len(auto)))
    L += wall_md(pairs, entries)
    L += study.invocations_md(out)
    L += study.coverage_md(out, grid_pts)
    L += study.failures_md(out, grid_pts)  # grid_pts: what this study simulates (both engines)
    study.write_report(out, L, "validate_model.py", args.argv)


# -- main ---------------------------------------------------------------------------
def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="the small grid (see above)")
    ap.add_argument("--machines", help="comma list (default: all four; quick: lens,intrepid)")
    ap.add_argument("--procs", help="comma list of p for every machine (default: per machine, see above; "
                                    "quick: 8,32); p larger than a machine holds are left out")
    ap.add_argument("--sizes", help="synthetic image sizes in MP (default 8,32; quick 8)")
    ap.add_argument("--k", help="comma list of k candidates (default 2,4,...,128; those <= p run)")
    ap.add_argument("--workloads", help="synthetic,volume (default both; quick synthetic)")
    ap.add_argument("--lb", help="balancing settings, a comma list of off,on (default both; quick off)")
    ap.add_argument("--seeds", type=int, help="synthetic placements per point (default 2; quick 1)")
    ap.add_argument("--volume-seeds", type=int, default=1, help="volume fields per point (default 1)")
    ap.add_argument("--engines", default="smpi,model",
                    help="engines to run (default smpi,model; e.g. model to run only the model's side)")
    ap.add_argument("--smpi-records", action="append", default=[], metavar="FILE",
                    help="SMPI records of other studies (results.jsonl, docs/scale-results.jsonl) to compare "
                         "with the model too (repeatable)")
    ap.add_argument("--worst", type=int, default=10, help="worst points listed in the report (default 10)")
    ap.add_argument("--model-resolve-fraction", type=float, metavar="F",
                    help="run the model with radixk-sim --model-resolve-fraction F (default: the engine's 0.05); "
                         "results go to <out>-rfF, the SMPI side is matched without it")
    study.common_args(ap)
    args = ap.parse_args(argv)
    args.argv = study.portable_argv(sys.argv[1:] if argv is None else argv)

    name = "validate-model-quick" if args.quick else "validate-model"
    mx = {}
    if args.model_resolve_fraction is not None:
        if not (args.model_resolve_fraction >= 0 and math.isfinite(args.model_resolve_fraction)):
            ap.error("--model-resolve-fraction %r: give a finite number >= 0" % args.model_resolve_fraction)
        mx = {"model_resolve_fraction": args.model_resolve_fraction}
        name += "-rf%g" % args.model_resolve_fraction
    out = args.out or os.path.join(HERE, "results", name)
    runs = args.runs_dir or os.path.join(HERE, "runs", name)

    if args.engine != "smpi":  # the studies' common --engine: here both engines run, --engines says which
        ap.error("--engine %s: this study runs both engines on the same points; use --engines model (or smpi) "
                 "to run one side only" % args.engine)
    engines = study.parse_list(args.engines, str)
    for e in engines:
        if e not in ENGINES:
            ap.error("--engines: unknown engine %r (smpi, model)" % e)
    if args.payload != "modeled" and "model" in engines:
        ap.error("--payload %s: the model engine composites indices only (--payload modeled); pass --engines smpi "
                 "to run SMPI alone with real pixels" % args.payload)
    machines = study.parse_list(args.machines, str) if args.machines else list(
        QUICK_MACHINES if args.quick else MACHINES)
    caps = {}
    import autotune  # the machine files and their capacity, as study 2 reads them
    for m in machines:
        try:
            caps[m] = autotune.capacity(autotune.resolve_machine(m)[1])
        except SystemExit as e:
            ap.error(str(e))
    workloads = study.parse_list(args.workloads, str) if args.workloads else (
        ["synthetic"] if args.quick else list(WORKLOADS))
    for w in workloads:
        if w not in WORKLOADS:
            ap.error("--workloads: unknown workload %r (synthetic, volume)" % w)
    lbs = study.parse_list(args.lb, str) if args.lb else (["off"] if args.quick else list(LBS))
    for b in lbs:
        if b not in LBS:
            ap.error("--lb: %r is not off or on (the lb comparison runs both and compares their times)" % b)
    sizes = [study.num(s) for s in study.parse_list(args.sizes, float)] if args.sizes else (
        [8] if args.quick else list(SIZES))
    kvals = study.parse_list(args.k) if args.k else list(paper.K_VALUES)
    nseeds = args.seeds or (1 if args.quick else 2)
    if nseeds < 1 or args.volume_seeds < 1:
        ap.error("--seeds and --volume-seeds must be at least 1")
    seeds = list(range(1, nseeds + 1))
    vseeds = list(range(1, args.volume_seeds + 1))
    procs_by_machine = {}
    for m in machines:
        want = study.parse_list(args.procs) if args.procs else list(QUICK_PROCS if args.quick else PROCS.get(m, PROCS["lens"]))
        procs_by_machine[m] = [p for p in want if p <= caps[m]]
        left = [p for p in want if p > caps[m]]
        if left:
            sys.stderr.write("%s holds %d ranks: p = %s left out\n" % (m, caps[m], ",".join(map(str, left))))
    try:
        recorded = read_smpi_records([os.path.abspath(f) for f in args.smpi_records])
    except ValueError as e:
        study.fail(str(e))

    study.preflight(args, out, runs)
    if not args.report_only:
        try:
            check_engines(args.sim, engines)
        except sweep.SetupError as e:
            study.fail(str(e))

    grid = build_grid(machines, procs_by_machine, sizes, kvals, seeds, vseeds, workloads, lbs, args.payload)
    grid_keys = {bare(p) for p in grid}
    extra = []  # recorded SMPI points outside the grid, in a stable order
    skipped = 0
    for key in sorted(recorded, key=lambda c: (recorded[c]["point"]["machine"], recorded[c]["point"]["procs"], c)):
        if key in grid_keys:
            continue
        pt = recorded[key]["point"]
        if not model_can_run(pt):
            skipped += 1
            continue
        extra.append(pt)
    if skipped:
        sys.stderr.write("--smpi-records: %d record(s) with options the model does not honour (%s, payload real) "
                         "left out\n" % (skipped, ", ".join(MODEL_REFUSES)))
    # what runs: the model's side of the grid first (fast), then SMPI's of the
    # grid points no recorded SMPI run covers, row by row, then the model on
    # the recorded points outside the grid, smallest p first (they may be
    # large: the recorded 4,096 and 32,768-rank runs)
    run_pts = []
    if "model" in engines:
        run_pts += [with_engine(p, "model", mx) for p in grid]
    if "smpi" in engines:
        run_pts += [with_engine(p, "smpi") for p in grid if bare(p) not in recorded]
    if "model" in engines:
        run_pts += [with_engine(p, "model", mx) for p in sorted(extra, key=lambda q: q["procs"])]
    all_pts = [with_engine(p, e, mx if e == "model" else None) for e in ENGINES for p in grid]
    study.run(run_pts, out, runs, args, weight=weight,
              row=lambda p: "%s %s p=%d" % (p["engine"], p["machine"], p["procs"]))
    done = {}
    for pt, rec in sweep.records_for(all_pts + [with_engine(p, "model", mx) for p in extra],
                                     os.path.join(out, "results.jsonl")):
        r = rec["records"][0]
        done[sweep.point_key(pt)] = {"total_s": r["total_s"], "wall_s": rec.get("wall_s"), "ks": r.get("ks"),
                                     "balanced": r.get("balanced"), "engine": r.get("engine")}
    entries = []
    for p, in_grid in [(p, True) for p in grid] + [(p, False) for p in extra]:
        b = bare(p)
        sm = done.get(sweep.point_key(with_engine(p, "smpi")))
        source = "grid"
        if sm is None and b in recorded:
            sm, source = recorded[b], recorded[b]["source"]
        mo = done.get(sweep.point_key(with_engine(p, "model", mx)))
        entries.append((p, sm, mo, source, in_grid))
    for i, eng in ((2, "model"), (1, "smpi")):
        bad = [e for e in entries if e[i] is not None and e[i].get("engine") not in (None, eng)]
        if bad:
            study.fail("%d %s record(s) say engine %r: the simulator did not run the engine asked for"
                       % (len(bad), eng, bad[0][i].get("engine")))
    pairs = make_pairs(entries)
    expected = {}
    for p in grid:
        c = (p["machine"], p["procs"], p["megapixels"], p.get("workload", "synthetic"), p["lb"])
        e = expected.setdefault(c, (set(), set()))
        e[0].add(p["k"])
        e[1].add(p.get("seed", 1))
    cells = k_cells(pairs, expected)
    lbu = lb_units(pairs)
    write_csvs(out, pairs, cells, lbu)
    if pairs:
        figure(os.path.join(out, "model_vs_smpi.png"), pairs, machines)
    setup = {"variant": ("quick variant" if args.quick else "full grid") + (
        " (options changed)" if any((args.machines, args.procs, args.sizes, args.k, args.workloads, args.lb,
                                     args.seeds)) else ""),
             "text": ("machines %s; p %s; k every candidate of {%s} that is <= p; workloads %s; lb %s; payload `%s`; "
                      "engines %s%s."
                      % (", ".join(machines), "; ".join("%s %s" % (m, ",".join(map(str, procs_by_machine[m])))
                                                       for m in machines),
                         ",".join(map(str, kvals)), "; ".join(
                             ("synthetic (study 1's checkerboards, %s MP, seeds %s)"
                              % (",".join(map(str, sizes)), ",".join(map(str, seeds)))) if w == "synthetic" else
                             ("volume (studies 5 and 6's frame: %d MP, zoom %g, %s^3, field seeds %s)"
                              % (VOLUME_MP, VOLUME_ZOOM, volume.VOLUME, ",".join(map(str, vseeds))))
                             for w in workloads),
                         "/".join(lbs), args.payload, "/".join(engines),
                         "; SMPI records also from %s" % ", ".join("`%s`" % f for f in study.portable_argv(args.smpi_records))
                         if args.smpi_records else ""))}
    report(out, args, run_pts, entries, pairs, cells, lbu, machines, setup)
    sys.stderr.write("report: %s\n" % sweep.shown(os.path.join(out, "report.md")))
    return 0


if __name__ == "__main__":
    sys.exit(main())
