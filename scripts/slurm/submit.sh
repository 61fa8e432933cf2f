#!/usr/bin/env bash
# Submits a chunked encode to Slurm: an array of chunk encodes and, after it,
# their join (scripts/slurm/README.md):
#   scripts/slurm/submit.sh FRAMES_DIR OUT.amrg --chunk N [--work DIR] [--build DIR] [--force]
#                           [--sbatch SBATCH_OPTION]... [-- AMRG_ENCODE_ARGS...]
#
# Counts the frames as amrg-encode does (scripts/lib/chunks.sh), submits
# encode-chunk.sbatch as an array of ceil(frames / N) tasks, task i encoding
# frames [i*N, (i+1)*N - 1] into WORK/part-<i>.amrg, then join.sbatch with
# --dependency=afterok:<array> (and --kill-on-invalid-dep: a failed task
# cancels the join instead of leaving it pending forever), which writes OUT
# with amrg-cat: byte for byte `amrg-encode FRAMES_DIR --segment-every N`.
# Every path must be on a filesystem the nodes share; they are made absolute
# here. WORK defaults to OUT.work (next to OUT, so shared too); logs go to
# WORK/logs. BUILD: --build, else $AMRG_BUILD, else build/ of the repo.
# --sbatch passes one option to both sbatch calls (--sbatch --partition=long
# --sbatch --account=proj); sbatch's own SBATCH_* environment works as well.
# Prints the two job ids; exit 2 on bad input, 1 when sbatch refuses.
set -euo pipefail
HERE="$(cd "$(dirname "$0")" && pwd)"
ROOT="$(cd "$HERE/../.." && pwd)"
. "$ROOT/scripts/lib/chunks.sh"

usage() {
  echo "usage: scripts/slurm/submit.sh FRAMES_DIR OUT.amrg --chunk N [--work DIR] [--build DIR] [--force] [--sbatch OPT]... [-- AMRG_ENCODE_ARGS...]" >&2
  exit 2
}

BUILD="${AMRG_BUILD:-$ROOT/build}"
CHUNK=""
WORK=""
FORCE=()
SBATCH=()
POSITIONAL=()
EXTRA=()
while [ "$#" -gt 0 ]; do
  case "$1" in
    --chunk) [ "$#" -ge 2 ] || usage; CHUNK="$2"; shift 2 ;;
    --work) [ "$#" -ge 2 ] || usage; WORK="$2"; shift 2 ;;
    --build) [ "$#" -ge 2 ] || usage; BUILD="$2"; shift 2 ;;
    --sbatch) [ "$#" -ge 2 ] || usage; SBATCH+=("$2"); shift 2 ;;
    --force) FORCE=(--force); shift ;;
    --) shift; EXTRA=("$@"); break ;;
    -h | --help) usage ;;
    -*) die "unknown option $1 (amrg-encode's options go after --, sbatch's after --sbatch)" ;;
    *) POSITIONAL+=("$1"); shift ;;
  esac
done
[ "${#POSITIONAL[@]}" = 2 ] && [ -n "$CHUNK" ] || usage
FRAMES="${POSITIONAL[0]}"
OUT="${POSITIONAL[1]}"
check_chunk_job "$CHUNK" "$BUILD" "$OUT" "${FORCE[*]}" "${EXTRA[@]}"
command -v sbatch >/dev/null || die "sbatch not found: not a Slurm submit host?"

FRAME_COUNT="$(count_frames "$FRAMES")"
CHUNKS=$(((FRAME_COUNT + CHUNK - 1) / CHUNK))
# sbatch's own refusal ("Invalid job array specification") does not say why.
MAX_ARRAY="$(scontrol show config 2>/dev/null | awk '$1 == "MaxArraySize" { print $3 }')"
if [ -n "$MAX_ARRAY" ] && [ "$CHUNKS" -gt "$MAX_ARRAY" ]; then
  die "$FRAME_COUNT frames in chunks of $CHUNK are $CHUNKS tasks, above this cluster's MaxArraySize $MAX_ARRAY: a larger --chunk"
fi

BUILD="$(cd "$BUILD" && pwd)"
FRAMES="$(cd "$FRAMES" && pwd)"
OUT="$(cd "$(dirname "$OUT")" && pwd)/$(basename "$OUT")"
WORK="${WORK:-$OUT.work}"
mkdir -p "$WORK/logs" || die "cannot create $WORK/logs" 1
WORK="$(cd "$WORK" && pwd)"

# --parsable prints "id" or "id;cluster".
ARRAY="$(sbatch --parsable --array="0-$((CHUNKS - 1))" --job-name=amrg-encode \
  --output="$WORK/logs/encode-%A_%a.out" "${SBATCH[@]}" \
  "$HERE/encode-chunk.sbatch" "$BUILD" "$FRAMES" "$WORK" "$CHUNK" "$FRAME_COUNT" "${EXTRA[@]}")" ||
  die "sbatch refused the array" 1
ARRAY="${ARRAY%%;*}"
if ! JOIN="$(sbatch --parsable --dependency="afterok:$ARRAY" --kill-on-invalid-dep=yes --job-name=amrg-join \
  --output="$WORK/logs/join-%j.out" "${SBATCH[@]}" \
  "$HERE/join.sbatch" "$BUILD" "$WORK" "$OUT" "$CHUNKS" "${FORCE[@]}")"; then
  scancel "$ARRAY" || true  # nothing would join its parts
  die "sbatch refused the join; array job $ARRAY cancelled" 1
fi
JOIN="${JOIN%%;*}"
echo "array job $ARRAY: $CHUNKS tasks, frames 0..$((FRAME_COUNT - 1)) of $FRAMES in chunks of $CHUNK; logs $WORK/logs/encode-${ARRAY}_<task>.out"
echo "join job $JOIN (after the array succeeds): $OUT; log $WORK/logs/join-$JOIN.out"
