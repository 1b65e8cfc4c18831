#!/usr/bin/env bash
# Proof on a real scheduler: a single-node SLURM cluster on this machine runs the smoke grid
# through `robobo-lab slurm --submit`, and the checks below hold. As root; installs slurm-wlm and munge with
# apt-get if they are missing. Uses target/debug/robobo-lab (what `cargo test` builds; built if absent).
#
#   bash .ci/slurm-test.sh          # prints a line per check and ends with "N passed, 0 failed"
#
# The same set-up on a laptop (Debian/Ubuntu, as root) is in README.md's "Cluster" section: munged,
# slurmctld -D and slurmd -D with the slurm.conf written below (proctrack/linuxproc, task/none,
# select/cons_tres, no accounting). Every daemon started here is stopped by its PID on exit, also on failure.
set -euo pipefail
cd "$(dirname "$0")/.."
REPO=$(pwd)
started=$(date +%s)
export RAYON_NUM_THREADS=1

if [ "$(id -u)" != 0 ]; then
  echo "slurm-test: needs root (it starts munged, slurmctld and slurmd)" >&2
  exit 1
fi
if ! command -v slurmctld >/dev/null || ! command -v slurmd >/dev/null || ! command -v munged >/dev/null; then
  echo "slurm-test: installing slurm-wlm and munge"
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends slurm-wlm munge >/dev/null
fi
BIN="$REPO/target/debug/robobo-lab"
[ -x "$BIN" ] || cargo build --quiet --bin robobo-lab
echo "slurm-test: $(slurmctld -V), $("$BIN" --version)"

