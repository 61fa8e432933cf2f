#!/usr/bin/env bash
# One task of the Slurm array that scripts/slurm/submit.sh submits:
#   sbatch --array=0-$((C - 1)) encode-chunk.sbatch BUILD FRAMES_DIR WORK N FRAME_COUNT [AMRG_ENCODE_ARGS...]
#
# Task i encodes frames [i*N, min((i+1)*N, FRAME_COUNT) - 1] of FRAMES_DIR into
# WORK/part-<i, 6 digits>.amrg, with --segment-every N: chunks that start at
# multiples of N, joined, are the bytes of a one-process encode with the same N
# (docs/CHUNKS.md). Everything comes as arguments, absolute and on a
# filesystem every node sees: Slurm runs a copy of this script from the node's
# spool directory, so it cannot find the repository from its own path.
set -euo pipefail
[ "$#" -ge 5 ] || { echo "usage: encode-chunk.sbatch BUILD FRAMES_DIR WORK N FRAME_COUNT [AMRG_ENCODE_ARGS...]" >&2; exit 2; }
BUILD="$1" FRAMES="$2" WORK="$3" N="$4" FRAME_COUNT="$5"
shift 5
i="${SLURM_ARRAY_TASK_ID:?not a task of a Slurm array (sbatch --array)}"
a=$((i * N))
b=$((a + N - 1 < FRAME_COUNT ? a + N - 1 : FRAME_COUNT - 1))
part="$(printf '%s/part-%06d.amrg' "$WORK" "$i")"  # join.sbatch reads this name
echo "task $i on $(hostname): frames $a:$b of $FRAMES -> $part"
# --force: a requeued task rewrites its part (the write is atomic). The
# threads are the CPUs Slurm gave the task (sbatch --cpus-per-task, default 1).
exec "$BUILD/amrg-encode" "$FRAMES" --frames "$a:$b" --segment-every "$N" \
  --threads "${SLURM_CPUS_PER_TASK:-1}" --force -o "$part" "$@"
