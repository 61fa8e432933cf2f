#!/usr/bin/env bash
# Chunked encoding on the cores of one machine, with GNU parallel:
#   scripts/encode-parallel.sh FRAMES_DIR OUT.amrg --chunk N [--jobs J] [--build DIR] [--force]
#                              [-- AMRG_ENCODE_ARGS...]
#
# Encodes the chunks [0, N-1], [N, 2N-1], ... of FRAMES_DIR, J at a time
# (default: nproc), each `amrg-encode --frames A:B --segment-every N
# --threads 1`, and joins them with amrg-cat: OUT is byte for byte
# `amrg-encode FRAMES_DIR --segment-every N` (docs/CHUNKS.md). BUILD: --build,
# else $AMRG_BUILD, else build/ of the repo. The parts go to a temporary
# directory next to OUT (the same filesystem, and as large as OUT together),
# removed on exit; OUT is written by amrg-cat, atomically (temporary + rename),
# so a failure leaves no OUT. Errors: one `error:` line, exit 2 on bad input, 1
# when an encode or the join fails.
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
. "$ROOT/scripts/lib/chunks.sh"

usage() {
  echo "usage: scripts/encode-parallel.sh FRAMES_DIR OUT.amrg --chunk N [--jobs J] [--build DIR] [--force] [-- AMRG_ENCODE_ARGS...]" >&2
  exit 2
}

BUILD="${AMRG_BUILD:-$ROOT/build}"
CHUNK=""
JOBS="$(nproc)"
FORCE=()
POSITIONAL=()
EXTRA=()
while [ "$#" -gt 0 ]; do
  case "$1" in
    --chunk) [ "$#" -ge 2 ] || usage; CHUNK="$2"; shift 2 ;;
    --jobs) [ "$#" -ge 2 ] || usage; JOBS="$2"; shift 2 ;;
    --build) [ "$#" -ge 2 ] || usage; BUILD="$2"; shift 2 ;;
    --force) FORCE=(--force); shift ;;
    --) shift; EXTRA=("$@"); break ;;
    -h | --help) usage ;;
    -*) die "unknown option $1 (amrg-encode's options go after --)" ;;
    *) POSITIONAL+=("$1"); shift ;;
  esac
done
[ "${#POSITIONAL[@]}" = 2 ] && [ -n "$CHUNK" ] || usage
FRAMES="${POSITIONAL[0]}"
OUT="${POSITIONAL[1]}"
[[ "$JOBS" =~ ^[1-9][0-9]*$ ]] || die "--jobs $JOBS: expected a positive number"
check_chunk_job "$CHUNK" "$BUILD" "$OUT" "${FORCE[*]}" "${EXTRA[@]}"
# Debian's moreutils has another `parallel`, with other options.
parallel --version 2>/dev/null | grep -q '^GNU parallel' ||
  die "GNU parallel not found (apt-get install parallel, or scripts/install-slurm-deps.sh)"
OUT_DIR="$(dirname "$OUT")"

FRAME_COUNT="$(count_frames "$FRAMES")"
CHUNKS=$(((FRAME_COUNT + CHUNK - 1) / CHUNK))

T="$(mktemp -d "$OUT_DIR/.$(basename "$OUT").parts.XXXXXX")" || die "cannot create a temporary directory in $OUT_DIR" 1
trap 'rm -rf "$T"' EXIT
# An interrupted run still goes through the EXIT trap.
trap 'exit 130' INT
trap 'exit 143' TERM

parts=()
for ((i = 0; i < CHUNKS; i++)); do
  a=$((i * CHUNK))
  b=$((a + CHUNK - 1 < FRAME_COUNT ? a + CHUNK - 1 : FRAME_COUNT - 1))
  parts+=("$(printf '%s/part-%06d.amrg' "$T" "$i")")  # encode_chunk's names
  printf '%d:%d\t%d\n' "$a" "$b" "$i"
done >"$T/chunks"

# parallel runs each job in a new shell: the command is a function, exported
# with the paths and options in variables, so that nothing of the user's is
# parsed by parallel (braces would be replacement strings) or split by a shell;
# its input is numbers only. Exported functions need bash as that shell.
encode_chunk() {  # A:B I
  local extra
  eval "extra=($AMRG_EP_EXTRA)"
  "$AMRG_EP_BUILD/amrg-encode" "$AMRG_EP_FRAMES" --frames "$1" --segment-every "$AMRG_EP_CHUNK" --threads 1 -q \
    -o "$(printf '%s/part-%06d.amrg' "$AMRG_EP_PARTS" "$2")" "${extra[@]}" >/dev/null  # its summary; errors: stderr
}
export -f encode_chunk
export AMRG_EP_BUILD="$BUILD" AMRG_EP_FRAMES="$FRAMES" AMRG_EP_CHUNK="$CHUNK" AMRG_EP_PARTS="$T"
AMRG_EP_EXTRA=""
[ "${#EXTRA[@]}" = 0 ] || AMRG_EP_EXTRA="$(printf '%q ' "${EXTRA[@]}")"
export AMRG_EP_EXTRA
export PARALLEL_SHELL=bash

START=$EPOCHREALTIME
# --halt now,fail=1: the first failed chunk stops the others (OUT cannot be
# made without it); --tagstring: its error line says which chunk.
parallel --will-cite --jobs "$JOBS" --halt now,fail=1 --colsep '\t' --tagstring 'frames {1}:' \
  encode_chunk '{1}' '{2}' :::: "$T/chunks" ||
  die "encoding the chunks of $FRAMES failed: $OUT not written" 1
"$BUILD/amrg-cat" -q "${FORCE[@]}" "${parts[@]}" -o "$OUT" >/dev/null ||
  die "joining the chunks failed: $OUT not written" 1
echo "$OUT: $FRAME_COUNT frames in $CHUNKS chunks of $CHUNK, $JOBS at a time, $(stat -c %s "$OUT") bytes," \
  "$(awk -v a="$START" -v b="$EPOCHREALTIME" 'BEGIN { printf "%.1f", b - a }') s"
