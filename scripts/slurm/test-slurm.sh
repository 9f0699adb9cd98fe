#!/usr/bin/env bash
# The Slurm workflow on a real, private, one-node Slurm: installs Debian's slurm-wlm and munge if
# needed, starts munged, slurmctld and slurmd in the foreground as background processes (no
# systemd) with a private configuration (SLURM_CONF), ports, sockets and state in a temporary
# folder, submits studies/smoke.toml as a 4-task array with scripts/slurm/campaign.sbatch and the
# merge as a dependent job (scripts/slurm/merge.sbatch, --dependency=afterok), and compares the
# merged folder byte for byte with the merge of an unsharded run. Stops the daemons by pid.
# Skipped, saying why, where the machine cannot run Slurm (not root, no Debian packages).
# Called by scripts/test.sh after the build; MARTHS_BIN and MARTHS_DIST as for the tests.
set -euo pipefail
cd "$(dirname "$0")/../.."
root=$PWD
export MARTHS_BIN=${MARTHS_BIN:-$root/target/release/marths}
export MARTHS_DIST=${MARTHS_DIST:-$root/dist}
started=$SECONDS

skip() {
  echo "slurm test: SKIPPED: $*"
  exit 0
}
fail() {
  echo "slurm test: FAILED: $*" >&2
  exit 1
}

[ "$(uname -s)" = Linux ] || skip "Slurm daemons run on Linux only (this is $(uname -s))"
[ "$(id -u)" -eq 0 ] || skip "starting munged, slurmctld and slurmd needs root (running as $(id -un))"
[ -x "$MARTHS_BIN" ] || fail "$MARTHS_BIN is not built (cargo build --release)"
[ -f "$MARTHS_DIST/benchmark.ssp" ] || fail "$MARTHS_DIST has no benchmark.ssp (marths package)"
if ! command -v slurmctld >/dev/null || ! command -v slurmd >/dev/null \
  || ! command -v sbatch >/dev/null || ! command -v munged >/dev/null; then
  command -v apt-get >/dev/null || skip "slurm-wlm and munge are not installed and there is no apt-get"
  echo "slurm test: installing slurm-wlm and munge"
  if ! { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq \
    --no-install-recommends slurm-wlm munge >/dev/null; }; then
    skip "apt-get could not install slurm-wlm and munge (no access to Debian's packages?)"
  fi
fi
[ -r /etc/munge/munge.key ] || fail "/etc/munge/munge.key is missing (the munge package creates it)"

