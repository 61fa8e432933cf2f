#!/usr/bin/env bash
# Worst decode time and peak RSS per KB of input over the container corpus
# and ~10 000 forged files (valid CRCs; int32 max in every payload chunk,
# counts at and past every limit: bench/hostile_forge.cpp), in a
# release build (docs/HOSTILE_INPUT.md "Bounded decoding").
#
#   bench/hostile.sh [BUILD_DIR] [OUT.json]     defaults: build, build/hostile.json
#
# Each file is decoded (ReadContainer, BindSegments, DecodeFrame of every
# frame: amrg-decode without writing) in a child process of
# build/hostile_forge, which reports its wall time and peak RSS (getrusage).
# The target: no input of at most 64 KB over 0.5 s or 64 MB.
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD="${1:-build}"
OUT="${2:-$BUILD/hostile.json}"
FORGED="$BUILD/hostile_forged"
rm -rf "$FORGED" && mkdir -p "$FORGED"
SEEDS=(fuzz/corpus/container/*.amrg tests/golden/*/*.amrg)
"$BUILD/hostile_forge" forge "$FORGED" "${SEEDS[@]}"
"$BUILD/hostile_forge" measure "${SEEDS[@]}" "$FORGED"/*.amrg > "$BUILD/hostile_runs.jsonl"
python3 - "$BUILD/hostile_runs.jsonl" "$OUT" <<'PY'
import json, sys
runs = [json.loads(l) for l in open(sys.argv[1])]
def worst(key, per_kb):
    r = max(runs, key=lambda r: r[key] / max(r["bytes"] / 1024, 1) if per_kb else r[key])
    return {"file": r["file"], "bytes": r["bytes"], key: r[key]}
small = [r for r in runs if r["bytes"] <= 65536]
summary = {
    "files": len(runs),
    "files_up_to_64KB": len(small),
    "crashed": [r["file"] for r in runs if r["exit"] != 0],
    "worst_seconds": worst("seconds", False),
    "worst_seconds_per_KB": worst("seconds", True),
    "worst_peak_rss_kb": worst("peak_rss_kb", False),
    "worst_peak_rss_kb_per_KB": worst("peak_rss_kb", True),
    "over_target_up_to_64KB": [r["file"] for r in small if r["seconds"] > 0.5 or r["peak_rss_kb"] > 65536],
}
json.dump(summary, open(sys.argv[2], "w"), indent=1)
print(json.dumps(summary, indent=1))
PY
