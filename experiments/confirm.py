#!/usr/bin/env python3
"""SMPI confirmation of the model engine's k decisions, and Table 1 in full (issue 13, item 6).

Study 1 with the model engine (experiments/ktune.py --engine model, results in
experiments/results/ktune-model) picks a target k per cell (machine, p, image size) from the
mean over its placements. Where the model's best two k are close, its pick is only as good as
its error, so SMPI settles them: for each cell at the chosen p (default 4,096 and 32,768) whose
second-best k is within --within (default 10%) of the best, this runs both k with SMPI for
the chosen placements (--seeds, default 1: placement 1 only, as SMPI costs 25-50 minutes a
simulation at these p here) and compares, placement by placement, the two engines' total_s and
their order of the two k. The SMPI points are exactly ktune.py's, so ktune's own SMPI records
(experiments/results/ktune) are reused, not run again.

Qualifying cells run in order of p, and within a p the machines take turns, each machine's
cells by image size (so each machine gets one before any gets two); --every-cell runs the cells
that do not qualify too, after the qualifying ones of their p (at a given p each machine and size
is one cell, and issue 13 asks for one confirmed cell per machine and size at 4,096); --max-cells
N stops after N cells (rerun with a larger N to go on; the sweep is resumable like every
study's). --list prints the plan and runs nothing.

Writes <out>/report.md (default experiments/results/confirm-smpi):
  - the plan: every cell at the chosen p, the model's best two k, their gap, and whether it
    qualifies;
  - per confirmed cell and placement: both engines' total_s for both k, the model's error,
    whether both order the two k the same, and the two k's gap in SMPI;
  - Table 1 in full, every cell of the paper's tables (144): the paper's target k, the model's
    (and how many placements it rests on), SMPI's where study 1 ran the whole row with SMPI,
    and SMPI's choice between the model's two where confirmed.
"""
import argparse
import os
import statistics
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

from radixk_exp import paper, study, sweep  # noqa: E402
from radixk_exp.study import parse_list  # noqa: E402
import ktune  # noqa: E402

RESULTS = os.path.join(HERE, "results")
# What chooses the cells to run (the report's plan is every cell at the default p either way).
GRID_OPTIONS = ("--machines", "--procs", "--sizes", "--max-cells", "--every-cell", "--smpi-cfg")
REPO = os.path.dirname(HERE)


def load_cells(folder, engine, cfg=None):
    """({(m, p, mp): {k: stats}}, {(m, p, mp, k, seed): total_s}) from a ktune results folder: the
    points run with SimGrid option `cfg` (a point's "cfg"; None: the default options only)."""
    path = os.path.join(folder, "results.jsonl")
    recs, per_seed = [], {}
    if not os.path.exists(path):
        return {}, per_seed
    for rec in sweep.read_results(path).values():
        pt = rec.get("point") or {}
        if rec.get("status") != "ok" or pt.get("lb") != "off" or pt.get("engine", "smpi") != engine:
            continue
        if pt.get("cfg") != cfg:
            continue
        r = (rec.get("records") or [{}])[0]
        if not r.get("ok", True) or "total_s" not in r:
            continue
        recs.append((pt, rec))
        per_seed[(pt["machine"], pt["procs"], pt["megapixels"], pt["k"], pt["seed"])] = r["total_s"]
    return ktune.aggregate(recs), per_seed


def cfg_variants(folder):
    """The SimGrid options (points' "cfg") that a results folder holds points of, sorted."""
    path = os.path.join(folder, "results.jsonl")
    if not os.path.exists(path):
        return []
    return sorted({(rec.get("point") or {}).get("cfg") for rec in sweep.read_results(path).values()} - {None})


def load_failed(folder):
    """{(m, p, mp, k, seed): (exit code, segfault?)} of the SMPI points a folder records as failed
    (radixk-sim exits 1 when smpirun fails; its log tail says whether SimGrid segfaulted)."""
    path = os.path.join(folder, "results.jsonl")
    out = {}
    if not os.path.exists(path):
        return out
    for rec in sweep.read_results(path).values():
        pt = rec.get("point") or {}
        if rec.get("status") == "ok" or pt.get("engine", "smpi") != "smpi" or "k" not in pt or pt.get("cfg"):
            continue
        tail = rec.get("log_tail") or ""
        segv = "Segmentation fault" in tail or "exited with 139" in tail
        out[(pt["machine"], pt["procs"], pt["megapixels"], pt["k"], pt.get("seed"))] = (rec.get("returncode"), segv)
    return out


