#!/usr/bin/python3
"""Placement comparison (issue 10, item 5): does the rank placement change
the time or the target k?

Study 1's cells (synthetic images, every k in {2,4,...,128} with k <= p,
load balancing off, modeled payload, N random box placements `--seed`)
run under several rank placements (`radixk-sim --placement`): block (a
node filled before the next), cyclic (one rank per node per pass) and the
machine's default, read from its machine file
(platforms/machines/<machine>.json, `placement.policy`: intrepid a Blue
Gene/P mapping order, jaguar scattered, lens block, eureka cyclic). Per
machine, p and image size, the target k (lowest mean `total_s` over the
seeds, as study 1) under each placement, its time and O, the time relative
to the default placement and whether the target k moves.

Which placements run at each (machine, p): block, cyclic and the default,
each name once. Before any simulation, each is tried with `radixk-sim
--dry-run` (a fraction of a second, no simulation): one the machine's
topology cannot hold (e.g. a Blue Gene/P order on a flat network) is refused
by radixk-sim and skipped with its message; one whose rank-to-node map (the
run's hostfile) is the default's is not simulated again (the same map gives
the same simulation), and the report says so. The checks are kept in
<out>/placements.json (keyed by the machine file's hash), so --report-only
needs no simulator.

Every point names its placement explicitly (`placement` key), so no record
is shared with study 1's results, whose keys do not say which model drew
them.

Variants:
  --quick   every machine, p in {8, 16, 32}, 8 MP, 1 seed (about a minute
            with 1 job on this machine)
  (full)    every machine, p in {8, 16, 32, 64, 128}, 8 and 32 MP, 3 seeds.
            Resumable: rerun the same command to continue.

Outputs (default experiments/results/placement[-quick]/):
  results.jsonl      one record per simulation (resumable)
  placements.json    the dry-run checks (which placements ran, and why not)
  cells.csv          per (machine, p, MP, placement): target k, time, O,
                     ratio to the default, target moved
  placement.png      target-k time vs p per placement, one panel per machine
                     and size, target k written at each point
  report.md
"""

import argparse
import concurrent.futures
import csv
import hashlib
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

import ktune  # noqa: E402
from radixk_exp import paper, study, sweep  # noqa: E402

MACHINES = ("intrepid", "jaguar", "lens", "eureka")
PROCS = (8, 16, 32, 64, 128)
QUICK_PROCS = (8, 16, 32)
SIZES = (8, 32)
QUICK_SIZES = (8,)
ALTERNATIVES = ("block", "cyclic")
MACHINES_DIR = os.path.join(sweep.REPO, "platforms", "machines")


# -- the machine's default placement ---------------------------------------------

def machine_file(machine, machines_dir=MACHINES_DIR):
    return os.path.join(machines_dir, machine + ".json")


def default_placement(machine, machines_dir=MACHINES_DIR):
    """The machine file's placement.policy (e.g. "XYZT", "scattered")."""
    path = machine_file(machine, machines_dir)
    try:
        with open(path, encoding="utf-8") as f:
            doc = json.load(f)
    except (OSError, ValueError) as e:
        raise sweep.SetupError("cannot read the machine file %s (%s): pass a machine of platforms/machines/"
                               % (sweep.shown(path), e))
    pol = doc.get("placement", {}).get("policy") if isinstance(doc.get("placement"), dict) else None
    if not isinstance(pol, str) or not pol:
        raise sweep.SetupError("%s has no placement.policy (expected e.g. \"placement\": {\"policy\": \"block\", "
                               "...}, schema radixk-machine/2)" % sweep.shown(path))
    return pol


def machine_hash(machine, machines_dir=MACHINES_DIR):
    with open(machine_file(machine, machines_dir), "rb") as f:
        return hashlib.sha1(f.read()).hexdigest()[:16]


def candidates(default):
    """Placements to try, the default first, each name once."""
    out = [default]
    for p in ALTERNATIVES:
        if p != default:
            out.append(p)
    return out


