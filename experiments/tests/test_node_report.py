#!/usr/bin/python3
"""The before/after report (node_report.py) over made-up records, no
simulation: only simulations present in both sides are compared (a cell
with a k missing on one side is left out and counted), the study 1 counts
against the paper's Table 1 (exact, within 2x, mean O, rows where size
changes the target), study 3's wins and paper-rule errors, study 5's best
p, study 6's Radix-k wins and study 4's times; every machine is shown,
also the one whose agreement with the paper gets worse. Runs in a second."""

import os
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))

import bswap  # noqa: E402
import ktune  # noqa: E402
import loadbalance  # noqa: E402
import node_report  # noqa: E402
import strongscale  # noqa: E402
from radixk_exp import paper, sweep  # noqa: E402

failures = []


def check(cond, what, detail=""):
    print(("ok:   " if cond else "FAIL: ") + what + ("" if cond or not detail else "\n" + detail))
    if not cond:
        failures.append(what)


def write(folder, study, records):
    path = os.path.join(folder, study, "results.jsonl")
    for pt, rec in records:
        sweep.append_record(path, {"key": sweep.point_key(pt), "point": pt, "status": "ok", "records": [rec],
                                   "finished": "2026-12-15T12:00:00"})


def ktune_records(pts, best_of, O):
    """total_s lowest at best_of(point)'s k."""
    out = []
    for pt in pts:
        b = best_of(pt)
        out.append((pt, {"total_s": 0.01 * (1 + abs(pt["k"] - b) / 8.0) * (1 + 0.001 * pt["seed"]), "ks": [pt["k"]],
                         "overlap_O": O if pt["k"] == b else 0.5, "compression_ratio": 2.0}))
    return out


