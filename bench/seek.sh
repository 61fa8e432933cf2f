#!/usr/bin/env bash
# Seeking (issue 13): how long `amrg-decode --frames K:K` takes for the first
# and for the last frame of a long generated sequence encoded with a
# keyframe interval (`--segment-every`), and how many bytes of the file it
# reads. A decoder that seeks spends the same on both; one that reads the
# file from the start pays for every segment before the last.
# With --before DIR, DIR's amrg-decode runs the same decodes, interleaved
# run by run with BUILD's (same machine, same moment).
#
#   bench/seek.sh [--build DIR] [--before DIR] [--frames F] [--triangles N] [--every N] [--runs R] [--out FILE.json]
#
# Defaults: build/, no before, 6000 frames of 2000 triangles, a segment
# every 300 frames, 5 runs, JSON on stdout. Scratch (~70 KB per frame) in a
# temporary directory removed at the end.
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=build BEFORE="" FRAMES=6000 TRIANGLES=2000 EVERY=300 RUNS=5 OUT=""
while [ $# -gt 0 ]; do
  case "$1" in
    --build) BUILD="$2"; shift 2 ;;
    --before) BEFORE="$2"; shift 2 ;;
    --frames) FRAMES="$2"; shift 2 ;;
    --triangles) TRIANGLES="$2"; shift 2 ;;
    --every) EVERY="$2"; shift 2 ;;
    --runs) RUNS="$2"; shift 2 ;;
    --out) OUT="$2"; shift 2 ;;
    *) echo "error: unknown argument $1 (see the header of $0)" >&2; exit 100 ;;
  esac
done
for t in amrg-synth amrg-encode amrg-decode; do
  [ -x "$BUILD/$t" ] || { echo "error: $BUILD/$t not built" >&2; exit 1; }
done
[ -z "$BEFORE" ] || [ -x "$BEFORE/amrg-decode" ] || { echo "error: $BEFORE/amrg-decode not built" >&2; exit 1; }
[ -x /usr/bin/time ] && command -v strace > /dev/null ||
  { echo "error: /usr/bin/time and strace (Debian packages time, strace) are needed" >&2; exit 1; }
SCRATCH="$(mktemp -d "${TMPDIR:-/tmp}/amrg_seek_XXXXXX")"
trap 'rm -rf "$SCRATCH"' EXIT

"$BUILD/amrg-synth" -q --frames "$FRAMES" --triangles "$TRIANGLES" "$SCRATCH/frames" > /dev/null
/usr/bin/time -f "%e %M" -o "$SCRATCH/encode.time" \
  "$BUILD/amrg-encode" -q --segment-every "$EVERY" -o "$SCRATCH/seq.amrg" "$SCRATCH/frames" > /dev/null
rm -rf "$SCRATCH/frames"
FILE_BYTES=$(stat -c %s "$SCRATCH/seq.amrg")
LAST=$((FRAMES - 1))

# decode LABEL TOOL FRAME: one run; appends "seconds peak_kb" to $SCRATCH/LABEL.
decode() {
  rm -rf "$SCRATCH/out"
  /usr/bin/time -f "%e %M" -o "$SCRATCH/t" "$2" -q --frames "$3:$3" -o "$SCRATCH/out" "$SCRATCH/seq.amrg" > /dev/null
  cat "$SCRATCH/t" >> "$SCRATCH/$1"
}
# bytes_read TOOL FRAME: bytes the decode reads from the .amrg file (strace).
bytes_read() {
  rm -rf "$SCRATCH/out"
  strace -f -e trace=openat,read,pread64 -o "$SCRATCH/strace" \
    "$1" -q --frames "$2:$2" -o "$SCRATCH/out" "$SCRATCH/seq.amrg" > /dev/null
  python3 - "$SCRATCH/strace" <<'PY'
import re, sys
fds, total = set(), 0
for line in open(sys.argv[1]):
    m = re.search(r'openat\(.*seq\.amrg".*\) = (\d+)$', line)
    if m: fds.add(m.group(1)); continue
    m = re.search(r'\b(?:read|pread64)\((\d+),.*\) = (\d+)$', line)
    if m and m.group(1) in fds: total += int(m.group(2))
print(total)
PY
}

for ((r = 0; r < RUNS; ++r)); do
  for frame in 0 "$LAST"; do
    decode "after_$frame" "$BUILD/amrg-decode" "$frame"
    [ -z "$BEFORE" ] || decode "before_$frame" "$BEFORE/amrg-decode" "$frame"
  done
done
declare -A READ
for frame in 0 "$LAST"; do
  READ[after_$frame]=$(bytes_read "$BUILD/amrg-decode" "$frame")
  [ -z "$BEFORE" ] || READ[before_$frame]=$(bytes_read "$BEFORE/amrg-decode" "$frame")
done

json=$(python3 - "$SCRATCH" "$FRAMES" "$TRIANGLES" "$EVERY" "$FILE_BYTES" "$LAST" "${BEFORE:+before}" \
       "${READ[after_0]}" "${READ[after_$LAST]}" "${READ[before_0]:-0}" "${READ[before_$LAST]:-0}" <<'PY'
import json, statistics, sys
scratch, frames, tri, every, size, last, before = sys.argv[1], *map(int, sys.argv[2:6]), int(sys.argv[6]), sys.argv[7]
read = dict(zip(["after_0", "after_last", "before_0", "before_last"], map(int, sys.argv[8:12])))
def runs(label):
    rows = [list(map(float, l.split())) for l in open(f"{scratch}/{label}") if l.strip()]
    return {"median_seconds": statistics.median(r[0] for r in rows), "median_peak_rss_kb": statistics.median(r[1] for r in rows),
            "seconds": [r[0] for r in rows]}
enc = open(f"{scratch}/encode.time").read().split()
out = {"benchmark": "seek_first_vs_last_frame", "frames": frames, "triangles": tri, "segment_every": every,
       "file_bytes": size, "encode_seconds": float(enc[0]), "encode_peak_rss_kb": int(enc[1])}
for who in ["after"] + (["before"] if before else []):
    first, lastf = runs(f"{who}_0"), runs(f"{who}_{last}")
    out[who] = {"first_frame": dict(first, bytes_read=read[f"{who}_0"]),
                "last_frame": dict(lastf, bytes_read=read[f"{who}_last"]),
                "last_over_first": round(lastf["median_seconds"] / max(first["median_seconds"], 1e-3), 3)}
out["target_last_over_first"] = 2.0
print(json.dumps(out, indent=2))
PY
)
if [ -n "$OUT" ]; then echo "$json" > "$OUT.tmp.$$" && mv "$OUT.tmp.$$" "$OUT"; else echo "$json"; fi
