#!/usr/bin/env bash
# Peak memory of amrg-encode and amrg-decode against sequence length: a
# generated figure (amrg-synth) of SHORT and of LONG frames, same triangle
# count, encoded and decoded once each under /usr/bin/time -v; peak RSS is
# its "Maximum resident set size". Memory is flat in sequence length when
# the LONG run's peak stays within 1.2x the SHORT run's (issue 6).
#
#   bench/memory.sh [--build DIR] [--triangles N] [--short F] [--long F] [--every N] [--remesh] [--out FILE.json]
#
# Defaults: build/, 20000 triangles (amrg-synth's default), 60 and 600
# frames, JSON on stdout. --every N encodes with --segment-every N;
# --remesh generates a remeshed sequence (the tracker's path).
# Scratch files (about 1 MB per frame at 20000 triangles) go to a temporary directory that
# is removed at the end. Exit 0 whatever the ratio; the JSON says "flat".
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=build TRIANGLES=20000 SHORT=60 LONG=600 OUT="" EVERY=() REMESH=()
while [ $# -gt 0 ]; do
  case "$1" in
    --build) BUILD="$2"; shift 2 ;;
    --triangles) TRIANGLES="$2"; shift 2 ;;
    --short) SHORT="$2"; shift 2 ;;
    --long) LONG="$2"; shift 2 ;;
    --out) OUT="$2"; shift 2 ;;
    --every) EVERY=(--segment-every "$2"); shift 2 ;;
    --remesh) REMESH=(--remesh); shift ;;
    *) echo "error: unknown argument $1 (see the header of $0)" >&2; exit 100 ;;
  esac
done
for t in amrg-synth amrg-encode amrg-decode; do
  [ -x "$BUILD/$t" ] || { echo "error: $BUILD/$t not built" >&2; exit 1; }
done
[ -x /usr/bin/time ] || { echo "error: /usr/bin/time (Debian package time) is needed" >&2; exit 1; }
SCRATCH="$(mktemp -d "${TMPDIR:-/tmp}/amrg_memory_XXXXXX")"
trap 'rm -rf "$SCRATCH"' EXIT

# measure LOG CMD...: runs CMD under /usr/bin/time -v; prints "PEAK_KB SECONDS".
measure() {
  local log="$1"; shift
  /usr/bin/time -v "$@" > "$log.out" 2> "$log"
  local kb s
  kb=$(sed -n 's/^\s*Maximum resident set size (kbytes): //p' "$log")
  s=$(sed -n 's/^\s*Elapsed (wall clock) time (h:mm:ss or m:ss): //p' "$log" |
      awk -F: '{ if (NF == 3) print $1 * 3600 + $2 * 60 + $3; else print $1 * 60 + $2 }')
  echo "$kb $s"
}

runs=()
for F in "$SHORT" "$LONG"; do
  D="$SCRATCH/f$F"
  "$BUILD/amrg-synth" --frames "$F" --triangles "$TRIANGLES" "${REMESH[@]}" -q "$D/frames" > /dev/null
  read -r ekb es < <(measure "$D/encode.log" "$BUILD/amrg-encode" "$D/frames" -o "$D/seq.amrg" --threads 1 -q \
                     "${EVERY[@]}")
  read -r dkb ds < <(measure "$D/decode.log" "$BUILD/amrg-decode" "$D/seq.amrg" -o "$D/decoded" -q)
  bytes=$(stat -c %s "$D/seq.amrg")
  runs+=("{\"frames\": $F, \"encode_peak_rss_kb\": $ekb, \"encode_seconds\": $es, \"decode_peak_rss_kb\": $dkb, \"decode_seconds\": $ds, \"amrg_bytes\": $bytes}")
  declare "enc_$F=$ekb" "dec_$F=$dkb"
  rm -rf "$D/frames" "$D/decoded"
done
eval "es=\$enc_$SHORT el=\$enc_$LONG ds=\$dec_$SHORT dl=\$dec_$LONG"
json=$(python3 - "$TRIANGLES" "$es" "$el" "$ds" "$dl" "${EVERY[*]} ${REMESH[*]}" "${runs[@]}" <<'PY'
import json, sys
tri, es, el, ds, dl = int(sys.argv[1]), *map(float, sys.argv[2:6])
options = sys.argv[6].split()
runs = [json.loads(r) for r in sys.argv[7:]]
er, dr = el / es, dl / ds
print(json.dumps({"benchmark": "memory_vs_sequence_length", "triangles": tri, "options": options,
                  "runs": runs,
                  "encode_peak_ratio": round(er, 3), "decode_peak_ratio": round(dr, 3),
                  "target_ratio": 1.2, "flat": er <= 1.2 and dr <= 1.2}, indent=2))
PY
)
if [ -n "$OUT" ]; then echo "$json" > "$OUT.tmp.$$" && mv "$OUT.tmp.$$" "$OUT"; else echo "$json"; fi