def main():
    ptab = paper.load_tables()
    with tempfile.TemporaryDirectory() as tmp:
        before, after = os.path.join(tmp, "before"), os.path.join(tmp, "after")
        # study 1: intrepid and lens, p = 8 and 16, 4 and 8 MP, 2 seeds.
        pts = ktune.build_points(["intrepid", "lens"], {"intrepid": [8, 16], "lens": [8, 16]}, [4, 8],
                                 paper.K_VALUES, [1, 2], "modeled")
        pk = lambda pt: ptab[pt["machine"]][pt["procs"]][pt["megapixels"]]  # noqa: E731
        # before: every cell at the paper's k; after: intrepid stays, lens moves to 2 at 8 MP (worse)
        write(before, "ktune", ktune_records(pts, pk, 0.2))
        after_best = lambda pt: 2 if pt["machine"] == "lens" and pt["megapixels"] == 8 else pk(pt)  # noqa: E731
        # after lacks k = 16 at lens p = 16, 4 MP: that cell is left out
        write(after, "ktune", [r for r in ktune_records(pts, after_best, 0.6)
                               if not (r[0]["machine"] == "lens" and r[0]["procs"] == 16 and r[0]["megapixels"] == 4
                                       and r[0]["k"] == 16)])
        # only in after: a cell that is not compared
        write(after, "ktune", ktune_records(ktune.build_points(["lens"], {"lens": [32]}, [4], paper.K_VALUES, [1],
                                                               "modeled"), pk, 0.6))

        # study 3: lens p = 8, zoom 1, 2 seeds: before balancing loses, after it wins
        lb = loadbalance.build_points(["lens"], {"lens": [8]}, [32], [1.0], [1, 2], "modeled", 0)
        for folder, on in ((before, 0.012), (after, 0.008)):
            write(folder, "loadbalance", [(p, {"total_s": 0.010 if p["lb"] == "off" else on, "ks": [8],
                                               "L": None if p["lb"] == "off" else 0.7, "balanced": p["lb"] == "on"})
                                          for p in lb])
        # study 5: eureka, zoom 1, p = 8, 16: best p 8 before, 16 after. The after records are the model
        # engine's (strongscale-model/, points with engine = model) for both p, SMPI's for p = 8 only: the
        # model's side has more in common with before, so auto takes it
        ss = strongscale.build_points(["eureka"], {"eureka": [8, 16]}, [64], [1.0], 256, "modeled")
        for folder, name, pts5, t16 in ((before, "strongscale", ss, 0.03),
                                        (after, "strongscale-model", [dict(p, engine="model") for p in ss], 0.01),
                                        (after, "strongscale", [p for p in ss if p["procs"] == 8], None)):
            write(folder, name, [(p, {"total_s": 0.02 if p["procs"] == 8 else t16, "ks": [p["procs"]],
                                      "overlap_O": 0.3, "compression_ratio": 2.0, "bytes_sent": 1,
                                      "messages": 1}) for p in pts5])
        # study 6: jaguar p = 8: Radix-k slower before (factor 0.5), faster after (2.0)
        bs = bswap.build_volume_points(["jaguar"], {"jaguar": [8]}, [64], [1.0], 256, "modeled", "auto")
        for folder, rk in ((before, 0.02), (after, 0.005)):
            write(folder, "bswap-volume", [(p, {"total_s": 0.01 if bswap.algo(p) == "binary-swap" else rk,
                                                "ks": [8] if bswap.algo(p) == "radixk" else [2, 2, 2],
                                                "overlap_O": 0.3, "compression_ratio": 2.0}) for p in bs])
        # study 4: one run
        tl = {"machine": "lens", "procs": 64, "megapixels": 4, "k": "8", "lb": "off", "seed": 1, "zoom": None,
              "payload": "real", "trace": True}
        write(before, "timeline", [(tl, {"total_s": 0.025, "overlap_O": 0.05})])
        write(after, "timeline", [(tl, {"total_s": 0.050, "overlap_O": 0.40})])

        out = os.path.join(tmp, "page.md")
        rc = node_report.main(["--before", before, "--after", after, "--out", out])
        check(rc == 0, "the page is written")
        with open(out) as f:
            page = f.read()
        # same total_s: intrepid's 28 and lens's 4 MP ones (6 at p = 8, 6 at p = 16 without k = 16)
        check("| ktune | smpi | 56 | 59 | 54 | 40 | 2026-12-15T12:00:00 and 2026-12-15T12:00:00 |" in page,
              "the header counts the records of each side, those in both and those whose time did not change", page)
        check("**7** (seeds per cell: 2" in page and "1 more cell(s)" in page,
              "study 1: 7 cells compared; the cell missing a k after is left out and counted", page)
        n_i = 4
        check("| intrepid | %d | %d/%d | %d/%d | %d/%d | %d/%d | 0.200 | 0.600 |" % ((n_i,) + (n_i,) * 8) in page,
              "intrepid: every cell exact before and after, mean O 0.2 -> 0.6", page)
        lens_exact_after = sum(1 for p, s in ((8, 4), (8, 8), (16, 8)) if (2 if s == 8 else ptab["lens"][p][s]) ==
                               ptab["lens"][p][s])
        lens_within_after = sum(1 for p, s in ((8, 4), (8, 8), (16, 8))
                                if 0.5 <= (2 if s == 8 else ptab["lens"][p][s]) / ptab["lens"][p][s] <= 2)
        check("| lens | 3 | 3/3 | %d/3 | 3/3 | %d/3 |" % (lens_exact_after, lens_within_after) in page,
              "lens: shown although its agreement gets worse (exact 3/3 -> %d/3)" % lens_exact_after, page)
        check(" *" in page.split("### lens")[1].split("##")[0], "the lens cells whose target moved are marked")
        check("### intrepid" in page and " *" not in page.split("### intrepid")[1].split("###")[0],
              "no intrepid cell is marked (none moved)")
        check("| lens | 2 | 0 | 2 | 0.833 | 1.250 |" in page, "study 3: wins 0 -> 2, factors 0.833 -> 1.250", page)
        check("| eureka | 1 | 8-16 | 20.00 | 20.00 | 8 | 16 |" in page, "study 5: best p 8 -> 16", page)
        check("| jaguar | 3 | 0 | 3 |" not in page and "| jaguar | 1 | 0 | 1 | 0.500 | 2.000 |" in page,
              "study 6: Radix-k faster 0 -> 1 of 1, factor 0.5 -> 2", page)
        check("| strongscale | model | 2 | 2 | 2 | 1 |" in page,
              "study 5 after: the model engine's records (2 in common with before, SMPI's 1), keyed without engine",
              page)
        out2 = os.path.join(tmp, "page-smpi.md")
        check(node_report.main(["--before", before, "--after", after, "--out", out2, "--after-engine", "smpi",
                                "--studies", "strongscale"]) == 0, "--after-engine smpi: written")
        with open(out2) as f:
            page2 = f.read()
        check("| strongscale | smpi | 2 | 1 | 1 | 1 |" in page2, "--after-engine smpi takes strongscale/ (1 in common)",
              page2)
        check("| lens | 4 | off | 25.00 | 50.00 | 2.00 | 0.050 | 0.400 |" in page, "study 4: times and O side by side",
              page)
        check(tmp not in page, "the page names no absolute path")

        # bad input: one clear error, no page
        for argv, what in ((["--before", os.path.join(tmp, "nope"), "--after", after], "a missing --before folder"),
                           (["--before", before, "--after", before], "the same folder twice"),
                           (["--before", before, "--after", after, "--studies", "ktune,nope"], "an unknown study")):
            bad = os.path.join(tmp, "bad.md")
            try:
                node_report.main(argv + ["--out", bad])
                code = 0
            except SystemExit as e:
                code = e.code
            check(code == 2 and not os.path.exists(bad), "%s: exit 2, nothing written" % what)
    if failures:
        print("%d check(s) failed" % len(failures))
        return 1
    print("all checks passed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
