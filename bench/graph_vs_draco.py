#!/usr/bin/env python3
"""Issue 12's per-frame criterion: `amrg-graph` (read, clean, μ, Reeb graph)
on one frame against `draco_encoder -qp Q` on the same plain OBJ, whole
processes, wall time, interleaved run by run (with --before DIR, that
build's amrg-graph too). Median of RUNS; JSON on stdout or to --out.

  bench/graph_vs_draco.py [--build DIR] [--before DIR] [--frame FILE] [--runs N]
                          [--qp Q] [--threads T] [--out FILE.json]

Defaults: build/, ../shared/data/samba/frame_0000.obj.gz (gunzipped first,
not timed), 11 runs, -qp 8, amrg-graph --threads 1 (Draco's encoder uses
one core).
"""
import argparse
import gzip
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
parser = argparse.ArgumentParser()
parser.add_argument("--build", default=os.path.join(root, "build"))
parser.add_argument("--before", default="")
parser.add_argument("--frame", default=os.path.join(root, "..", "shared", "data", "samba", "frame_0000.obj.gz"))
parser.add_argument("--runs", type=int, default=11)
parser.add_argument("--qp", type=int, default=8)
parser.add_argument("--threads", type=int, default=1)
parser.add_argument("--out", default="")
args = parser.parse_args()

if shutil.which("draco_encoder") is None:
    sys.exit("error: draco_encoder not found (apt-get install draco)")
builds = {"after": args.build}
if args.before:
    builds["before"] = args.before
for build in builds.values():
    if not os.access(os.path.join(build, "amrg-graph"), os.X_OK):
        sys.exit(f"error: {build}/amrg-graph missing")
if not os.path.isfile(args.frame):
    sys.exit(f"error: {args.frame} not found")

with tempfile.TemporaryDirectory() as tmp:
    plain = os.path.join(tmp, "frame.obj")
    opener = gzip.open if args.frame.endswith(".gz") else open
    with opener(args.frame, "rb") as src, open(plain, "wb") as dst:
        shutil.copyfileobj(src, dst)
    commands = {side: [os.path.join(build, "amrg-graph"), "-q", "--threads", str(args.threads), plain]
                for side, build in builds.items()}
    commands["draco"] = ["draco_encoder", "-i", plain, "-o", os.path.join(tmp, "frame.drc"), "-qp", str(args.qp)]
    times = {side: [] for side in commands}
    for _ in range(args.runs):
        for side, command in commands.items():
            start = time.perf_counter()
            subprocess.run(command, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            times[side].append(time.perf_counter() - start)

median = {side: statistics.median(t) for side, t in times.items()}
result = {"frame": args.frame, "runs": args.runs, "draco_qp": args.qp, "amrg_threads": args.threads,
          "amrg_graph_s": round(median["after"], 4), "draco_encode_s": round(median["draco"], 4),
          "ratio": round(median["after"] / median["draco"], 3)}
if "before" in median:
    result["before_graph_s"] = round(median["before"], 4)
    result["before_ratio"] = round(median["before"] / median["draco"], 3)
text = json.dumps(result)
if args.out:
    with open(args.out, "w") as f:
        f.write(text + "\n")
else:
    print(text)
