#!/usr/bin/env bash
# The main job on a sequence the project generates itself: builds amrg,
# generates an articulated figure and runs the pipeline on it.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/build.sh
OUT=out/demo
rm -rf "$OUT"
mkdir -p "$OUT"
build/amrg-synth "$OUT/frames" --frames 30 --seed 1
build/amrg-graph "$OUT/frames/frame_0000.obj" --levels 4 --json "$OUT/graph.json" --ply "$OUT/graph.ply"