def plan(model_cells, machines, procs, sizes, within):
    """Cells at the chosen p in run order, each with the model's best two k and their gap."""
    rows = []
    for p in procs:
        for mp in sizes:
            for m in machines:
                byk = model_cells.get((m, p, mp))
                if not byk:
                    rows.append({"cell": (m, p, mp), "ks": None, "gap": None, "qualifies": False})
                    continue
                ranked = sorted(byk, key=lambda k: byk[k]["mean"])
                gap = byk[ranked[1]]["mean"] / byk[ranked[0]]["mean"] - 1 if len(ranked) > 1 else None
                rows.append({"cell": (m, p, mp), "ks": ranked[:2], "gap": gap, "n": byk[ranked[0]]["n"],
                             "qualifies": gap is not None and gap <= within})
    return rows


def run_order(rows, every_cell=False):
    """The qualifying cells in the order they run: by p, and within a p the machines in turn,
    each machine's cells by image size (so every machine has a cell before any has two). With
    every_cell, a p's cells that do not qualify follow its qualifying ones, in the same turns."""
    out = []
    for p in sorted({r["cell"][1] for r in rows}):
        for wanted in (True, False) if every_cell else (True,):
            per = {}
            for r in rows:
                if r["ks"] and r["qualifies"] == wanted and r["cell"][1] == p:
                    per.setdefault(r["cell"][0], []).append(r)
            ms = sorted(per, key=lambda m: min(i for i, r in enumerate(rows) if r["cell"][0] == m))
            for i in range(max((len(v) for v in per.values()), default=0)):
                out += [per[m][i] for m in ms if i < len(per[m])]
    return out


def points_of(row, seeds, payload, cfg=None):
    """Study 1's own points for the cell's two k (ktune.build_points), so their keys are ktune's;
    with a SimGrid option `cfg`, the same points with "cfg" (radixk-sim --cfg), keys of their own."""
    m, p, mp = row["cell"]
    pts = ktune.build_points([m], {m: [p]}, [mp], row["ks"], seeds, payload)
    if cfg:
        for pt in pts:
            pt["cfg"] = cfg
    return pts


def pct(x):
    return "" if x is None else "%+.2f%%" % (100 * x)


