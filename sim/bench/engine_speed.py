#!/usr/bin/python3
"""Speed benchmark of the model engine (issue 13, item 4; run by hand, not in CI).

Default mode: `radixk-sim --engine model` on the intrepid and jaguar models,
64 MP synthetic images, k auto, balancing auto, modeled payload, at p = 1K,
4K, 32K, 128K and 1M, one simulation at a time. Each run's wall time, user
and system CPU and peak memory (the max RSS of the process tree, from
os.wait4: the model has no SMPI shared mappings, so RSS is its memory) are
recorded with the machine it ran on (lscpu model, cores, memory, load
average before and after the run) and the commit. Targets (issue 13):
32,768 ranks in < 10 s and < 2 GiB; 1,048,576 ranks in < 5 min and < 16 GiB.

  sim/bench/engine_speed.py                                  # the p list above
  sim/bench/engine_speed.py --procs 1024,32768 --machines jaguar
  sim/bench/engine_speed.py --table1                         # the Table 1 grid, 2 jobs

--table1 times study 1's whole grid (every machine's paper rows, 4 sizes,
every k, 5 seeds: 4,240 simulations) with the model and 2 jobs, in a fresh
folder so nothing is skipped: through `experiments/ktune.py --engine model`
when ktune has that option, else by running the same points (ktune's own
build_points, plus "engine": "model") through the sweep runner. Target:
< 30 min. --machines and --procs restrict that grid too.

The machine files limit p (radixk-sim refuses more before it starts: intrepid 40,960 nodes of
up to 4 ranks, jaguar 224,256 ranks): 1M ranks need a larger machine file (--machines FILE.json)
or --sim-arg options; a refused run is recorded with its exit status and log tail.
A machine BASE@XxYxZ (e.g. jaguar@42x53x40, 89,040 nodes of 12: 1,068,480 ranks) is a what-if:
the built-in torus machine BASE with its torus grown to X x Y x Z nodes and nothing else changed
(node, links, routers, NIC, placement policy); its file is written into the runs folder.

  sim/bench/engine_speed.py --machines jaguar@42x53x40 --procs 1048576

Each finished run is appended at once to <out>.jsonl (JSON lines); a rerun
skips (machine, p) already recorded with exit status 0 (--again reruns
them); <out>.md (a markdown table, targets PASS/FAIL, growth with p) and
<out>.png are rewritten from the whole file after every run.
"""

import argparse
import json
import math
import os
import platform
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.normpath(os.path.join(HERE, "..", ".."))
EXPERIMENTS = os.path.join(REPO, "experiments")
sys.path.insert(0, EXPERIMENTS)

from radixk_exp import paper, study, sweep  # noqa: E402

DEFAULT_PROCS = (1024, 4096, 32768, 131072, 1048576)
DEFAULT_MACHINES = ("intrepid", "jaguar")
MIB = 1024.0 * 1024.0
# issue 13's targets: p -> (seconds, GiB)
TARGETS = {32768: (10.0, 2.0), 1048576: (300.0, 16.0)}
TABLE1_POINTS = 4240
TABLE1_TARGET_S = 30 * 60.0


# -- the machine this runs on ----------------------------------------------------
def host_info():
    info = {"cores": os.cpu_count(), "python": platform.python_version(), "kernel": platform.release()}
    try:
        out = subprocess.run(["lscpu"], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True).stdout
        for line in out.splitlines():
            k, _, v = line.partition(":")
            if k.strip() in ("Model name", "Thread(s) per core", "Core(s) per socket", "Socket(s)", "CPU(s)"):
                info[k.strip()] = v.strip()
    except OSError:
        pass
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemTotal:"):
                    info["mem_total_gib"] = round(int(line.split()[1]) / MIB, 1)
    except OSError:
        pass
    return info


