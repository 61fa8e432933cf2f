#!/usr/bin/env bash
# Chunked encoding through a real Slurm and through GNU parallel:
#   tests/slurm/check.sh [BUILD_DIR]          (default: build/ of the repo)
#
# 0. brings up a one-node Slurm on this machine, all of it in a temporary
#    directory: munged with its own key and socket, slurmctld and slurmd in the
#    foreground (no systemd) on two free ports, SlurmUser=root, no cgroups
#    (proctrack/linuxproc, task/none), the node's CPUs from nproc;
# 1. BUILD/amrg-synth writes a figure (48 frames, 5000 triangles:
#    AMRG_SLURM_FRAMES, AMRG_SLURM_TRIANGLES); scripts/lib/chunks.sh must count
#    its frames, and those of a directory of awkward names, as the encoder does;
# 2. the one-process encode, `amrg-encode --segment-every N` (N: 4 chunks);
# 3. scripts/slurm/submit.sh: the array of 4 chunk encodes and the join after
#    it; the joined file must be the one-process file (cmp), the parts gone;
# 4. scripts/encode-parallel.sh on the same frames: the same file again;
# 5. a failing encoder option: the array's tasks fail, the join is cancelled,
#    encode-parallel.sh fails; neither writes its output.
# Prints the wall time of the array (submit to join done), of the one process
# and of encode-parallel.sh.
#
# SKIPS (exit 0, one line "slurm: SKIPPED: why") only when Slurm, MUNGE or GNU
# parallel is missing (scripts/install-slurm-deps.sh) or the daemons do not
# come up; once they are up, a failed job or a difference fails (exit 1). Every
# daemon it started is stopped, and the temporary directory removed, on exit.
# The last line is "slurm: N passed, M failed".
set -euo pipefail
HERE="$(cd "$(dirname "$0")" && pwd)"
ROOT="$(cd "$HERE/../.." && pwd)"
BUILD="$(cd "${1:-$ROOT/build}" && pwd)"
FRAMES="${AMRG_SLURM_FRAMES:-48}"
TRIANGLES="${AMRG_SLURM_TRIANGLES:-5000}"
CHUNKS=4
CHUNK=$(((FRAMES + CHUNKS - 1) / CHUNKS))
. "$ROOT/scripts/lib/chunks.sh"

for tool in amrg-synth amrg-encode amrg-cat; do
  [ -x "$BUILD/$tool" ] || { echo "error: $BUILD/$tool not built"; exit 1; }
done
skip() { echo "slurm: SKIPPED: $1"; exit 0; }
for cmd in munged munge slurmctld slurmd sbatch scontrol sinfo squeue scancel; do
  command -v "$cmd" >/dev/null || skip "$cmd not found (scripts/install-slurm-deps.sh)"
done
parallel --version 2>/dev/null | grep -q '^GNU parallel' || skip "GNU parallel not found (scripts/install-slurm-deps.sh)"