def report(out, args, rows, model_seed, smpi_seed, model_cells, smpi_cells, ptab, seeds, failed=None,
           variants=None):
    failed = failed or {}
    variants = variants or {}  # {SimGrid option: {(m, p, mp, k, seed): total_s}}
    L = ["# SMPI confirmation of the model's k decisions, and Table 1 in full\n"]
    L.append("Written by `experiments/confirm.py` (issue 13, item 6). Model: `%s`; SMPI: this folder's "
             "`results.jsonl` and study 1's SMPI records (`%s`). A cell qualifies when the model's "
             "second-best k is within %.0f%% of its best (mean over its placements); both k then run "
             "with SMPI for placement(s) %s.\n" % (
                 os.path.relpath(args.model, REPO),
                 os.path.relpath(args.smpi_study, REPO), 100 * args.within,
                 ", ".join(map(str, seeds))))
    L.append("## The plan\n")
    L.append("| machine | p | MP | model's best two k | gap (model) | placements (model) | qualifies | SMPI runs |")
    L.append("|---|---|---|---|---|---|---|---|")
    confirmed = []
    for r in rows:
        m, p, mp = r["cell"]
        if r["ks"] is None:
            L.append("| %s | %d | %s | (no model results) | | | | |" % (m, p, mp))
            continue
        have = [(k, s) for k in r["ks"] for s in seeds if (m, p, mp, k, s) in smpi_seed]
        lost = [(k, s) for k in r["ks"] for s in seeds
                if (m, p, mp, k, s) in failed and (m, p, mp, k, s) not in smpi_seed]
        other = "".join(", %d with `%s`" % (n, cfg) for cfg, n in (
            (cfg, sum((m, p, mp, k, s) in got for k in r["ks"] for s in seeds)) for cfg, got in variants.items()) if n)
        L.append("| %s | %d | %s | %s | %s | %d | %s | %d of %d%s%s |" % (
            m, p, mp, ", ".join(map(str, r["ks"])), pct(r["gap"]), r["n"], "yes" if r["qualifies"] else "no",
            len(have), len(r["ks"]) * len(seeds), ", %d failed" % len(lost) if lost else "", other))
        if have:
            confirmed.append(r)
    L.append("")
    lost = sorted((key, rc) for key, rc in failed.items() if key not in smpi_seed)
    if lost:
        L.append("SMPI points recorded as failed (`--retry-failed` reruns them): " + "; ".join(
            "%s p=%d %s MP k=%d placement %s (exit code %s%s)" % (
                m, p, mp, k, s, rc,
                "; SimGrid segfaulted: its max-min solver at this scale, docs/scale.md" if segv else "")
            for (m, p, mp, k, s), (rc, segv) in lost) + ".\n")
    L.append("## Confirmed, placement by placement\n")
    L.append("total_s in ms; error = model / SMPI - 1; order: whether both engines rank the two k the "
             "same; SMPI gap: how much slower SMPI finds its worse k.\n")
    L.append("| machine | p | MP | placement | k | SMPI | model | error | order | SMPI gap |")
    L.append("|---|---|---|---|---|---|---|---|---|---|")
    errs, agree, pairs = [], 0, 0
    for r in confirmed:
        m, p, mp = r["cell"]
        for s in seeds:
            both = all((m, p, mp, k, s) in smpi_seed for k in r["ks"])
            for i, k in enumerate(r["ks"]):
                t = smpi_seed.get((m, p, mp, k, s))
                mt = model_seed.get((m, p, mp, k, s))
                if t is None:
                    continue
                e = mt / t - 1 if mt is not None else None
                if e is not None:
                    errs.append(abs(e))
                order = gap = ""
                if both and i == 0 and all((m, p, mp, kk, s) in model_seed for kk in r["ks"]):
                    st = [smpi_seed[(m, p, mp, kk, s)] for kk in r["ks"]]
                    mtt = [model_seed[(m, p, mp, kk, s)] for kk in r["ks"]]
                    same = (st[0] <= st[1]) == (mtt[0] <= mtt[1])
                    pairs += 1
                    agree += same
                    order = "same" if same else "**differs**"
                    gap = pct(max(st) / min(st) - 1)
                L.append("| %s | %d | %s | %d | %d | %.4f | %s | %s | %s | %s |" % (
                    m, p, mp, s, k, 1e3 * t, "%.4f" % (1e3 * mt) if mt is not None else "", pct(e), order, gap))
    L.append("")
    if errs:
        L.append("%d SMPI simulations: |error| median %.2f%%, worst %.2f%%; the two k in the same order in "
                 "%d of %d complete pairs.\n" % (len(errs), 100 * statistics.median(errs), 100 * max(errs), agree,
                                                  pairs))
    else:
        L.append("No SMPI simulation has finished yet.\n")
    for cfg, got in variants.items():
        L.append("## SMPI with `--cfg %s`\n" % cfg)
        L.append("Points run with this SimGrid option besides the project's (`radixk-sim --cfg`; why: "
                 "docs/scale.md, \"SimGrid's solver at thousands of flows per link\"). Where the same point "
                 "also ran with the default options, the two are compared: the option's cost in accuracy.\n")
        L.append("| machine | p | MP | placement | k | SMPI, this option | SMPI, default | option / default - 1 "
                 "| model | model error |")
        L.append("|---|---|---|---|---|---|---|---|---|---|")
        for key in sorted(got):
            m, p, mp, k, s = key
            t, d, mt = got[key], smpi_seed.get(key), model_seed.get(key)
            L.append("| %s | %d | %s | %s | %d | %.4f | %s | %s | %s | %s |" % (
                m, p, mp, s, k, 1e3 * t, "%.4f" % (1e3 * d) if d is not None else
                ("failed" if key in failed else ""), "%+.2e" % (t / d - 1) if d is not None else "",
                "%.4f" % (1e3 * mt) if mt is not None else "", pct(mt / t - 1) if mt is not None else ""))
        L.append("")
    L.append("## Table 1 in full\n")
    L.append("Every cell of the paper's tables. model: the model engine's target k (placements it rests "
             "on); SMPI: study 1's target k where its row ran with SMPI; confirmed: SMPI's faster of the "
             "model's two k at the placements run (blank: not run). Bold: agrees with the paper.\n")
    sizes = list(paper.SIZES_MP)
    L.append("| machine | p | " + " | ".join("%d MP: paper / model / SMPI / confirmed" % s for s in sizes) + " |")
    L.append("|---|---|" + "---|" * len(sizes))
    counts = {"model": [0, 0], "smpi": [0, 0]}
    any_short = False
    for m in sorted(ptab):
        for p in sorted(ptab[m]):
            cells = []
            for mp in sizes:
                pk = ptab[m][p].get(mp)
                parts = [str(pk) if pk is not None else "-"]
                for name, src in (("model", model_cells), ("smpi", smpi_cells)):
                    byk = src.get((m, p, mp))
                    if not byk or any(k not in byk for k in paper.k_values_for(p)):
                        parts.append("")
                        continue
                    best = min(byk, key=lambda k: byk[k]["mean"])
                    short = len({byk[k]["n"] for k in paper.k_values_for(p)}) > 1  # some k at fewer placements
                    if not short:
                        counts[name][1] += 1
                        counts[name][0] += best == pk
                    any_short = any_short or short
                    txt = "%d (%d)" % (best, byk[best]["n"]) if name == "model" else str(best)
                    parts.append(("**%s**" % txt if best == pk else txt) + ("‡" if short else ""))
                conf = ""
                row = next((r for r in rows if r["cell"] == (m, p, mp) and r["ks"]), None)
                if row:
                    wins = []
                    for s in seeds:
                        st = [smpi_seed.get((m, p, mp, k, s)) for k in row["ks"]]
                        mark = ""
                        for cfg, got in variants.items():  # a pair completed only with an option
                            if any(t is None for t in st) and all((m, p, mp, k, s) in got for k in row["ks"]):
                                st, mark = [got[(m, p, mp, k, s)] for k in row["ks"]], "†"
                        if all(t is not None for t in st):
                            wins.append("%d%s" % (row["ks"][0] if st[0] <= st[1] else row["ks"][1], mark))
                    conf = ",".join(wins)
                parts.append(conf)
                cells.append(" / ".join(parts))
            L.append("| %s | %d | %s |" % (m, p, " | ".join(cells)))
    L.append("")
    L.append("Cells with a complete row: model %d of 144 (%d agree with the paper), SMPI %d (%d agree).\n" % (
        counts["model"][1], counts["model"][0], counts["smpi"][1], counts["smpi"][0]))
    if any_short:
        L.append("‡: some k of the cell ran at fewer placements than the others (the rest failed, see the "
                 "study's report): its target is the best mean over the placements each k ran, and the cell "
                 "is not counted above.\n")
    if variants:
        L.append("†: SMPI's choice from points run with a SimGrid option (sections above), where the default "
                 "options did not complete the pair.\n")
    study.write_report(out, L, "confirm.py", args.argv)