# -- dry-run checks: refused placements and identical rank-to-node maps ---------

def dry_run(sim, machine, procs, placement, tmp):
    """("ok", sha1 of the hostfile) or ("refused", radixk-sim's message)."""
    run = tempfile.mkdtemp(prefix="%s-p%d-%s-" % (machine, procs, placement), dir=tmp)
    cmd = [sim, "--machine", machine, "--procs", str(procs), "--placement", placement, "--dry-run",
           "--run-dir", run]
    try:
        r = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, timeout=120)
    except (OSError, subprocess.TimeoutExpired) as e:
        raise sweep.RunnerError("radixk-sim --dry-run did not run (%s): %s" % (e, " ".join(cmd)))
    text = r.stdout.decode("utf-8", "replace").strip()
    if r.returncode != 0:
        lines = [l for l in text.splitlines() if l.strip()]
        msg = next((l for l in reversed(lines) if "error" in l), lines[-1] if lines else "exit %d" % r.returncode)
        return "refused", msg.split("error: ", 1)[-1].strip()
    hf = os.path.join(run, "hostfile")
    if not os.path.exists(hf):
        raise sweep.RunnerError("radixk-sim --dry-run wrote no hostfile in its run folder: %s" % " ".join(cmd))
    with open(hf, "rb") as f:
        return "ok", hashlib.sha1(f.read()).hexdigest()


def read_checks(path):
    try:
        with open(path, encoding="utf-8") as f:
            doc = json.load(f)
        return doc if isinstance(doc, dict) else {}
    except (OSError, ValueError):
        return {}


def write_json_atomic(path, doc):
    tmp = path + ".tmp"
    with open(tmp, "w", encoding="utf-8") as f:
        json.dump(doc, f, indent=1, sort_keys=True)
        f.write("\n")
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def check_placements(machines, procs, checks_path, sim=None, machines_dir=MACHINES_DIR, runner=dry_run, jobs=1):
    """{(machine, p): [(placement, status, detail)]}, the default first.
    status: "run" (simulated), "same" (same rank-to-node map as the default:
    not simulated; detail = the default), "refused" (radixk-sim refuses it:
    detail = its message), "unchecked" (no simulator and no stored check:
    simulated by name). Stored checks are reused while the machine file's
    hash is the same; new ones run `jobs` at a time."""
    doc = read_checks(checks_path)
    store = doc.setdefault("checks", {})
    info = {m: (default_placement(m, machines_dir), machine_hash(m, machines_dir)) for m in machines}
    todo = []
    for m in machines:
        default, h = info[m]
        for p in procs[m]:
            for pl in candidates(default):
                c = store.get("%s|%d|%s" % (m, p, pl))
                if c is None or c.get("machine_sha1") != h:
                    todo.append((m, p, pl))
    if todo and sim:
        tmp = tempfile.mkdtemp(prefix="radixk-placement-")
        try:
            with concurrent.futures.ThreadPoolExecutor(max_workers=max(1, jobs)) as ex:
                done = list(ex.map(lambda t: runner(sim, t[0], t[1], t[2], tmp), todo))
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
        for (m, p, pl), (status, detail) in zip(todo, done):
            store["%s|%d|%s" % (m, p, pl)] = {"machine_sha1": info[m][1], "status": status, "detail": detail}
        write_json_atomic(checks_path, doc)
    out = {}
    for m in machines:
        default, h = info[m]
        for p in procs[m]:
            res = {}
            for pl in candidates(default):
                c = store.get("%s|%d|%s" % (m, p, pl))
                res[pl] = c if c is not None and c.get("machine_sha1") == h else None
            dflt = res[default]
            rows = []
            for pl in candidates(default):
                c = res[pl]
                if c is None:
                    rows.append((pl, "unchecked", ""))
                elif c["status"] == "refused":
                    rows.append((pl, "refused", c["detail"]))
                elif pl != default and dflt is not None and dflt["status"] == "ok" and c["detail"] == dflt["detail"]:
                    rows.append((pl, "same", default))
                else:
                    rows.append((pl, "run", ""))
            out[(m, p)] = rows
    return out