tmp=$(mktemp -d /tmp/marths-slurm.XXXXXX)
pids=()
cleanup() {
  local status=$?
  for ((i = ${#pids[@]} - 1; i >= 0; i--)); do
    kill "${pids[i]}" 2>/dev/null || true
    wait "${pids[i]}" 2>/dev/null || true
  done
  if [ "$status" -ne 0 ]; then
    for log in "$tmp"/*.log "$tmp"/out/*; do
      [ -f "$log" ] && { echo "--- $log"; tail -n 30 "$log"; }
    done >&2
  fi
  rm -rf "$tmp"
}
trap cleanup EXIT

# munge, on its own socket.
chmod 755 "$tmp"
munged -F -f --socket="$tmp/munge.sock" --pid-file="$tmp/munged.pid" \
  --log-file="$tmp/munged.log" --seed-file="$tmp/munged.seed" >"$tmp/munged.stdout.log" 2>&1 &
pids+=($!)
for _ in $(seq 100); do [ -S "$tmp/munge.sock" ] && break; sleep 0.1; done
[ -S "$tmp/munge.sock" ] || fail "munged did not start"

# Two free ports on the loopback interface.
read -r ctld_port slurmd_port < <(python3 -c '
import socket
s = [socket.socket() for _ in range(2)]
for x in s: x.bind(("127.0.0.1", 0))
print(*[x.getsockname()[1] for x in s])')
host=$(hostname -s)
node=$(slurmd -C | head -n 1)
mkdir -p "$tmp/state" "$tmp/spool" "$tmp/out"
export SLURM_CONF=$tmp/slurm.conf
cat >"$SLURM_CONF" <<CONF
ClusterName=marths-test
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=$ctld_port
SlurmdPort=$slurmd_port
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$tmp/munge.sock
CredType=cred/munge
StateSaveLocation=$tmp/state
SlurmdSpoolDir=$tmp/spool
SlurmctldPidFile=$tmp/slurmctld.pid
SlurmdPidFile=$tmp/slurmd.pid
SlurmctldLogFile=$tmp/slurmctld.log
SlurmdLogFile=$tmp/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
JobCompType=jobcomp/none
SchedulerParameters=batch_sched_delay=0
MpiDefault=none
ReturnToService=2
$node NodeAddr=127.0.0.1 State=UNKNOWN
PartitionName=test Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF

slurmctld -D -f "$SLURM_CONF" >"$tmp/slurmctld.stdout.log" 2>&1 &
pids+=($!)
for _ in $(seq 100); do scontrol ping 2>/dev/null | grep -q UP && break; sleep 0.2; done
scontrol ping | grep -q UP || fail "slurmctld did not answer"
slurmd -D -f "$SLURM_CONF" >"$tmp/slurmd.stdout.log" 2>&1 &
pids+=($!)
for _ in $(seq 100); do sinfo -h -o %T 2>/dev/null | grep -q idle && break; sleep 0.2; done
sinfo -h -o %T | grep -q idle || fail "the node did not become idle ($(sinfo -h -o %T))"
echo "slurm test: Slurm $(sinfo -V | cut -d' ' -f2) up after $((SECONDS - started)) s"

# The reference: the whole study, unsharded, merged.
"$MARTHS_BIN" campaign studies/smoke.toml --out "$tmp/whole" --quiet --dist "$MARTHS_DIST" 2>/dev/null
"$MARTHS_BIN" campaign merge "$tmp/whole" --out "$tmp/whole-merged" >/dev/null

# The workflow of docs/campaign.md ("On a Slurm cluster"): a 4-task array (1 core each: two at a time on this node) and the
# merge as a dependent job.
jid=$(sbatch --parsable --array=0-3 --cpus-per-task=1 --output="$tmp/out/%A_%a.out" \
  scripts/slurm/campaign.sbatch studies/smoke.toml "$tmp/array")
mid=$(sbatch --parsable --dependency=afterok:"$jid" --output="$tmp/out/merge.out" \
  scripts/slurm/merge.sbatch "$tmp/array" "$tmp/array-merged")
for _ in $(seq 900); do
  [ -z "$(squeue -h -j "$jid,$mid" 2>/dev/null)" ] && break
  sleep 0.2
done
[ -z "$(squeue -h -j "$jid,$mid")" ] || fail "the jobs did not finish in 180 s: $(squeue -j "$jid,$mid")"
states=$(scontrol -o show job "$jid" | grep -o 'JobState=[A-Z]*' | sort | uniq -c | tr -s ' ')
[ "$states" = " 4 JobState=COMPLETED" ] || fail "array tasks: $states"
scontrol -o show job "$mid" | grep -q 'JobState=COMPLETED' \
  || fail "the merge job: $(scontrol -o show job "$mid" | grep -o 'JobState=[A-Z]* Reason=[^ ]*')"
for k in 0 1 2 3; do
  [ -s "$tmp/array/trials.$k-of-4.jsonl" ] || fail "task $k wrote no trials.$k-of-4.jsonl"
done
diff -r "$tmp/whole-merged" "$tmp/array-merged" >/dev/null \
  || fail "the merged 4-task array differs from the whole run: $(diff -rq "$tmp/whole-merged" "$tmp/array-merged")"
n=$(find "$tmp/array-merged" -type f | wc -l)
echo "slurm test: PASSED: the merge of a 4-task array (job $jid, merge job $mid after it)" \
  "equals the unsharded run byte for byte ($n files), $((SECONDS - started)) s in all"