def cell_of(point):
    """A confirmation point's cell (machine, p, image size)."""
    return point["machine"], point["procs"], point["megapixels"]


def main(argv=None, points_only=False):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--machines", help="comma list (default: intrepid,jaguar, the machines with rows at these p)")
    ap.add_argument("--procs", default="4096,32768", help="comma list of p (default 4096,32768)")
    ap.add_argument("--sizes", help="comma list of image sizes in MP (default 4,8,16,32)")
    ap.add_argument("--within", type=float, default=0.10,
                    help="a cell qualifies when the model's second k is within this fraction of its best "
                         "(default 0.10)")
    ap.add_argument("--seeds", default="1", help="comma list of placements to run with SMPI (default 1)")
    ap.add_argument("--every-cell", action="store_true",
                    help="also run the best two k of the cells that do not qualify, after the qualifying "
                         "ones of their p (issue 13 asks for at least one confirmed cell per machine and "
                         "size at 4,096, and at a given p each machine and size is one cell)")
    ap.add_argument("--max-cells", type=int, help="run at most this many cells (in plan order)")
    ap.add_argument("--smpi-cfg", metavar="KEY:VALUE",
                    help="run the planned SMPI points with this SimGrid option too (radixk-sim --cfg; e.g. "
                         "maxmin/precision:1e-3 where SimGrid 3.32's solver fails, docs/scale.md): points of "
                         "their own, reported beside the default ones, never mixed with them")
    ap.add_argument("--list", action="store_true", help="print the plan, run nothing")
    ap.add_argument("--model", default=os.path.join(RESULTS, "ktune-model"),
                    help="the model's study 1 folder (default experiments/results/ktune-model)")
    ap.add_argument("--smpi-study", default=os.path.join(RESULTS, "ktune"),
                    help="study 1's SMPI folder whose records are reused (default experiments/results/ktune)")
    study.common_args(ap)
    args = ap.parse_args(argv)
    args.argv = sys.argv[1:] if argv is None else list(argv)
    args.raw_argv = list(args.argv)
    if args.engine != "smpi":
        ap.error("--engine model: confirm.py confirms the model with SMPI; its SMPI side cannot be the model")
    if not 0 < args.within < 10:
        ap.error("--within %g: give a fraction such as 0.10 (10%%)" % args.within)
    ptab = paper.load_tables()
    machines = parse_list(args.machines, str) if args.machines else ["intrepid", "jaguar"]
    for m in machines:
        if m not in ptab:
            ap.error("unknown machine %r (the paper's tables have %s)" % (m, ", ".join(sorted(ptab))))
    procs = parse_list(args.procs)
    sizes = parse_list(args.sizes) if args.sizes else list(paper.SIZES_MP)
    seeds = parse_list(args.seeds)
    if not os.path.exists(os.path.join(args.model, "results.jsonl")):
        study.fail("no model results in %s: run experiments/ktune.py --engine model first "
                   "(e.g. --machines intrepid,jaguar --procs 4096)" % args.model)
    out = args.out or os.path.join(RESULTS, "confirm-smpi")
    runs = args.runs_dir or os.path.join(HERE, "runs", "confirm-smpi")
    model_cells, model_seed = load_cells(args.model, "model")
    rows = plan(model_cells, machines, procs, sizes, args.within)
    todo = run_order(rows, args.every_cell)
    if args.max_cells is not None:
        todo = todo[:args.max_cells]
    if args.smpi_cfg is not None and (":" not in args.smpi_cfg or args.smpi_cfg.startswith(":")):
        ap.error("--smpi-cfg %r: give a SimGrid option as KEY:VALUE, e.g. maxmin/precision:1e-3" % args.smpi_cfg)
    if points_only:  # every cell's points, for study.redraw_whole_grid (which compares cells)
        return [pt for r in rows if r["ks"] for pt in points_of(r, seeds, args.payload, None)]
    pts = [pt for r in todo for pt in points_of(r, seeds, args.payload, args.smpi_cfg)]
    if args.list:
        for r in rows:
            print("%-9s p=%-6d %2s MP  %-10s gap %-8s %s" % (
                r["cell"][0], r["cell"][1], r["cell"][2], ",".join(map(str, r["ks"] or [])) or "-",
                pct(r["gap"]), "run" if r in todo else ("qualifies" if r["qualifies"] else "")))
        print("%d SMPI simulations planned" % len(pts))
        return 0
    os.makedirs(out, exist_ok=True)
    smpi_results = os.path.join(args.smpi_study, "results.jsonl")
    if pts:
        study.preflight(args, out, runs, modules=())
        study.run(pts, out, runs, args, weight=ktune.weight,
                  row=lambda p: "%s p=%d %s MP" % (p["machine"], p["procs"], p["megapixels"]),
                  reuse=(smpi_results,) if os.path.exists(smpi_results) else ())
    whole = study.redraw_whole_grid(ap, args, main, pts, GRID_OPTIONS, key=cell_of)
    if whole is not None:
        return whole
    _, smpi_seed = load_cells(out, "smpi")
    smpi_cells, study_seed = load_cells(args.smpi_study, "smpi")
    for key, t in study_seed.items():
        smpi_seed.setdefault(key, t)
    variants = {cfg: load_cells(out, "smpi", cfg)[1] for cfg in cfg_variants(out)}
    report(out, args, rows, model_seed, smpi_seed, model_cells, smpi_cells, ptab, seeds, load_failed(out), variants)
    sys.stderr.write("report: %s\n" % os.path.join(out, "report.md"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
