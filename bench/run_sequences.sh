#!/usr/bin/env bash
# Encodes, decodes (skin and paper) and evaluates every sequence in
# ../shared/data; prints one markdown row per sequence and method.
# Usage: bench/run_sequences.sh [BUILD_DIR] [OUT_DIR]
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD="${1:-build}"
OUT="${2:-out/bench}"
DATA=../shared/data
mkdir -p "$OUT"
echo "| sequence | method | bytes | geometry bytes | ratio (input files) | RMS % | ε(1 %) | Hausdorff % | D1 PSNR dB | D2 PSNR dB | encode ms/frame | decode ms/frame |"
echo "|---|---|---|---|---|---|---|---|---|---|---|---|"
for seq in samba cesiumman_walk samba_tvm cesiumman_walk_tvm; do
  [ -d "$DATA/$seq" ] || continue
  start=$(date +%s.%N)
  "$BUILD/amrg-encode" "$DATA/$seq" -o "$OUT/$seq.amrg" --report "$OUT/$seq.encode.json" --force -q
  enc_ms=$(python3 -c "import json;r=json.load(open('$OUT/$seq.encode.json'));print('%.0f'%(1000*r['seconds']['total']/r['frames']))")
  geo=$(python3 -c "import json;r=json.load(open('$OUT/$seq.encode.json'));print(r['bytes']['total']-r['bytes']['texture'])")
  for method in skin paper; do
    t0=$(date +%s.%N)
    "$BUILD/amrg-decode" "$OUT/$seq.amrg" -o "$OUT/$seq.$method" --method "$method" --force -q
    t1=$(date +%s.%N)
    "$BUILD/amrg-eval" "$DATA/$seq" "$OUT/$seq.$method" --bytes "$(stat -c %s "$OUT/$seq.amrg")" \
      --bytes-geometry "$geo" --samples 30000 --json "$OUT/$seq.$method.eval.json" --force -q >/dev/null
    python3 - "$OUT/$seq.$method.eval.json" "$seq" "$method" "$enc_ms" "$t0" "$t1" <<'PY'
import json, sys
j = json.load(open(sys.argv[1]))["sequence"]
frames = j["frames"]
dec_ms = 1000 * (float(sys.argv[6]) - float(sys.argv[5])) / frames
print("| %s | %s | %d | %d | %.0f | %.3f | %.1f %% | %.2f | %.1f | %.1f | %s | %.0f |" % (
    sys.argv[2], sys.argv[3], j["bytes"], j["bytes_geometry"], j["ratio_input"], j["rms_pct"],
    100 * j["overlap"], j["hausdorff_pct"], j["d1_psnr_db"], j["d2_psnr_db"], sys.argv[4], dec_ms))
PY
  done
done
