#!/usr/bin/env bash
# Issue 12's encode criterion: `amrg-encode` of a whole sequence against
# `draco_encoder` run on each of its frames, wall time, on the same plain OBJ
# frames (gunzipped first, not timed), interleaved run by run so that both
# see the same machine. With --before DIR, DIR's amrg-encode too (a fair
# before/after in the same run). Median of RUNS; JSON on stdout or to FILE.
#
#   bench/encode_vs_draco.sh [--build DIR] [--before DIR] [--frames SEQ_DIR] [--runs N]
#                            [--qp Q] [--out FILE.json] [-- AMRG_ENCODE_ARGS...]
#
# Defaults: build/, no before, ../shared/data/samba, 3 runs, -qp 8, amrg at
# its default settings (arguments after -- are passed to amrg-encode).
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=build BEFORE="" FRAMES=../shared/data/samba RUNS=3 QP=8 OUT=""
while [ $# -gt 0 ]; do
  case "$1" in
    --build) BUILD="$2"; shift 2 ;;
    --before) BEFORE="$2"; shift 2 ;;
    --frames) FRAMES="$2"; shift 2 ;;
    --runs) RUNS="$2"; shift 2 ;;
    --qp) QP="$2"; shift 2 ;;
    --out) OUT="$2"; shift 2 ;;
    --) shift; break ;;
    *) echo "error: unknown argument $1 (see the header of $0)" >&2; exit 100 ;;
  esac
done
AMRG_ARGS=("$@")
command -v draco_encoder >/dev/null || { echo "error: draco_encoder not found (apt-get install draco)" >&2; exit 2; }
[ -d "$FRAMES" ] || { echo "error: $FRAMES is not a directory" >&2; exit 1; }
for dir in "$BUILD" ${BEFORE:+"$BEFORE"}; do
  [ -x "$dir/amrg-encode" ] || { echo "error: $dir/amrg-encode missing" >&2; exit 2; }
done
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT

mkdir -p "$TMP/plain" "$TMP/drc"
frames=0
for f in "$FRAMES"/*.obj "$FRAMES"/*.obj.gz; do
  [ -e "$f" ] || continue
  b=$(basename "$f"); b=${b%.gz}
  case "$f" in *.gz) gzip -dc "$f" > "$TMP/plain/$b" ;; *) cp "$f" "$TMP/plain/$b" ;; esac
  frames=$((frames + 1))
done
[ "$frames" -gt 0 ] || { echo "error: no .obj or .obj.gz frames in $FRAMES" >&2; exit 1; }
# Texture images and materials beside the frames travel with them.
for f in "$FRAMES"/*.mtl "$FRAMES"/*.png "$FRAMES"/*.jpg; do [ -e "$f" ] && cp "$f" "$TMP/plain/"; done

now() { date +%s.%N; }
elapsed() { python3 -c "import sys;print('%.3f'%(float(sys.argv[2])-float(sys.argv[1])))" "$1" "$2"; }
for ((r = 0; r < RUNS; ++r)); do
  for side in after before; do
    dir=$BUILD; [ $side = before ] && dir=$BEFORE
    [ -n "$dir" ] || continue
    t0=$(now)
    "$dir/amrg-encode" "$TMP/plain" -o "$TMP/$side.amrg" --force -q "${AMRG_ARGS[@]}" > /dev/null
    t1=$(now)
    elapsed "$t0" "$t1" >> "$TMP/$side"
  done
  t0=$(now)
  for f in "$TMP/plain"/*.obj; do
    draco_encoder -i "$f" -o "$TMP/drc/$(basename "$f" .obj).drc" -qp "$QP" > /dev/null
  done
  t1=$(now)
  elapsed "$t0" "$t1" >> "$TMP/draco"
done
median() { sort -n | awk '{v[NR]=$1} END {print (NR % 2) ? v[(NR+1)/2] : (v[NR/2]+v[NR/2+1])/2}'; }
amrg_s=$(median < "$TMP/after")
draco_s=$(median < "$TMP/draco")
{
  printf '{"frames_dir": "%s", "frames": %d, "runs": %d, "amrg_args": "%s", "draco_qp": %d, ' \
    "$FRAMES" "$frames" "$RUNS" "${AMRG_ARGS[*]}" "$QP"
  printf '"amrg_encode_s": %s, "draco_encode_s": %s, "ratio": %s' "$amrg_s" "$draco_s" \
    "$(python3 -c "import sys;print('%.3f'%(float(sys.argv[1])/float(sys.argv[2])))" "$amrg_s" "$draco_s")"
  if [ -n "$BEFORE" ]; then
    before_s=$(median < "$TMP/before")
    printf ', "before_encode_s": %s, "before_ratio": %s' "$before_s" \
      "$(python3 -c "import sys;print('%.3f'%(float(sys.argv[1])/float(sys.argv[2])))" "$before_s" "$draco_s")"
  fi
  printf ', "amrg_bytes": %s, "draco_bytes": %s}\n' "$(stat -c %s "$TMP/after.amrg")" \
    "$(cat "$TMP/drc"/*.drc | wc -c)"
} > "$TMP/out.json"
if [ -n "$OUT" ]; then cp "$TMP/out.json" "$OUT"; else cat "$TMP/out.json"; fi