T="$(mktemp -d "${TMPDIR:-/tmp}/amrg-slurm-check.XXXXXX")"
DAEMONS=()  # pids: munged, slurmctld, slurmd (stopped in reverse order)
SLURM_UP=0
cleanup() {
  # Jobs first: slurmd does not take its running jobs down with it.
  if [ "$SLURM_UP" = 1 ]; then
    local jobs
    jobs="$(squeue -h -o %A 2>/dev/null | sort -u | xargs)"
    [ -z "$jobs" ] || scancel --quiet $jobs || true  # word splitting: one argument per id
    for _ in $(seq 100); do
      [ -z "$(squeue -h -o %A 2>/dev/null)" ] && break
      sleep 0.2
    done
  fi
  local i
  for ((i = ${#DAEMONS[@]} - 1; i >= 0; i--)); do
    kill "${DAEMONS[i]}" 2>/dev/null || true
    wait "${DAEMONS[i]}" 2>/dev/null || true
  done
  rm -rf "$T"
}
trap cleanup EXIT
trap 'exit 130' INT
trap 'exit 143' TERM

# free_port: a port nothing listens on (of two consecutive, for slurmctld and
# slurmd), so that the check runs beside another Slurm.
free_port() {
  local p
  for _ in $(seq 50); do
    p=$((20000 + RANDOM % 40000))
    if ! (exec 3<>"/dev/tcp/127.0.0.1/$p") 2>/dev/null && ! (exec 3<>"/dev/tcp/127.0.0.1/$((p + 1))") 2>/dev/null; then
      echo "$p"
      return 0
    fi
  done
  return 1
}
# last_error FILE: the last line of a daemon's output that says fatal, else
# error (a starting slurmctld logs harmless errors: no state files yet).
last_error() { { grep -i fatal "$1" || grep -i error "$1"; } 2>/dev/null | tail -n 1 || true; }
seconds_since() { awk -v a="$1" -v b="$EPOCHREALTIME" 'BEGIN { printf "%.1f", b - a }'; }

# 0. Slurm in $T.
mkdir -m 700 "$T/munge" "$T/state" "$T/spool"
head -c 1024 /dev/urandom >"$T/munge/munge.key"
chmod 400 "$T/munge/munge.key"
SOCKET="$T/munge/munge.socket"
# -f: munged refuses a key or socket under a world-writable /tmp without it.
munged -F -f --socket="$SOCKET" --key-file="$T/munge/munge.key" --pid-file="$T/munge/munged.pid" \
  --seed-file="$T/munge/munged.seed" --log-file="$T/munge/munged.log" >"$T/munged.out" 2>&1 &
DAEMONS+=($!)
for _ in $(seq 50); do
  munge -S "$SOCKET" -n >/dev/null 2>&1 && break
  kill -0 "${DAEMONS[0]}" 2>/dev/null || break
  sleep 0.2
done
munge -S "$SOCKET" -n >/dev/null 2>&1 || skip "munged did not start: $(last_error "$T/munged.out")"

HOST="$(hostname -s)"
PORT="$(free_port)" || skip "no free port for slurmctld"
export SLURM_CONF="$T/slurm.conf"
cat >"$SLURM_CONF" <<EOF
ClusterName=amrgcheck
SlurmctldHost=$HOST(127.0.0.1)
SlurmctldPort=$PORT
SlurmdPort=$((PORT + 1))
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$SOCKET
StateSaveLocation=$T/state
SlurmdSpoolDir=$T/spool
SlurmctldPidFile=$T/slurmctld.pid
SlurmdPidFile=$T/slurmd.pid
SlurmctldLogFile=$T/slurmctld.log
SlurmdLogFile=$T/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
MpiDefault=none
SwitchType=switch/none
MailProg=/bin/true
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
NodeName=$HOST NodeAddr=127.0.0.1 CPUs=$(nproc) State=UNKNOWN
PartitionName=check Nodes=$HOST Default=YES MaxTime=INFINITE State=UP
EOF
slurmctld -D >"$T/slurmctld.out" 2>&1 &
DAEMONS+=($!)
slurmd -D >"$T/slurmd.out" 2>&1 &
DAEMONS+=($!)
START=$EPOCHREALTIME
until [ "$(sinfo -h -N -o %T 2>/dev/null)" = idle ]; do
  kill -0 "${DAEMONS[1]}" 2>/dev/null || skip "slurmctld exited: $(last_error "$T/slurmctld.out")"
  kill -0 "${DAEMONS[2]}" 2>/dev/null || skip "slurmd exited: $(last_error "$T/slurmd.out")"
  if [ "$(seconds_since "$START" | cut -d. -f1)" -ge 30 ]; then
    skip "node $HOST not idle after 30 s: $(last_error "$T/slurmctld.out") $(last_error "$T/slurmd.out")"
  fi
  sleep 0.5
done
SLURM_UP=1
echo "slurm: one node ($HOST, $(nproc) CPUs) up in $(seconds_since "$START") s, ports $PORT-$((PORT + 1))"

passed=0
failed=0
ok() { passed=$((passed + 1)); echo "ok   $1"; }
bad() { failed=$((failed + 1)); echo "FAIL $1"; }
# show FILE...: the files, indented (what a failure has to show).
show() { local f; for f in "$@"; do echo "     --- $f"; sed 's/^/     /' "$f"; done; }

# job_states ID: JobState of each record of the job (an array: one per task).
job_states() { scontrol show job -o "$1" | grep -o 'JobState=[A-Z_]*' | cut -d= -f2; }
# wait_job ID SECONDS: until every record of the job has ended.
wait_job() {
  local id="$1" limit="$2" t0=$SECONDS s
  while [ $((SECONDS - t0)) -lt "$limit" ]; do
    s="$(job_states "$id")" || return 1
    grep -qvE '^(COMPLETED|FAILED|CANCELLED|TIMEOUT|NODE_FAIL|OUT_OF_MEMORY|PREEMPTED|BOOT_FAIL|DEADLINE)$' <<<"$s" ||
      return 0
    sleep 0.2
  done
  return 1
}
# job_ids OUTPUT: the array's and the join's id from submit.sh's output.
job_ids() { sed -n 's/^\(array\|join\) job \([0-9]*\).*/\2/p' "$1" | tr '\n' ' '; }

# 1. The frames, and what counts as one.
"$BUILD/amrg-synth" -q --frames "$FRAMES" --triangles "$TRIANGLES" "$T/frames" >/dev/null
n="$(count_frames "$T/frames")"
if [ "$n" = "$FRAMES" ]; then ok "count: $n frames"; else bad "count: $n frames, amrg-synth wrote $FRAMES"; fi
# Hidden files, case, .gz, links (to a file, dangling, looping, to a
# directory), a directory named .obj, a space, a newline, other extensions.
A="$T/awkward"
mkdir -p "$A/dir.obj"
touch "$A/a.obj" "$A/B.OBJ" "$A/c.obj.gz" "$A/d.Obj.Gz" "$A/.hidden.obj" "$A/e.obj.bak" "$A/notes.txt" \
  "$A/sp ace.obj" "$A/new"$'\n'"line.obj"
ln -s a.obj "$A/link.obj"
ln -s missing.obj "$A/dangling.obj"
ln -s loop.obj "$A/loop.obj"
ln -s dir.obj "$A/dirlink.obj"
# The encoder checks --frames against its count before it reads a frame.
enc="$("$BUILD/amrg-encode" "$A" --frames 999999:999999 -o "$T/none.amrg" 2>&1 | sed -n 's/.* < \([0-9]*\) (the frames of.*/\1/p')" || true
n="$(count_frames "$A")"
if [ -n "$enc" ] && [ "$n" = "$enc" ]; then ok "count: awkward names, $n frames as the encoder"; else
  bad "count: awkward names, $n frames, the encoder ${enc:-said nothing}"; fi
touch "$A/f.PLY"
if ! count_frames "$A" >/dev/null 2>&1 && ! "$BUILD/amrg-encode" "$A" -o "$T/none.amrg" >/dev/null 2>&1; then
  ok "count: OBJ and PLY mixed refused as the encoder refuses them"
else
  bad "count: OBJ and PLY mixed not refused by both"
fi

# 2. One process.
t0=$EPOCHREALTIME
"$BUILD/amrg-encode" -q "$T/frames" --segment-every "$CHUNK" -o "$T/one.amrg" >/dev/null
ONE_S="$(seconds_since "$t0")"
ok "one process: --segment-every $CHUNK, $(stat -c %s "$T/one.amrg") bytes, $ONE_S s"

# 3. The Slurm array and its join.
t0=$EPOCHREALTIME
if "$ROOT/scripts/slurm/submit.sh" "$T/frames" "$T/slurm.amrg" --chunk "$CHUNK" --build "$BUILD" --work "$T/jobs" \
  >"$T/submit.out" 2>&1; then
  read -r ARRAY JOIN <<<"$(job_ids "$T/submit.out")"
  if ! wait_job "$JOIN" 150; then
    bad "slurm: join job $JOIN not done after 150 s ($(job_states "$JOIN" | tr '\n' ' '))"
  else
    ARRAY_S="$(seconds_since "$t0")"
    states="$(job_states "$ARRAY" | sort | uniq -c | xargs)"
    if [ "$states" != "$CHUNKS COMPLETED" ] || [ "$(job_states "$JOIN")" != COMPLETED ]; then
      bad "slurm: array $ARRAY: $states; join $JOIN: $(job_states "$JOIN")"
      show "$T/submit.out" "$T"/jobs/logs/*
    elif ! cmp "$T/slurm.amrg" "$T/one.amrg"; then
      bad "slurm: the joined file is not the one-process file"
      show "$T"/jobs/logs/*
    elif [ "$(cd "$T/jobs" && echo *)" != logs ]; then
      bad "slurm: left in the work directory: $(cd "$T/jobs" && echo *)"
    else
      ok "slurm: array $ARRAY ($CHUNKS chunks of $CHUNK) + join $JOIN = the one-process file, submit to join done $ARRAY_S s"
    fi
  fi
else
  bad "slurm: submit.sh failed"
  show "$T/submit.out"
fi

# 4. GNU parallel on this machine.
t0=$EPOCHREALTIME
if "$ROOT/scripts/encode-parallel.sh" "$T/frames" "$T/parallel.amrg" --chunk "$CHUNK" --build "$BUILD" \
  >"$T/parallel.out" 2>&1; then
  PARALLEL_S="$(seconds_since "$t0")"
  if cmp "$T/parallel.amrg" "$T/one.amrg"; then
    ok "encode-parallel: $CHUNKS chunks, $(nproc) jobs = the one-process file, $PARALLEL_S s"
  else
    bad "encode-parallel: not the one-process file"
  fi
else
  bad "encode-parallel: failed"
  show "$T/parallel.out"
fi

# 5. Failures write nothing: an option every chunk's encoder refuses.
if "$ROOT/scripts/slurm/submit.sh" "$T/frames" "$T/slurm_bad.amrg" --chunk "$CHUNK" --build "$BUILD" \
  --work "$T/jobs_bad" -- --max-error 1000 >"$T/submit_bad.out" 2>&1; then
  read -r ARRAY JOIN <<<"$(job_ids "$T/submit_bad.out")"
  if wait_job "$JOIN" 60 && [ "$(job_states "$ARRAY" | sort -u)" = FAILED ] &&
     [ "$(job_states "$JOIN")" = CANCELLED ] && [ ! -e "$T/slurm_bad.amrg" ]; then
    ok "slurm: failing tasks cancel the join, no output"
  else
    bad "slurm: failing tasks: array $(job_states "$ARRAY" | sort | uniq -c | xargs), join $(job_states "$JOIN" | xargs), output $(ls "$T/slurm_bad.amrg" 2>&1)"
  fi
else
  bad "slurm: submit.sh failed"
  show "$T/submit_bad.out"
fi
rc=0
"$ROOT/scripts/encode-parallel.sh" "$T/frames" "$T/parallel_bad.amrg" --chunk "$CHUNK" --build "$BUILD" \
  -- --max-error 1000 >"$T/parallel_bad.out" 2>&1 || rc=$?
if [ "$rc" = 1 ] && [ ! -e "$T/parallel_bad.amrg" ] && [ -z "$(find "$T" -maxdepth 1 -name '.*.parts.*')" ] &&
   [ "$(tail -n 1 "$T/parallel_bad.out")" = "error: encoding the chunks of $T/frames failed: $T/parallel_bad.amrg not written" ]; then
  ok "encode-parallel: a failing chunk, exit 1, no output, no parts"
else
  bad "encode-parallel: a failing chunk: exit $rc"
  show "$T/parallel_bad.out"
fi

echo "wall time ($(nproc) cores, load $(cut -d' ' -f1-3 /proc/loadavg)): $FRAMES frames, $TRIANGLES triangles," \
  "$CHUNKS chunks of $CHUNK: Slurm array + join ${ARRAY_S:-?} s, one process $ONE_S s, encode-parallel ${PARALLEL_S:-?} s"
echo "slurm: $passed passed, $failed failed"
[ "$failed" = 0 ]