def commit_info(sim):
    """The commit of the git checkout the simulator's folder lies in (its
    build: <checkout>/build/sim/radixk-sim) and whether tracked files differ
    from it; None when it is in no checkout."""
    where = os.path.dirname(os.path.abspath(sim))

    def git(*a):
        try:
            r = subprocess.run(["git", "-C", where] + list(a), stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                               text=True)
            return r.stdout.strip() if r.returncode == 0 else None
        except OSError:
            return None
    head = git("rev-parse", "HEAD")
    dirty = git("status", "--porcelain", "--untracked-files=no")
    return {"commit": head, "dirty": bool(dirty) if dirty is not None else None}


def load():
    return [round(x, 2) for x in os.getloadavg()]


# -- one measured child -------------------------------------------------------------
def measure(cmd, log, timeout=None, env=None):
    """Run cmd (stdout and stderr to log) in its own process group; return
    (exit status, wall s, user s, sys s, peak RSS MiB of the process tree).
    The RSS is ru_maxrss of os.wait4 on the child: the largest of the child's
    and its waited-for descendants'."""
    with open(log, "w") as lf:
        lf.write("$ " + " ".join(cmd) + "\n")
        lf.flush()
        t0 = time.time()
        proc = subprocess.Popen(cmd, stdout=lf, stderr=subprocess.STDOUT, start_new_session=True, env=env)
        timer = None
        if timeout:
            def kill():
                try:
                    os.killpg(proc.pid, signal.SIGKILL)
                except (ProcessLookupError, PermissionError):
                    pass
            timer = threading.Timer(timeout, kill)
            timer.start()
        try:
            _, status, ru = os.wait4(proc.pid, 0)
        except KeyboardInterrupt:
            os.killpg(proc.pid, signal.SIGKILL)
            os.wait4(proc.pid, 0)
            raise
        finally:
            if timer:
                timer.cancel()
        wall = time.time() - t0
        proc.returncode = os.waitstatus_to_exitcode(status)  # so Popen does not wait again
    rc = proc.returncode
    if rc < 0:
        rc = 128 - rc
    return rc, wall, ru.ru_utime, ru.ru_stime, ru.ru_maxrss / 1024.0


def tail(path, n=20):
    try:
        with open(path, errors="replace") as f:
            return "\n".join(f.read().splitlines()[-n:])
    except OSError:
        return ""


