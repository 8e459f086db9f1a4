"""The volume-renderer workload's settings, shared by the studies that use it
(study 5, strongscale.py, and study 6, bswap.py's default workload).

One frame of radixk-sim's `--workload volume` (the procedural supernova-like
field, kd-partitioned into p blocks, rank r = block r, visibility order from
the kd tree and the default view) at the paper's 64 MP and three zoom levels,
k from each machine's Table 1 (`--k auto`), load balancing by the paper's
rule (`--lb auto`), modeled payload (footprints from the visible sub-bricks,
models/footprint.hpp; each rank evaluates its block's voxels, about 7 s per
simulation at 256^3).

`point(...)` is the run point of one such frame; a study adds or replaces
options with `**extra` (bswap.py drops `k` and adds `algorithm`). Its keys
are those strongscale.py has always written, so its results stay valid.
"""

import os

VOLUME = "256"  # procedural volume resolution (radixk-sim --volume)
MEGAPIXELS = 64
ZOOMS = (1.0, 1.5, 2.0)  # the paper's middle level is 1.5; the outer two are ours (models/camera.hpp)
K = "auto"
LB = "auto"
QUICK_PROCS = (8, 16, 32, 64)

# Result folders (under experiments/results/) of the studies that run these
# frames: study 6's Radix-k half is the very point study 5 runs (same
# options, same key), so each study copies the other's records instead of
# simulating them again (sweep.Sweep's reuse; --no-reuse turns it off).
RESULT_FOLDERS = ("strongscale", "strongscale-quick", "bswap-volume", "bswap-volume-quick")


def sibling_results(experiments_dir, engine="smpi"):
    """The results.jsonl files of RESULT_FOLDERS (the sweep skips its own), of this engine's folders."""
    suffix = "-model" if engine == "model" else ""
    return [os.path.join(experiments_dir, "results", f + suffix, "results.jsonl") for f in RESULT_FOLDERS]


def point(machine, procs, megapixels=MEGAPIXELS, zoom=1.0, volume=VOLUME, payload="modeled", lb=LB, **extra):
    """radixk-sim options of one volume frame (a sweep point)."""
    pt = {"machine": machine, "procs": procs, "megapixels": megapixels, "workload": "volume", "volume": volume,
          "zoom": zoom, "k": K, "lb": lb, "payload": payload}
    pt.update(extra)
    return pt


def setup_md(volume=VOLUME):
    """The workload's description for a report's setup paragraph."""
    volume = "%s^3" % volume if str(volume).isdigit() else volume
    return ("radixk-sim `--workload volume` (procedural supernova-like field, %s voxels, kd-partitioned into p "
            "blocks, rank r = block r, visibility order from the kd tree and the default view; modeled payload: "
            "each rank's box and row spans are the union of the projected convex hulls of its block's 4^3 "
            "sub-bricks the transfer function may make visible, no pixels rendered)" % volume)
