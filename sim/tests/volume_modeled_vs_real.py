#!/usr/bin/env python3
"""--workload volume, real payload (each rank renders its kd block) against
modeled payload (no rendering: each rank's box and row spans are its block's
projected convex hull), under SMPI on the 256-node test cluster, for a few p
(a prime, non-powers of two, a power of two).

What is asserted, and why it holds:
  - the same rounds (ks) and the same number of messages: the schedule and
    the partitions depend only on p, k and the boxes, and the boxes are the
    same (Camera::screen_box in both); a message is sent for every partner
    piece whether or not it holds pixels. (Balancing is off here: with it on,
    the partition follows the pixel counts, which differ.)
  - modeled moves at least as many pixels as real: the hull spans contain
    every nonempty rendered pixel (models test Footprint.*), so at every
    step the modeled nonempty set contains the real one. Bytes are NOT
    equal: real images have empty pixels inside the hull (the transfer
    function makes thin infall transparent) and so fewer pixels but more
    runs.
"""
import argparse
import json
import os
import subprocess
import sys

COMMON = ["--workload", "volume", "--volume", "40x36x44", "--width", "120", "--height", "96", "--zoom", "1.5",
          "--lb", "off", "--quiet"]


def run(runner, so, p, extra, out):
    subprocess.run(["sh", runner, so, str(p)] + COMMON + extra + ["--json", out], check=True)
    with open(out) as f:
        return json.loads(f.readline())


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--runner", required=True)
    ap.add_argument("--so", required=True)
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    os.makedirs(a.out, exist_ok=True)
    bad = 0
    for p, k in ((7, "7"), (12, "4,3"), (16, "4")):
        real = run(a.runner, a.so, p, ["--k", k, "--payload", "real"], os.path.join(a.out, "real%d.json" % p))
        mod = run(a.runner, a.so, p, ["--k", k, "--payload", "modeled"], os.path.join(a.out, "mod%d.json" % p))
        px_r = real["blended"] + real["copied"]
        px_m = mod["blended"] + mod["copied"]
        print("p %2d k %-4s messages real %d modeled %d | pixels moved real %d modeled %d | bytes real %d modeled %d"
              % (p, k, real["messages"], mod["messages"], px_r, px_m, real["bytes_sent"], mod["bytes_sent"]))
        checks = [("rounds", real["ks"] == mod["ks"]),
                  ("messages", real["messages"] == mod["messages"]),
                  ("modeled pixels >= real pixels", px_m >= px_r),
                  ("both ok", real["ok"] and mod["ok"])]
        for name, ok in checks:
            if not ok:
                print("  FAILED: %s" % name)
                bad += 1
    print("FAIL" if bad else "PASS")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
