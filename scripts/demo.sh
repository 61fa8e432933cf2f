#!/usr/bin/env bash
# The main job on a sequence the project generates itself: builds amrg,
# generates an articulated figure, encodes it, decodes it, and prints the
# compression ratio and the error of the decoded frames; also writes the
# sequence as one animated glTF (out/demo/figure.glb: open it in any glTF
# viewer).
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/build.sh
OUT=out/demo
rm -rf "$OUT"
mkdir -p "$OUT"
build/amrg-synth "$OUT/frames" --frames 30 --triangles 20000 --seed 1
echo "== default: every decoded vertex within 0.1 % of the diagonal (--max-error 0.1)"
build/amrg-encode "$OUT/frames" -o "$OUT/figure.amrg" --report "$OUT/encode.json" --fps 25
build/amrg-decode "$OUT/figure.amrg" -o "$OUT/decoded" --gltf "$OUT/figure.glb"
build/amrg-eval "$OUT/frames" "$OUT/decoded" --bytes "$(stat -c %s "$OUT/figure.amrg")" --json "$OUT/eval.json"
echo "== --pose-only: the pose layer alone (the paper's mode, the smallest file)"
build/amrg-encode "$OUT/frames" -o "$OUT/figure_pose.amrg" --pose-only --fps 25
build/amrg-eval "$OUT/frames" "$OUT/figure_pose.amrg" --json "$OUT/eval_pose.json"
