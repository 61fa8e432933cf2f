#!/usr/bin/env bash
# Start-up cost and peak memory (issue 12): `amrg-encode --help` (start-up
# alone), a whole encode of a sequence and the decode of that file to OBJ,
# each run RUNS times under /usr/bin/time; the median wall time and the
# median peak RSS.
# With --before DIR, the same runs of DIR's tools, interleaved run by run
# with BUILD's (same machine, same moment: a fair before/after).
#
#   bench/startup.sh [--build DIR] [--before DIR] [--frames SEQ_DIR] [--runs N] [--out FILE.json]
#
# Defaults: build/, no before, ../shared/data/samba, 5 runs, JSON on stdout.
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=build BEFORE="" FRAMES=../shared/data/samba RUNS=5 OUT=""
while [ $# -gt 0 ]; do
  case "$1" in
    --build) BUILD="$2"; shift 2 ;;
    --before) BEFORE="$2"; shift 2 ;;
    --frames) FRAMES="$2"; shift 2 ;;
    --runs) RUNS="$2"; shift 2 ;;
    --out) OUT="$2"; shift 2 ;;
    *) echo "error: unknown argument $1 (see the header of $0)" >&2; exit 100 ;;
  esac
done
[ -x /usr/bin/time ] || { echo "error: /usr/bin/time (Debian package time) is needed" >&2; exit 1; }
[ -d "$FRAMES" ] || { echo "error: $FRAMES is not a directory" >&2; exit 1; }
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT

# measure LABEL TOOL ARGS...: appends "seconds kb" lines to $TMP/LABEL
measure() {
  local label=$1 tool=$2; shift 2
  /usr/bin/time -f "%e %M" -o "$TMP/one" "$tool" "$@" > /dev/null 2>&1 || {
    echo "error: $tool $* failed" >&2; exit 1; }
  cat "$TMP/one" >> "$TMP/$label"
}
for ((r = 0; r < RUNS; ++r)); do
  for side in after before; do
    dir=$BUILD; [ $side = before ] && dir=$BEFORE
    [ -n "$dir" ] || continue
    measure "${side}_help" "$dir/amrg-encode" --help
    measure "${side}_encode" "$dir/amrg-encode" "$FRAMES" -o "$TMP/$side.amrg" --force -q
    rm -rf "$TMP/decoded"
    measure "${side}_decode" "$dir/amrg-decode" "$TMP/$side.amrg" -o "$TMP/decoded" -q
  done
done
median() { sort -n | awk '{v[NR]=$1} END {print (NR % 2) ? v[(NR+1)/2] : (v[NR/2]+v[NR/2+1])/2}'; }
json() {
  local side=$1 first=1
  printf '"%s": {' "$side"
  for what in help encode decode; do
    local f="$TMP/${side}_$what"
    [ $first = 1 ] || printf ', '
    first=0
    printf '"%s": {"wall_s": %s, "peak_rss_mb": %s}' "$what" "$(cut -d' ' -f1 "$f" | median)" \
      "$(cut -d' ' -f2 "$f" | median | awk '{printf "%.1f", $1/1024}')"
  done
  printf '}'
}
{
  printf '{"frames": "%s", "runs": %d, ' "$FRAMES" "$RUNS"
  json after
  [ -n "$BEFORE" ] && { printf ', '; json before; }
  printf '}\n'
} > "$TMP/out.json"
if [ -n "$OUT" ]; then cp "$TMP/out.json" "$OUT"; else cat "$TMP/out.json"; fi
