#!/usr/bin/env bash
# The join that scripts/slurm/submit.sh submits after the array
# (--dependency=afterok:<array job>: it runs only when every task succeeded):
#   sbatch join.sbatch BUILD WORK OUT CHUNKS [--force]
#
# amrg-cat joins WORK/part-000000.amrg .. part-<CHUNKS-1>.amrg into OUT; it
# writes OUT atomically (a temporary next to OUT, renamed), so a failed join
# leaves no OUT and a reader never sees half of one. The parts are removed
# once OUT is written: together they are a second copy of it.
set -euo pipefail
[ "$#" -ge 4 ] || { echo "usage: join.sbatch BUILD WORK OUT CHUNKS [--force]" >&2; exit 2; }
BUILD="$1" WORK="$2" OUT="$3" CHUNKS="$4"
shift 4
parts=()
for ((i = 0; i < CHUNKS; i++)); do
  parts+=("$(printf '%s/part-%06d.amrg' "$WORK" "$i")")  # encode-chunk.sbatch's names
done
"$BUILD/amrg-cat" "$@" "${parts[@]}" -o "$OUT"
rm -f "${parts[@]}"