# -- points and aggregation -------------------------------------------------------

def build_points(plan, sizes, kvals, seeds, payload):
    """Study 1's points for every (machine, p) of the plan and every placement
    that runs there, placement named explicitly."""
    pts = []
    for (m, p), rows in plan.items():
        for mp in sizes:
            for pl, status, _ in rows:
                if status not in ("run", "unchecked"):
                    continue
                for k in paper.k_values_for(p, kvals):
                    for s in seeds:
                        pts.append({"machine": m, "procs": p, "megapixels": mp, "k": k, "lb": "off", "seed": s,
                                    "payload": payload, "placement": pl})
    return pts


def copy_default_records(pts, defaults, results, sources):
    """Copy into results the successful records of the default-placement
    points that a study-1 results file holds: the same simulation without an
    explicit --placement (same options otherwise; radixk-sim gives the
    machine's default then). Only for sources drawn by the same model as this
    run (keys do not say which model; records whose input files changed since, sweep.stale, are
    not copied). Returns how many were copied."""
    if not sources:
        return 0
    found = {}
    for src in sources:
        for k, r in sweep.read_results(src).items():
            if r.get("status") == "ok" and k not in found and not sweep.stale(r):
                found[k] = (src, r)
    done = sweep.read_results(results)
    base = os.path.dirname(os.path.abspath(results))
    new = []
    for pt in pts:
        if pt["placement"] != defaults.get(pt["machine"]):
            continue
        key = sweep.point_key(pt)
        if done.get(key, {}).get("status") == "ok":
            continue
        bare = {k: v for k, v in pt.items() if k != "placement"}
        hit = found.get(sweep.point_key(bare))
        if hit is not None:
            new.append(dict(hit[1], key=key, point=pt, reused_from=os.path.relpath(os.path.abspath(hit[0]), base)))
    os.makedirs(base, exist_ok=True)
    sweep.append_records(results, new)
    return len(new)


def cells_by_placement(recs, kvals, nseeds):
    """{placement: (cells, targets)} with ktune's aggregate and targets."""
    groups = {}
    for pt, rec in recs:
        groups.setdefault(pt["placement"], []).append((pt, rec))
    out = {}
    for pl, rr in groups.items():
        cells = ktune.aggregate(rr)
        expected = {key: (paper.k_values_for(key[1], kvals), nseeds) for key in cells}
        out[pl] = (cells, ktune.targets(cells, expected))
    return out


def compare(plan, by_pl, sizes):
    """Rows per (machine, p, MP, placement): the placement's target next to the default's.
    ratio = target-k time / the default's target-k time; at_default_k = this
    placement's time at the default's target k / the default's time there."""
    rows = []
    for (m, p), plrows in plan.items():
        default = plrows[0][0]
        for mp in sizes:
            key = (m, p, mp)
            d = by_pl.get(default, ({}, {}))
            dt = d[1].get(key)
            for pl, status, detail in plrows:
                r = {"machine": m, "procs": p, "megapixels": mp, "placement": pl, "default": default,
                     "status": status, "detail": detail, "k": None}
                src = pl if status in ("run", "unchecked") else (default if status == "same" else None)
                t = by_pl.get(src, ({}, {}))[1].get(key) if src else None
                if t is not None:
                    cells = by_pl[src][0][key]
                    r.update({"k": t["k"], "ks": ktune.fmt_ks(t["stats"]["ks"]), "time_s": t["stats"]["mean"],
                              "O": t["stats"]["O_mean"], "complete": t["complete"], "n": t["stats"]["n"]})
                    if dt is not None:
                        r["ratio"] = t["stats"]["mean"] / dt["stats"]["mean"]
                        r["k_moved"] = t["k"] != dt["k"]
                        dk = dt["k"]
                        if dk in cells:
                            r["at_default_k"] = cells[dk]["mean"] / d[0][key][dk]["mean"]
                        r["both_complete"] = t["complete"] and dt["complete"]
                rows.append(r)
    return rows