WORK=$(mktemp -d /tmp/robobo-slurm.XXXXXX)
PIDS=()
cleanup() {
  local status=$?
  # Jobs first (their processes are children of slurmd), then the daemons, each by the PID we started.
  if [ -n "${SLURM_CONF:-}" ] && [ -f "$SLURM_CONF" ]; then
    scancel --quiet --user=root 2>/dev/null || true
    for _ in $(seq 100); do [ -z "$(squeue -h -o %i 2>/dev/null)" ] && break; sleep 0.1; done
  fi
  for pid in "${PIDS[@]}"; do kill "$pid" 2>/dev/null || true; done
  for pid in "${PIDS[@]}"; do
    for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
    kill -9 "$pid" 2>/dev/null || true
  done
  if [ "$status" != 0 ]; then
    echo "slurm-test: FAILED (exit $status); daemon logs:" >&2
    tail -n 20 "$WORK"/*.log >&2 2>/dev/null || true
  fi
  rm -rf "$WORK"
  exit "$status"
}
trap cleanup EXIT

# --- the single-node cluster -------------------------------------------------------------------------
NODE=$(hostname -s)
MEM=$(( $(awk '/MemTotal/ {print $2}' /proc/meminfo) / 1024 / 2 ))
mkdir -p "$WORK/state" "$WORK/spool" /run/munge
chown munge:munge /run/munge
[ -s /etc/munge/munge.key ] || { dd if=/dev/urandom bs=1 count=1024 of=/etc/munge/munge.key status=none; chown munge:munge /etc/munge/munge.key; chmod 400 /etc/munge/munge.key; }
# Ports other than SLURM's defaults, so that a SLURM already running on the machine is left alone.
cat >"$WORK/slurm.conf" <<EOF
ClusterName=robobo
SlurmctldHost=$NODE
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
SlurmctldPort=16817
SlurmdPort=16818
StateSaveLocation=$WORK/state
SlurmdSpoolDir=$WORK/spool
SlurmctldPidFile=$WORK/slurmctld.pid
SlurmdPidFile=$WORK/slurmd.pid
SlurmctldLogFile=$WORK/slurmctld.log
SlurmdLogFile=$WORK/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
SchedulerType=sched/backfill
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
JobCompType=jobcomp/none
MpiDefault=none
ReturnToService=2
KillWait=5
# Small, so that the grid below is spread over two job arrays, as on a site with a low MaxArraySize.
MaxArraySize=4
# The node claims 4 CPUs whatever the machine has (config_overrides), so that SLURM could run 4 one-CPU
# tasks at once and the array's throttle of 2, not the CPU count, is what is checked below.
SlurmdParameters=config_overrides
NodeName=$NODE CPUs=4 RealMemory=$MEM State=UNKNOWN
PartitionName=debug Nodes=ALL Default=YES MaxTime=INFINITE State=UP
EOF
export SLURM_CONF="$WORK/slurm.conf"

if ! pgrep -x munged >/dev/null; then
  runuser -u munge -- /usr/sbin/munged --foreground >"$WORK/munged.log" 2>&1 &
  PIDS+=($!)
fi
for _ in $(seq 50); do munge -n </dev/null >/dev/null 2>&1 && break; sleep 0.1; done
/usr/sbin/slurmctld -D -f "$SLURM_CONF" >"$WORK/slurmctld.out" 2>&1 &
PIDS+=($!)
/usr/sbin/slurmd -D -f "$SLURM_CONF" >"$WORK/slurmd.out" 2>&1 &
PIDS+=($!)
for _ in $(seq 100); do
  sinfo -h -o %T 2>/dev/null | grep -qx idle && break
  sleep 0.2
done
sinfo -h -o %T | grep -qx idle || { echo "slurm-test: the node never became idle" >&2; sinfo >&2 || true; exit 1; }
echo "slurm-test: cluster up ($NODE, 4 CPUs declared, $(nproc) present) in $(( $(date +%s) - started )) s"

# --- checks ----------------------------------------------------------------------------------------------
passed=0
failed=0
check() { # check DESCRIPTION COMMAND...: runs the command, counts and prints the outcome
  local description=$1
  shift
  if "$@"; then
    passed=$((passed + 1)); echo "ok    $description"
  else
    failed=$((failed + 1)); echo "FAIL  $description"
  fi
}
# wait_done JOBID...: until no job of the list is pending or running (at most 5 minutes).
wait_done() {
  local deadline=$(( $(date +%s) + 300 ))
  while [ -n "$(squeue -h -j "$(IFS=,; echo "$*")" -o %i 2>/dev/null)" ]; do
    [ "$(date +%s)" -lt "$deadline" ] || { echo "slurm-test: jobs $* still queued after 5 minutes" >&2; squeue >&2; return 1; }
    sleep 0.5
  done
}
job_state() { scontrol -o show job "$1" 2>/dev/null | grep -o 'JobState=[A-Z_]*' | head -1 | cut -d= -f2; }
finished_runs() { find "$@" -path '*/runs/*/result.json' 2>/dev/null | wc -l; }

# 1. The smoke grid (9 runs) as 5 slices: MaxArraySize 4 splits them into two arrays (4 + 1 tasks), %2.
GRID="$WORK/smoke"
"$BIN" slurm smoke --out "$GRID" --tasks 5 --throttle 2 --submit | tee "$WORK/submit.txt"
arrays=$(awk '/^array job/ {sub(":", "", $3); print $3}' "$WORK/submit.txt")
merge_job=$(awk '/^merge job/ {sub(":", "", $3); print $3}' "$WORK/submit.txt")
check "two job arrays (MaxArraySize 4) and a merge job were submitted" \
  test "$(echo "$arrays" | wc -w)" = 2 -a -n "$merge_job"
check "the first array is throttled to 2 tasks at once" \
  grep -qx '#SBATCH --array=0-3%2' "$GRID/slurm/slices-1.sbatch"
# While the first array runs, count its running tasks: the throttle allows 2 of its 4 at once.
first_array=$(echo "$arrays" | head -1)
most=0
while [ -n "$(squeue -h -j "$first_array" -o %i 2>/dev/null)" ]; do
  running=$(squeue -h -j "$first_array" -t RUNNING -o %i 2>/dev/null | wc -l)
  [ "$running" -le "$most" ] || most=$running
  sleep 0.1
done
check "2 tasks of the first array ran at once, never more (seen: $most)" test "$most" = 2
# shellcheck disable=SC2086
wait_done $arrays "$merge_job"
check "the merge job completed" test "$(job_state "$merge_job")" = COMPLETED
# The same grid in one process, for comparison.
"$BIN" grid --preset smoke --out "$WORK/one" --jobs 2 >/dev/null 2>&1
check "merged summary.csv equals the one-process grid's" cmp "$GRID/summary.csv" "$WORK/one/summary.csv"
check "every run of the grid was run exactly once, in one slice" \
  test "$(find "$GRID/slices" -path '*/runs/*/result.json' | sed 's|.*/runs/||' | sort | uniq -u | wc -l)" = 9 \
  -a "$(finished_runs "$GRID/slices")" = 9
check "the merged grid holds the 9 runs" test "$(finished_runs "$GRID/runs")" = 9
check "the report was written" test -s "$GRID/report.html"

# 2. --shard detected inside an array task without --shard (an array from 1, as a person writes it).
AUTO="$WORK/auto"
auto_job=$(sbatch --parsable --array=1-3 --output="$WORK/auto-%a.out" \
  --wrap "exec '$BIN' grid --preset smoke --scenarios '$REPO/scenarios' --out '$AUTO'/\$SLURM_ARRAY_TASK_ID --jobs 1")
wait_done "$auto_job"
check "array tasks 1-3 found slices 1/3, 2/3, 3/3 themselves" \
  test "$(cat "$AUTO"/*/slice.json | grep -o '"shard": "[0-9/]*"' | sort | tr -d '\n')" \
  = '"shard": "1/3""shard": "2/3""shard": "3/3"'
"$BIN" merge --out "$AUTO/merged" "$AUTO"/1 "$AUTO"/2 "$AUTO"/3 >/dev/null
check "their merge equals the one-process grid" cmp "$AUTO/merged/summary.csv" "$WORK/one/summary.csv"

# 3. A slice killed with scancel mid-run and resubmitted redoes only its unfinished runs. A grid of slower
# runs (3 in one slice), so that the kill lands between the first finished run and the last.
cat >"$WORK/slow.ron" <<'EOF'
(
    tasks: ["avoid"],
    rewards: [(machine: "ground_truth"), (machine: "observation"), (machine: "state_machine")],
    seeds: 2,
    agent: "quick",
    episodes: {"avoid": 60},
    eval_episodes: 1,
    gifs: false,
)
EOF
SLOW="$WORK/slow"
"$BIN" slurm "$WORK/slow.ron" --scenarios "$REPO/scenarios" --out "$SLOW" --tasks 2 --throttle 2 --submit >"$WORK/slow.txt"
slow_array=$(awk '/^array job/ {sub(":", "", $3); print $3}' "$WORK/slow.txt")
slow_merge=$(awk '/^merge job/ {sub(":", "", $3); print $3}' "$WORK/slow.txt")
deadline=$(( $(date +%s) + 300 ))
until [ "$(finished_runs "$SLOW/slices/1")" -ge 1 ]; do
  [ "$(date +%s)" -lt "$deadline" ] || { echo "slurm-test: no run of slice 1 finished" >&2; exit 1; }
  sleep 0.1
done
scancel "${slow_array}_0"
wait_done "${slow_array}_0"
before=$(finished_runs "$SLOW/slices/1")
stamp() { find "$SLOW/slices/1/runs" -name result.json -printf '%p %i %T@\n' | sort; }
stamp >"$WORK/before.txt"
check "slice 1 was killed mid-slice ($before of 3 runs finished)" test "$before" -ge 1 -a "$before" -lt 3
check "the merge job does not start after a cancelled slice" test "$(job_state "$slow_merge")" = PENDING
scancel "$slow_merge"
resubmitted=$(sbatch --parsable --array=0 "$SLOW/slurm/slices-1.sbatch")
wait_done "$resubmitted" "$slow_array"
check "the resubmitted slice finished" test "$(finished_runs "$SLOW/slices/1")" = 3
stamp | grep -F -f "$WORK/before.txt" -x >"$WORK/still.txt" || true
check "its $before finished runs were kept, not redone (same inode and mtime of result.json)" \
  cmp -s "$WORK/before.txt" "$WORK/still.txt"
check "its log says it kept $before and ran $((3 - before))" \
  test "$(grep -c '^kept ' "$SLOW"/slurm/logs/slice-"${resubmitted}"_0.out)" = "$before" \
  -a "$(grep -c '^done ' "$SLOW"/slurm/logs/slice-"${resubmitted}"_0.out)" = "$((3 - before))"
# The array as a whole never succeeds (one task was cancelled): wait for its other task and the resubmission.
merge_by_hand=$(sbatch --parsable --dependency=afterok:"$resubmitted":"${slow_array}_1" "$SLOW/slurm/merge.sbatch")
wait_done "$merge_by_hand"
check "the merge submitted by hand completed with all 6 runs" \
  test "$(job_state "$merge_by_hand")" = COMPLETED -a "$(finished_runs "$SLOW/runs")" = 6

echo "slurm-test: $(( $(date +%s) - started )) s"
echo "$passed passed, $failed failed"
[ "$failed" = 0 ]