def check_model_sim(sim):
    """The simulator's absolute path, or SetupError unless it offers --engine."""
    sim = sweep.check_sim(sim)
    text = subprocess.run([sim, "--help"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                          timeout=60).stdout.decode("utf-8", "replace")
    if not re.search(r"--engine\b", text):
        raise sweep.SetupError("radixk-sim at %s has no --engine option (issue 13's model engine): build one "
                               "that has it (bash scripts/build.sh) or pass --sim" % sweep.shown(sim))
    return sim


def capacity(machine):
    import autotune
    if "@" in machine:
        try:
            spec = grown_torus(machine)
        except ValueError:
            return None
        return spec["nodes"]["value"] * spec["node"]["ranks_per_node"]["value"]
    try:
        return autotune.capacity(autotune.resolve_machine(machine)[1])
    except SystemExit:
        return None


def grown_torus(name):
    """The machine description of BASE@XxYxZ: built-in BASE (a 3D torus) grown to X x Y x Z nodes.

    ValueError names what is wrong with the name."""
    base, _, dims_text = name.partition("@")
    path = os.path.join(REPO, "platforms", "machines", base + ".json")
    if not os.path.exists(path):
        raise ValueError("%s: no built-in machine %r (platforms/machines/)" % (name, base))
    try:
        dims = [int(x) for x in dims_text.split("x")]
    except ValueError:
        dims = []
    if len(dims) != 3 or min(dims) < 2:
        raise ValueError("%s: give the torus as XxYxZ, three integers >= 2 (e.g. jaguar@42x53x40)" % name)
    with open(path) as f:
        spec = json.load(f)
    topo = spec.get("network", {}).get("topology", {})
    if topo.get("kind") != "torus3d":
        raise ValueError("%s: %s is not a 3D torus (its topology is %r)" % (name, base, topo.get("kind")))
    old = "x".join(str(d) for d in topo["dims"])
    nodes = dims[0] * dims[1] * dims[2]
    what_if = "what-if (sim/bench/engine_speed.py): %s's %s torus grown to %s, nothing else changed" % (base, old, dims_text)
    spec["name"] = "%s-%s" % (base, dims_text)
    spec["description"] = "What-if, not a real machine: %s with its torus grown to %s nodes. %s" % (
        base, dims_text, spec.get("description", ""))
    topo["dims"] = dims
    topo["source"] = what_if + "; the base's: " + topo.get("source", "")
    spec["nodes"] = {"value": nodes, "unit": "nodes", "source": what_if}
    return spec


def machine_arg(m, runs_dir):
    """radixk-sim's --machine for m: a built-in name or file as given, BASE@XxYxZ written out."""
    if "@" not in m:
        return m
    spec = grown_torus(m)
    path = os.path.join(runs_dir, spec["name"] + ".json")
    with open(path, "w") as f:
        json.dump(spec, f, indent=1)
    return path


def portable(cmd):
    return " ".join(study.portable_argv(cmd))


# -- the p series ---------------------------------------------------------------------
def read_jsonl(path):
    out = []
    if os.path.exists(path):
        with open(path) as f:
            for line in f:
                try:
                    r = json.loads(line)
                except ValueError:
                    continue
                if isinstance(r, dict):
                    out.append(r)
    return out


def run_series(args, sim, jsonl, md):
    done = {(r.get("machine"), r.get("procs")) for r in read_jsonl(jsonl)
            if r.get("mode") == "series" and r.get("rc") == 0}
    host, com = host_info(), commit_info(sim)
    for m in args.machines:
        for p in args.procs:
            if (m, p) in done and not args.again:
                sys.stderr.write("%s p=%d: already in %s (--again reruns it)\n" % (m, p, sweep.shown(jsonl)))
                continue
            run_dir = tempfile.mkdtemp(prefix="engine-speed-%s-p%d-" % (m, p), dir=args.runs_dir)
            res = os.path.join(run_dir, "result.jsonl")
            cmd = [sim, "--engine", "model", "--machine", machine_arg(m, run_dir), "--procs", str(p),
                   "--megapixels", str(study.num(args.megapixels)),
                   "--k", "auto", "--lb", "auto", "--payload", "modeled"] + args.sim_arg + [
                   "--run-dir", run_dir, "--json", res, "--quiet"]
            shown_cmd = [sim, "--engine", "model", "--machine", m, "--procs", str(p), "--megapixels",
                         str(study.num(args.megapixels)), "--k", "auto", "--lb", "auto", "--payload", "modeled"] + args.sim_arg
            sys.stderr.write("%s p=%d: %s\n" % (m, p, portable(shown_cmd)))
            lb = load()
            rc, wall, ut, st, rss = measure(cmd, os.path.join(run_dir, "bench.log"), timeout=args.timeout)
            rec = {"mode": "series", "machine": m, "procs": p, "megapixels": study.num(args.megapixels), "engine": "model",
                   "rc": rc, "wall_s": round(wall, 3), "user_s": round(ut, 3), "sys_s": round(st, 3),
                   "peak_rss_mib": round(rss, 1), "load_before": lb, "load_after": load(),
                   "date": time.strftime("%Y-%m-%d %H:%M:%S"), "command": portable(shown_cmd),
                   "host": host}
            rec.update(com)
            if rc == 0:
                try:
                    with open(res) as f:
                        r = json.loads(f.readline())
                    rec.update({"ks": r.get("ks"), "total_s": r.get("total_s"), "messages": r.get("messages"),
                                "bytes_sent": r.get("bytes_sent"), "balanced": r.get("balanced"),
                                "result_engine": r.get("engine")})
                except (OSError, ValueError) as e:
                    rec["rc"], rec["reason"] = -1, "unreadable result: %s" % e
                try:  # the engine's own counters (radixk-sim writes them since 2026-12-18)
                    with open(os.path.join(run_dir, "engine-stats.json")) as f:
                        fr = json.load(f)["frames"][-1]
                    rec["engine_stats"] = {k: fr[k] for k in ("flows", "net_solves", "net_solved_flows",
                                                              "net_solved_flow_entries", "net_event_batches") if k in fr}
                except (OSError, ValueError, KeyError, IndexError):
                    pass  # an older radixk-sim: no counters
            if rec["rc"] != 0:
                rec["log_tail"] = sweep.portable_log(tail(os.path.join(run_dir, "bench.log")), run_dir, sim)
            sweep.append_record(jsonl, rec)
            sys.stderr.write("  rc %s, %.2f s, %.0f MiB%s\n" % (rec["rc"], wall, rss,
                                                                ", total_s %.6g" % rec["total_s"]
                                                                if rec.get("total_s") is not None else ""))
            if rec["rc"] == 0 and not args.keep_runs:
                shutil.rmtree(run_dir, ignore_errors=True)
            write_md(jsonl, md)
    if os.path.exists(jsonl):
        write_md(jsonl, md)  # also when every point was recorded already: the page is redrawn, as said


# -- Table 1 --------------------------------------------------------------------------
def ktune_has_engine(ktune):
    r = subprocess.run(["/usr/bin/python3", ktune, "--help"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                       text=True, timeout=120)
    return r.returncode == 0 and re.search(r"--engine\b", r.stdout) is not None


def table1_points(machines, procs):
    import ktune
    tabs = paper.load_tables()
    by = {m: ([p for p in sorted(tabs[m]) if p in procs] if procs else sorted(tabs[m])) for m in machines}
    pts = ktune.build_points(machines, by, list(paper.SIZES_MP), list(paper.K_VALUES), list(range(1, 6)), "modeled")
    return [dict(p, engine="model") for p in pts]


def run_table1(args, sim, jsonl, md):
    import ktune
    machines = args.table1_machines or list(ktune.MACHINES)
    stamp = time.strftime("%Y%m%d-%H%M%S")
    folder = os.path.join(args.runs_dir, "table1-model-%s" % stamp)
    out, runs = os.path.join(folder, "out"), os.path.join(folder, "runs")
    os.makedirs(out)
    pts = table1_points(machines, args.table1_procs)
    via = "ktune.py --engine model" if ktune_has_engine(args.ktune) else "the sweep runner (ktune.py has no --engine)"
    sys.stderr.write("table1: %d points, %d jobs, via %s, in %s\n" % (len(pts), args.jobs, via, sweep.shown(folder)))
    lb = load()
    if via.startswith("ktune"):
        cmd = ["/usr/bin/python3", args.ktune, "--engine", "model", "--jobs", str(args.jobs), "--out", out,
               "--runs-dir", runs, "--sim", sim]
        if args.table1_machines:
            cmd += ["--machines", ",".join(machines)]
        if args.table1_procs:
            cmd += ["--procs", ",".join(map(str, args.table1_procs))]
        rc, wall, ut, st, rss = measure(cmd, os.path.join(folder, "table1.log"))
        shown_cmd = ["experiments/ktune.py"] + cmd[2:]
    else:
        import resource
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.time()
        sw = sweep.Sweep(pts, os.path.join(out, "results.jsonl"), runs, jobs=args.jobs, sim=sim,
                         progress=not args.quiet)
        summ = sw.run()
        wall = time.time() - t0
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        rc = 0 if summ["failed"] == 0 else 1
        ut, st, rss = after.ru_utime - before.ru_utime, after.ru_stime - before.ru_stime, after.ru_maxrss / 1024.0
        shown_cmd = ["sweep.Sweep(ktune.build_points(...) + engine model, jobs=%d)" % args.jobs, "--sim", sim]
    recs = sweep.read_results(os.path.join(out, "results.jsonl"))
    ok = sum(1 for r in recs.values() if r.get("status") == "ok")
    failed = sum(1 for r in recs.values() if r.get("status") != "ok")
    engines = sorted({str((r.get("records") or [{}])[0].get("engine")) for r in recs.values() if r.get("status") == "ok"})
    rec = {"mode": "table1", "via": via, "points": len(pts), "ok": ok, "failed": failed, "jobs": args.jobs,
           "rc": rc, "wall_s": round(wall, 1), "user_s": round(ut, 1), "sys_s": round(st, 1),
           "peak_rss_mib": round(rss, 1), "load_before": lb, "load_after": load(), "result_engines": engines,
           "sim_wall_sum_s": round(sum(r.get("wall_s", 0.0) for r in recs.values()), 1),
           "machines": machines, "date": time.strftime("%Y-%m-%d %H:%M:%S"), "command": portable(shown_cmd),
           "host": host_info()}
    rec.update(commit_info(sim))
    sweep.append_record(jsonl, rec)
    sys.stderr.write("table1: %d ok, %d failed of %d, %.1f s\n" % (ok, failed, len(pts), wall))
    if not args.keep_runs:
        shutil.rmtree(folder, ignore_errors=True)
    write_md(jsonl, md)


# -- the report -------------------------------------------------------------------------
def verdict(ok):
    return "**PASS**" if ok else "**FAIL**"


def slope(a, b, key):
    """log-log growth between two runs: d log(key) / d log(p)."""
    if a.get(key) and b.get(key) and a[key] > 0 and b[key] > 0 and b["procs"] != a["procs"]:
        return math.log(b[key] / a[key]) / math.log(b["procs"] / a["procs"])
    return None


def write_md(jsonl, md):
    recs = read_jsonl(jsonl)
    series = [r for r in recs if r.get("mode") == "series"]
    last = {}
    for r in series:  # the last run of each (machine, p) counts
        last[(r["machine"], r["procs"])] = r
    L = ["# Model engine speed (issue 13, item 4)\n",
         "Written by `sim/bench/engine_speed.py` from `%s` (every run; the last of each machine and p is "
         "tabled). Peak memory: max RSS of the radixk-sim process tree (os.wait4). Wall and CPU times are of "
         "the whole radixk-sim run, one simulation at a time; the load average (1 min) before and after each "
         "run says how busy the machine was. `commit`: the git checkout the simulator lies in (its "
         "source), `(dirty)` when its tracked files differ from that commit.\n" % os.path.basename(jsonl)]
    hosts = {json.dumps(r.get("host"), sort_keys=True) for r in recs if r.get("host")}
    for h in sorted(hosts):
        h = json.loads(h)
        L.append("Host: %s, %s cores (%s CPU(s)), %s GiB memory, kernel %s.\n" % (
            h.get("Model name", "?"), h.get("cores"), h.get("CPU(s)", "?"), h.get("mem_total_gib", "?"),
            h.get("kernel", "?")))
    if last:
        L += ["## Time and memory against p\n",
              "| machine | p | k list | wall | user CPU | peak memory | load before / after | simulated total_s | "
              "commit | target |", "|---|---|---|---|---|---|---|---|---|---|"]
        for key in sorted(last):
            r = last[key]
            tgt = ""
            if r["procs"] in TARGETS:
                ts, tg = TARGETS[r["procs"]]
                ok = r["rc"] == 0
                tgt = "< %g s: %s, < %g GiB: %s" % (ts, verdict(ok and r["wall_s"] < ts), tg,
                                                    verdict(ok and r["peak_rss_mib"] < tg * 1024))
            note = ""
            if r["rc"] != 0:
                why = (r.get("reason") or r.get("log_tail") or "").strip().splitlines()
                note += " exit %s%s" % (r["rc"], (": " + why[-1][:160].replace("|", "/")) if why else "")
            L.append("| %s | %d%s | %s | %.2f s | %.2f s | %.0f MiB | %s / %s | %s | %s%s | %s |" % (
                r["machine"], r["procs"], note, "x".join(map(str, r.get("ks") or [])) or "-", r["wall_s"],
                r.get("user_s", 0.0), r["peak_rss_mib"], r["load_before"][0], r["load_after"][0],
                "%.6g" % r["total_s"] if r.get("total_s") is not None else "-", (r.get("commit") or "?")[:10],
                " (dirty)" if r.get("dirty") else "", tgt))
        L.append("")
        L.append("Growth (d log y / d log p between consecutive p; 1 = linear in p):\n")
        L.append("| machine | p from | p to | wall | memory |")
        L.append("|---|---|---|---|---|")
        for m in sorted({k[0] for k in last}):
            rs = [last[k] for k in sorted(last) if k[0] == m and last[k]["rc"] == 0]
            if len(rs) < 2:
                L.append("| %s | | | (fewer than two successful runs) | |" % m)
            for a, b in zip(rs, rs[1:]):
                sw, sm = slope(a, b, "wall_s"), slope(a, b, "peak_rss_mib")
                L.append("| %s | %d | %d | %s | %s |" % (m, a["procs"], b["procs"], "%.2f" % sw if sw is not None else "-",
                                                         "%.2f" % sm if sm is not None else "-"))
        L.append("")
        L.append("Commands (each also with `--run-dir DIR --json DIR/result.jsonl --quiet`):\n")
        for c in sorted({r["command"] for r in last.values()}):
            L.append("    " + c)
        L.append("")
        if os.path.exists(os.path.splitext(md)[0] + ".png"):
            L.append("![time and memory against p](%s)\n" % os.path.basename(os.path.splitext(md)[0] + ".png"))
    t1 = [r for r in recs if r.get("mode") == "table1"]
    if t1:
        L += ["## The Table 1 grid with the model\n",
              "| date | points (ok / failed) | jobs | wall | summed simulation wall | user CPU | peak memory | "
              "load before / after | via | commit | target < 30 min |", "|---|---|---|---|---|---|---|---|---|---|---|"]
        for r in t1:
            full = r["points"] == TABLE1_POINTS
            L.append("| %s | %d (%d / %d) | %d | %.0f s | %.0f s | %.0f s | %.0f MiB | %s / %s | %s | %s%s | %s |" % (
                r["date"], r["points"], r["ok"], r["failed"], r["jobs"], r["wall_s"], r.get("sim_wall_sum_s", 0),
                r["user_s"], r["peak_rss_mib"], r["load_before"][0], r["load_after"][0], r["via"],
                (r.get("commit") or "?")[:10], " (dirty)" if r.get("dirty") else "",
                verdict(r["rc"] == 0 and r["ok"] == r["points"] and r["wall_s"] < TABLE1_TARGET_S)
                if full else "(not the full grid: %d of %d points)" % (r["points"], TABLE1_POINTS)))
        L.append("")
        for c in sorted({r["command"] for r in t1}):
            L.append("    " + c)
        L.append("")
    tmp = md + ".tmp"
    with open(tmp, "w") as f:
        f.write("\n".join(L))
    os.replace(tmp, md)
    plot(last, os.path.splitext(md)[0] + ".png")


def plot(last, path):
    ok = [r for r in last.values() if r["rc"] == 0]
    if len(ok) < 2:
        return
    try:
        plt = study.pyplot()
    except ImportError:
        return
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.6), constrained_layout=True)
    for i, m in enumerate(sorted({r["machine"] for r in ok})):
        rs = sorted((r for r in ok if r["machine"] == m), key=lambda r: r["procs"])
        for ax, key, scale in ((axes[0], "wall_s", 1.0), (axes[1], "peak_rss_mib", 1.0 / 1024)):
            ax.plot([r["procs"] for r in rs], [r[key] * scale for r in rs], marker=study.MARKS[i % 4],
                    color=study.COLOURS[i % 4], label=m)
    for ax, ylab, tg in ((axes[0], "wall time (s)", 0), (axes[1], "peak memory (GiB)", 1)):
        ax.set_xscale("log", base=2)
        ax.set_yscale("log")
        ax.set_xlabel("p")
        ax.set_ylabel(ylab)
        for p, t in TARGETS.items():
            ax.plot([p], [t[tg]], "kx")
        ax.legend(fontsize=7)
    axes[0].set_title("model engine, 64 MP, k auto, lb auto (x: targets)", fontsize=8)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sim", help="radixk-sim (default $RADIXK_SIM, else the repository's build/sim/radixk-sim)")
    ap.add_argument("--procs", help="comma list of p (default 1024,4096,32768,131072,1048576; with --table1: "
                                    "restrict the grid to these rows)")
    ap.add_argument("--machines", help="comma list (default intrepid,jaguar; with --table1: the grid's machines, "
                                       "default all four)")
    ap.add_argument("--megapixels", type=float, default=64, help="image size (default 64)")
    ap.add_argument("--sim-arg", action="append", default=[],
                    help="one more radixk-sim argument for every run (repeatable, e.g. --sim-arg=--ranks-per-node "
                         "--sim-arg=64)")
    ap.add_argument("--timeout", type=float, help="seconds per run before it is killed and recorded as failed")
    ap.add_argument("--out", default=os.path.join(REPO, "docs", "bench", "engine-speed"),
                    help="output prefix: PREFIX.jsonl, PREFIX.md, PREFIX.png (default docs/bench/engine-speed)")
    ap.add_argument("--runs-dir", help="scratch folder for run folders (default a temporary folder)")
    ap.add_argument("--keep-runs", action="store_true", help="keep the run folders")
    ap.add_argument("--again", action="store_true", help="rerun (machine, p) already recorded")
    ap.add_argument("--table1", action="store_true", help="time study 1's Table 1 grid with the model instead")
    ap.add_argument("--jobs", type=int, default=2, help="--table1: concurrent simulations (default 2)")
    ap.add_argument("--ktune", default=os.path.join(EXPERIMENTS, "ktune.py"), help=argparse.SUPPRESS)
    ap.add_argument("--quiet", action="store_true", help="--table1: no per-point progress")
    args = ap.parse_args(argv)
    try:
        procs = study.parse_list(args.procs) if args.procs else None
    except ValueError:
        ap.error("--procs takes a comma list of integers, e.g. 1024,32768")
    if procs is not None and (not procs or min(procs) < 1):
        ap.error("--procs: every p must be a positive integer")
    if args.table1:
        args.table1_machines = study.parse_list(args.machines, str) if args.machines else None
        args.table1_procs = procs
        tabs = paper.load_tables()
        for m in args.table1_machines or ():
            if m not in tabs:
                ap.error("--machines: %r has no Table 1 rows (the paper's machines: %s)" % (m, ", ".join(sorted(tabs))))
    else:
        args.machines = study.parse_list(args.machines, str) if args.machines else list(DEFAULT_MACHINES)
        args.procs = procs or list(DEFAULT_PROCS)
        for m in args.machines:
            if capacity(m) is None:
                why = ""
                if "@" in m:
                    try:
                        grown_torus(m)
                    except ValueError as e:
                        why = ": " + str(e)
                ap.error("--machines: unknown machine %r (a built-in name, a machine JSON file, or BASE@XxYxZ, a "
                         "built-in torus grown)%s" % (m, why))
    jsonl, md = args.out + ".jsonl", args.out + ".md"
    try:
        sim = check_model_sim(args.sim or sweep.default_sim())
        sweep.check_writable(os.path.dirname(os.path.abspath(jsonl)), "--out")
        if args.runs_dir:
            sweep.check_writable(args.runs_dir, "--runs-dir")
    except sweep.SetupError as e:
        study.fail(str(e))
    tmp = None
    if not args.runs_dir:
        tmp = args.runs_dir = tempfile.mkdtemp(prefix="engine-speed-")
    try:
        if args.table1:
            run_table1(args, sim, jsonl, md)
        else:
            run_series(args, sim, jsonl, md)
    finally:
        if tmp and not args.keep_runs:
            shutil.rmtree(tmp, ignore_errors=True)
    sys.stderr.write("wrote %s and %s\n" % (sweep.shown(jsonl), sweep.shown(md)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