# -- outputs -------------------------------------------------------------------

def write_csv(out, rows):
    cols = ["machine", "procs", "megapixels", "placement", "default", "status", "target_k", "ks", "time_s", "O",
            "ratio_to_default", "time_at_default_k_ratio", "target_moved", "complete"]
    with open(os.path.join(out, "cells.csv"), "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(cols)
        for r in rows:
            def g(k, fmt="%s"):
                v = r.get(k)
                return "" if v is None else (fmt % v)
            w.writerow([r["machine"], r["procs"], r["megapixels"], r["placement"], r["default"], r["status"],
                        g("k"), g("ks"), g("time_s", "%.6g"), g("O", "%.4f"), g("ratio", "%.4f"),
                        g("at_default_k", "%.4f"),
                        "" if r.get("k_moved") is None else int(r["k_moved"]),
                        "" if r.get("complete") is None else int(r["complete"])])


def plot(path, rows, machines, sizes):
    plt = study.pyplot()
    from matplotlib.ticker import FixedLocator, FormatStrFormatter, NullLocator
    ms = [m for m in machines if any(r["machine"] == m and r.get("k") is not None for r in rows)]
    if not ms:
        return False
    fig, axes = plt.subplots(len(sizes), len(ms), figsize=(4.2 * len(ms), 3.6 * len(sizes)), squeeze=False,
                             constrained_layout=True)
    for i, mp in enumerate(sizes):
        for j, m in enumerate(ms):
            ax = axes[i][j]
            pls = []
            for r in rows:
                if r["machine"] == m and r["placement"] not in pls:
                    pls.append(r["placement"])
            for n, pl in enumerate(pls):
                rr = sorted((r for r in rows if r["machine"] == m and r["megapixels"] == mp and r["placement"] == pl
                             and r["status"] in ("run", "unchecked") and r.get("k") is not None),
                            key=lambda r: r["procs"])
                if not rr:
                    continue
                xs = [r["procs"] * (1 + 0.05 * (n - 1)) for r in rr]
                ys = [1e3 * r["time_s"] for r in rr]
                ax.plot(xs, ys, marker=study.MARKS[n % 4], color=study.COLOURS[n % 4],
                        label=pl + (" (default)" if n == 0 else ""))
                for x, y, r in zip(xs, ys, rr):
                    ax.annotate("k=%d" % r["k"], (x, y), textcoords="offset points", xytext=(3, 3 + 7 * n),
                                fontsize=6, color=study.COLOURS[n % 4])
            ax.set_xscale("log", base=2)
            ax.set_yscale("log")
            ps = sorted({r["procs"] for r in rows if r["machine"] == m})
            ax.xaxis.set_major_locator(FixedLocator(ps))
            ax.xaxis.set_major_formatter(FormatStrFormatter("%d"))
            ax.xaxis.set_minor_locator(NullLocator())
            ax.yaxis.set_major_formatter(FormatStrFormatter("%g"))
            ax.yaxis.set_minor_formatter(FormatStrFormatter("%g"))
            ax.set_xlabel("p (ranks)")
            ax.set_ylabel("target-k time (ms, simulated)")
            ax.set_title("%s, %g MP" % (m, mp), fontsize=9)
            ax.legend(fontsize=7)
    fig.suptitle("Time at the target k per placement (k written at each point; placements with the default's "
                 "rank-to-node map not drawn)", fontsize=10)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return True


def _ms(x):
    return "%.2f" % (1e3 * x)


def report(out, args, pts, plan, rows, machines, procs, sizes, seeds, kvals, drew):
    L = []
    subset = any((args.machines, args.procs, args.sizes, args.seeds, args.k))
    L.append("# Placement comparison (issue 10, item 5): %s\n" % (
        ("quick variant" + (" (options changed)" if subset else "")) if args.quick
        else ("a subset of the full grid" if subset else "full variant")))
    L.append("Generated by `experiments/placement.py %s` on %s.\n" % (" ".join(args.argv),
                                                                    time.strftime("%Y-%m-%d %H:%M")))
    L.append("Setup: study 1's cells (synthetic checkerboard images, bounding boxes and RLE on, load balancing "
             "off, payload `%s`, seeds %s, every k of %s with k <= p; the target k is the k with the lowest mean "
             "`total_s` over the seeds) under the rank placements block, cyclic and the machine's default "
             "(`placement.policy` of platforms/machines/<machine>.json), given to radixk-sim as `--placement`. "
             "Sizes %s MP; p: %s.\n"
             % (args.payload, ",".join(map(str, seeds)), "{" + ",".join(map(str, kvals)) + "}",
                ", ".join("%g" % s for s in sizes),
                "; ".join("%s %s" % (m, ",".join(map(str, procs[m]))) for m in machines)))
    got = sweep.records_for(pts, os.path.join(out, "results.jsonl"))
    copied = {}
    for _, rec in got:
        if rec.get("reused_from"):
            copied[rec["reused_from"]] = copied.get(rec["reused_from"], 0) + 1
    L.append("Simulations: %d of %d successful in `results.jsonl`%s.\n" % (
        len(got), len(pts), "; of them copied from study 1's records of the same simulations (default placement, "
        "`--reuse-from`): %s" % ", ".join("%d from `%s`" % (n, f) for f, n in sorted(copied.items()))
        if copied else ""))
    L += study.invocations_md(out)
    L += study.coverage_md(out, pts)

    L.append("## Placements per machine and p\n")
    L.append("Each placement was first tried with `radixk-sim --dry-run` (`placements.json`): `run` = simulated; "
             "`same map` = its rank-to-node map (the run's hostfile) is the default's, so it is the same "
             "simulation and is not run again (its row below repeats the default's numbers); `refused` = "
             "radixk-sim refuses it on this machine (its message); `unchecked` = no stored check and no "
             "simulator (simulated by name).\n")
    L.append("| machine | default | p | " + " | ".join("placement %d" % (i + 1) for i in range(3)) + " |")
    L.append("|---|---|---|---|---|---|")
    for (m, p), plrows in plan.items():
        cells = []
        for pl, st, det in plrows:
            cells.append("%s: %s" % (pl, {"run": "run", "same": "same map as %s" % det, "refused": "refused (%s)" % det,
                                          "unchecked": "unchecked"}[st]))
        cells += [""] * (3 - len(cells))
        L.append("| %s | %s | %d | %s |" % (m, plrows[0][0], p, " | ".join(cells)))
    L.append("")

    L.append("## Summary per machine\n")
    L.append("Over the cells (p, size) where the placement and the default both have a target (every k with every "
             "seed: `complete`; incomplete cells are counted apart). `time ratio` = the placement's target-k time / "
             "the default's target-k time (> 1: slower than the default); `target moved` = cells where its "
             "target k differs from the default's. Placements with the default's map are left out here.\n")
    defaults = {r["machine"]: r["default"] for r in rows}
    L.append("| machine | default | placement | cells | time ratio min-max (geo. mean) | target moved | "
             "incomplete cells |")
    L.append("|---|---|---|---|---|---|---|")
    for m in machines:
        pls = []
        for r in rows:
            if r["machine"] == m and r["placement"] != r["default"] and r["placement"] not in pls:
                pls.append(r["placement"])
        for pl in pls:
            rr = [r for r in rows if r["machine"] == m and r["placement"] == pl and r["status"] in ("run", "unchecked")
                  and r.get("ratio") is not None]
            comp = [r for r in rr if r["both_complete"]]
            if comp:
                ratios = [r["ratio"] for r in comp]
                gm = math.exp(sum(math.log(x) for x in ratios) / len(ratios))
                rng = "%.3f-%.3f (%.3f)" % (min(ratios), max(ratios), gm)
                moved = "%d of %d" % (sum(r["k_moved"] for r in comp), len(comp))
            else:
                rng, moved = "-", "-"
            same = sum(1 for r in rows if r["machine"] == m and r["placement"] == pl and r["status"] == "same")
            L.append("| %s | %s | %s | %d%s | %s | %s | %d |" % (
                m, defaults[m], pl, len(comp),
                " (+%d same map)" % same if same else "", rng, moved, len(rr) - len(comp)))
    L.append("")
    if drew:
        L.append("![target-k time per placement](placement.png)\n")

    L.append("## Per machine, p and size\n")
    L.append("Each placement: **target k** (rounds that ran) — time at the target k (ms), O at the target k; "
             "`x` = its time / the default's target-k time; `@k` = its time at the default's target k / the "
             "default's time there (the placement alone, same k); `moved` when its target k differs from the "
             "default's; `(incomplete)` when some k or seeds have not run yet.\n")
    for m in machines:
        mrows = [r for r in rows if r["machine"] == m]
        if not mrows:
            continue
        pls = []
        for r in mrows:
            if r["placement"] not in pls:
                pls.append(r["placement"])
        L.append("### %s (default %s)\n" % (m, mrows[0]["default"]))
        L.append("| p | MP | " + " | ".join(pl + (" (default)" if i == 0 else "") for i, pl in enumerate(pls)) + " |")
        L.append("|---|---|" + "---|" * len(pls))
        for p in procs[m]:
            for mp in sizes:
                cells = []
                for pl in pls:
                    r = next((x for x in mrows if x["procs"] == p and x["megapixels"] == mp and x["placement"] == pl),
                             None)
                    if r is None:
                        cells.append("")
                    elif r["status"] == "refused":
                        cells.append("refused")
                    elif r.get("k") is None:
                        cells.append("not run yet")
                    else:
                        s = "**%d** (%s) — %s ms, O %.2f" % (r["k"], r["ks"], _ms(r["time_s"]), r["O"])
                        if r["status"] == "same":
                            s = "same map as %s: %s" % (r["default"], s)
                        elif pl != r["default"] and r.get("ratio") is not None:
                            s += "; x%.3f" % r["ratio"]
                            if r.get("at_default_k") is not None:
                                s += ", @k x%.3f" % r["at_default_k"]
                            if r["k_moved"]:
                                s += ", moved"
                        if not r["complete"]:
                            s += " (incomplete)"
                        cells.append(s)
                L.append("| %d | %g | %s |" % (p, mp, " | ".join(cells)))
        L.append("")
    L.append("## Next to the paper\n")
    L.append("The paper reports no placement comparison, and our notes on it (`../shared/paper/METHOD.md`) give "
             "no placement; the defaults are the launchers' documented ones, with their sources in the machine "
             "files and `../shared/paper/MACHINES.md`. So nothing here is compared with a published number and "
             "nothing was tuned to agree; study 1 (`ktune.py`, default placement) is the comparison with "
             "Table 1.\n")
    L += study.failures_md(out, pts)
    study.write_report(out, L, "placement.py", args.argv)


def main(argv=None, points_only=False):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="p in {8,16,32}, 8 MP, 1 seed (see above)")
    ap.add_argument("--machines", help="comma list (default: all four)")
    ap.add_argument("--procs", help="comma list of p for every machine (default 8,16,32,64,128; quick 8,16,32)")
    ap.add_argument("--sizes", help="comma list of image sizes in MP (default 8,32; quick 8)")
    ap.add_argument("--k", help="comma list of k to try (default 2,4,8,16,32,64,128)")
    ap.add_argument("--seeds", type=int, help="random box placements per cell (default 3; quick 1)")
    ap.add_argument("--reuse-from", action="append", metavar="RESULTS",
                    help="a study-1 results.jsonl drawn by the same model (e.g. experiments/results/ktune/results.jsonl "
                         "after its node-model rerun): its records of the default placement's points are copied "
                         "(marked reused_from) instead of simulated again; repeatable. Keys do not say which model "
                         "drew a record, so never name one of another model")
    study.common_args(ap)
    args = ap.parse_args(argv)
    args.raw_argv = sys.argv[1:] if argv is None else list(argv)
    args.argv = study.portable_argv(args.raw_argv)

    name = "placement-quick" if args.quick else "placement"
    name = study.engine_name(name, args)
    out = args.out or os.path.join(HERE, "results", name)
    runs = args.runs_dir or os.path.join(HERE, "runs", name)
    study.preflight(args, out, runs)
    machines = study.parse_list(args.machines, str) if args.machines else list(MACHINES)
    for m in machines:
        if not os.path.exists(machine_file(m)):
            ap.error("unknown machine %r: no %s (the machines are %s)" % (
                m, sweep.shown(machine_file(m)),
                ", ".join(sorted(f[:-5] for f in os.listdir(MACHINES_DIR) if f.endswith(".json")))))
    procs_list = study.parse_list(args.procs) if args.procs else list(QUICK_PROCS if args.quick else PROCS)
    if any(p < 2 for p in procs_list):
        ap.error("--procs %s: every p must be at least 2" % args.procs)
    procs = {m: procs_list for m in machines}
    sizes = [study.num(s) for s in (study.parse_list(args.sizes, float) if args.sizes
                                    else (QUICK_SIZES if args.quick else SIZES))]
    kvals = study.parse_list(args.k) if args.k else list(paper.K_VALUES)
    nseeds = args.seeds or (1 if args.quick else 3)
    if nseeds < 1:
        ap.error("--seeds %d: give at least 1" % nseeds)
    seeds = list(range(1, nseeds + 1))

    try:
        plan = check_placements(machines, procs, os.path.join(out, "placements.json"),
                                sim=None if args.report_only else args.sim, jobs=args.jobs)
    except (sweep.SetupError, sweep.RunnerError) as e:
        study.fail(str(e))
    pts = build_points(plan, sizes, kvals, seeds, args.payload)
    pts = study.with_engine(pts, args)  # the keys radixk-sim's records carry (model: + engine)
    if points_only:  # the whole grid's points, for study.redraw_whole_grid
        return pts
    for src in args.reuse_from or ():
        if not os.path.isfile(src):
            study.fail("--reuse-from %s: no such file (give a study-1 results.jsonl)" % src)
    if args.reuse_from and not args.report_only:
        n = copy_default_records(pts, {m: plan[(m, procs[m][0])][0][0] for m in machines},
                                 os.path.join(out, "results.jsonl"), args.reuse_from)
        sys.stderr.write("copied %d record(s) of the default placement from %s\n"
                         % (n, ", ".join(study.portable_argv(args.reuse_from))))
    recs = study.run(pts, out, runs, args, weight=ktune.weight,
                     row=lambda p: "%s p=%d %s" % (p["machine"], p["procs"], p["placement"]))
    whole = study.redraw_whole_grid(ap, args, main, pts)
    if whole is not None:
        return whole
    if not recs:
        sys.stderr.write("no results yet in %s\n" % os.path.join(out, "results.jsonl"))
        return 1
    by_pl = cells_by_placement(recs, kvals, nseeds)
    rows = compare(plan, by_pl, sizes)
    write_csv(out, rows)
    drew = plot(os.path.join(out, "placement.png"), rows, machines, sizes)
    report(out, args, pts, plan, rows, machines, procs, sizes, seeds, kvals, drew)
    sys.stderr.write("report: %s\n" % os.path.join(out, "report.md"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
