#!/usr/bin/env python3
"""radixk-sim --engine model against --engine smpi on the same small runs.

For each case both engines run with the same options; the test checks that
the model's results record has the same fields as SMPI's (the record, its
config, phases and rounds), says "engine": "model" / "smpi", and that what
the index alone decides is identical: ks, L, the balancing decision, bytes
sent, received and raw, messages, announcements and the per-round bytes and
messages. total_s must be within a loose factor of SMPI's (the model's
accuracy is validated elsewhere: experiments/validate_model.py).

  model_vs_smpi.py --sim build/sim/radixk-sim [--out DIR]
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile

CASES = [
    # name, options (both engines)
    ("synthetic-k4", ["--machine", "intrepid", "--procs", "16", "--megapixels", "1", "--k", "4"]),
    ("synthetic-lb-auto", ["--machine", "jaguar", "--procs", "12", "--width", "512", "--height", "384",
                           "--k", "auto", "--lb", "auto", "--boxes-per-rank", "2", "--format", "rgba8"]),
    ("synthetic-lb-on", ["--machine", "eureka", "--procs", "24", "--width", "640", "--height", "480", "--k", "4",
                         "--lb", "on", "--empty-fraction", "0.25", "--order", "random"]),
    ("volume", ["--machine", "intrepid", "--procs", "8", "--width", "256", "--height", "256", "--k", "2",
                "--workload", "volume", "--zoom", "1.5"]),
]
EXACT = ["ks", "L", "balanced", "bytes_sent", "bytes_received", "bytes_raw", "messages", "announcements",
         "blended", "copied"]
ROUND_EXACT = ["k", "messages", "bytes_sent", "bytes_raw", "bytes_received", "redistributed_bytes"]
TOTAL_FACTOR = 1.25  # loose: the engines share the round logic and costs, not the network solver


def run(sim, engine, opts, folder):
    out = os.path.join(folder, engine + ".json")
    cmd = [sim, "--engine", engine, "--payload", "modeled", "--quiet", "--json", out,
           "--run-dir", os.path.join(folder, "run-" + engine)] + opts
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    if p.returncode != 0:
        raise SystemExit("%s failed (%d): %s\n%s" % (" ".join(cmd), p.returncode, p.stdout, p.stderr))
    with open(out) as f:
        return json.load(f)["repetitions"][0]


def keys(d, prefix=""):
    out = set()
    for k, v in d.items():
        out.add(prefix + k)
        if isinstance(v, dict):
            out |= keys(v, prefix + k + ".")
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--sim", required=True)
    ap.add_argument("--out")
    a = ap.parse_args()
    folder = a.out or tempfile.mkdtemp(prefix="model_vs_smpi-")
    os.makedirs(folder, exist_ok=True)
    bad = []
    for name, opts in CASES:
        sub = os.path.join(folder, name)
        os.makedirs(sub, exist_ok=True)
        s, m = run(a.sim, "smpi", opts, sub), run(a.sim, "model", opts, sub)
        if s.get("engine") != "smpi" or m.get("engine") != "model":
            bad.append("%s: engine fields %r / %r" % (name, s.get("engine"), m.get("engine")))
        ks, km = keys(s), keys(m)
        if ks != km:
            bad.append("%s: fields only in smpi %s, only in model %s" % (name, sorted(ks - km), sorted(km - ks)))
        if s["rounds"] and m["rounds"] and set(s["rounds"][0]) != set(m["rounds"][0]):
            bad.append("%s: round fields differ: %s" % (name, sorted(set(s["rounds"][0]) ^ set(m["rounds"][0]))))
        for k in EXACT:
            if s.get(k) != m.get(k):
                bad.append("%s: %s smpi %r, model %r" % (name, k, s.get(k), m.get(k)))
        if len(s["rounds"]) != len(m["rounds"]):
            bad.append("%s: %d rounds in smpi, %d in model" % (name, len(s["rounds"]), len(m["rounds"])))
        for i, (rs, rm) in enumerate(zip(s["rounds"], m["rounds"])):
            for k in ROUND_EXACT:
                if rs.get(k) != rm.get(k):
                    bad.append("%s: round %d %s smpi %r, model %r" % (name, i, k, rs.get(k), rm.get(k)))
        ts, tm = s["total_s"], m["total_s"]
        if not (ts > 0 and tm > 0 and 1 / TOTAL_FACTOR <= tm / ts <= TOTAL_FACTOR):
            bad.append("%s: total_s smpi %g, model %g (outside x%g)" % (name, ts, tm, TOTAL_FACTOR))
        print("%-18s total_s smpi %.6g  model %.6g  bytes %d  messages %d" % (name, ts, tm, s["bytes_sent"],
                                                                               s["messages"]))
    if bad:
        print("\n".join(bad))
        return 1
    print("ok: %d cases, same fields, same index-determined counts, total_s within x%g" % (len(CASES), TOTAL_FACTOR))
    return 0


if __name__ == "__main__":
    sys.exit(main())
