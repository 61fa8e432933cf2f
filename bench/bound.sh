#!/usr/bin/env bash
# The bound (issue 11): at each --max-error E, is every decoded frame within
# E of its input (Hausdorff, amrg-eval with 100 000 samples per surface), and
# what does it cost? Each sequence is encoded at each E twice: as the encoder
# does by default (a remeshed frame that misses the bound starts a segment)
# and with --allow-misses (segments as tracked). Per run: bytes, segments,
# restarts, encode seconds, the worst frame's Hausdorff and the mean RMS.
#
#   bench/bound.sh [--build DIR] [--samples N] [--out FILE.json] [SEQUENCE...]
#
# SEQUENCE: a name under ../shared/data (samba_tvm, ...) or synth_remesh
# (amrg-synth --remesh --frames 30, 20k triangles, generated here).
# Defaults: build/, 100000 samples, samba_tvm cesiumman_walk_tvm
# synth_remesh, E in $BOUNDS (default "1 0.5 0.2 0.1"), JSON on stdout.
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=build SAMPLES=100000 OUT=""
SEQUENCES=()
while [ $# -gt 0 ]; do
  case "$1" in
    --build) BUILD="$2"; shift 2 ;;
    --samples) SAMPLES="$2"; shift 2 ;;
    --out) OUT="$2"; shift 2 ;;
    -*) echo "error: unknown argument $1 (see the header of $0)" >&2; exit 100 ;;
    *) SEQUENCES+=("$1"); shift ;;
  esac
done
[ ${#SEQUENCES[@]} -gt 0 ] || SEQUENCES=(samba_tvm cesiumman_walk_tvm synth_remesh)
for t in amrg-synth amrg-encode amrg-eval; do
  [ -x "$BUILD/$t" ] || { echo "error: $BUILD/$t not built" >&2; exit 1; }
done
command -v python3 > /dev/null || { echo "error: python3 is needed" >&2; exit 1; }
SCRATCH="$(mktemp -d "${TMPDIR:-/tmp}/amrg_bound_XXXXXX")"
trap 'rm -rf "$SCRATCH"' EXIT

rows="$SCRATCH/rows.jsonl"
: > "$rows"
for seq in "${SEQUENCES[@]}"; do
  if [ "$seq" = synth_remesh ]; then
    frames="$SCRATCH/synth_remesh"
    "$BUILD/amrg-synth" -q --remesh --frames 30 "$frames" > /dev/null
  else
    frames="../shared/data/$seq"
    [ -d "$frames" ] || { echo "error: $frames: no such sequence" >&2; exit 1; }
  fi
  for e in ${BOUNDS:-1 0.5 0.2 0.1}; do
    for mode in restarts misses; do
      extra=()
      [ "$mode" = misses ] && extra=(--allow-misses)
      out="$SCRATCH/$seq-$e-$mode.amrg"
      start=$(date +%s.%N)
      "$BUILD/amrg-encode" -q "$frames" -o "$out" -e "$e" "${extra[@]}" --report "$out.report.json" > /dev/null
      end=$(date +%s.%N)
      "$BUILD/amrg-eval" -q --samples "$SAMPLES" "$frames" "$out" --json "$out.eval.json" > /dev/null
      python3 - "$seq" "$e" "$mode" "$start" "$end" "$out" >> "$rows" <<'EOF'
import json, os, sys
seq, e, mode, start, end, out = sys.argv[1:]
seconds = float(end) - float(start)
rep = json.load(open(out + ".report.json"))
ev = json.load(open(out + ".eval.json"))
frames = ev["frames"]
worst = max(frames, key=lambda f: f["hausdorff_pct"])
print(json.dumps({
    "sequence": seq, "max_error_pct": float(e), "mode": mode, "bytes": os.path.getsize(out),
    "segments": rep["segments"], "restarts": rep.get("bound_restarts", 0), "encode_s": round(seconds, 2),
    "worst_hausdorff_pct": worst["hausdorff_pct"], "worst_frame": worst["frame"],
    "frames_over": sum(f["hausdorff_pct"] > float(e) for f in frames),
    "mean_rms_pct": sum(f["rms_pct"] for f in frames) / len(frames)}))
EOF
    done
  done
done
json="$(python3 -c 'import json,sys; print(json.dumps([json.loads(l) for l in open(sys.argv[1])], indent=1))' "$rows")"
if [ -n "$OUT" ]; then echo "$json" > "$OUT"; else echo "$json"; fi
