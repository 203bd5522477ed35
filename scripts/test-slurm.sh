#!/usr/bin/env bash
# `mrs sweep --on slurm` against a real Slurm: installs Debian's slurm-wlm and munge where missing, starts
# munged, slurmctld and slurmd for one node (this machine, as root, no cgroups) with all state in a temp
# directory, submits the tiny sweep tests/sweeps/tiny.ron (2 seeds × 2 settings, a few hundred env steps a
# task) as a job array plus its pairings job, waits for the tasks' done-markers and the report, checks
# `mrs report --sweep`, checks that the same sweep run `--on local` gives identical metrics per task, and
# stops the daemons. Where Slurm cannot be installed or started it prints SKIPPED and why, and exits 0.
#
# Usage: scripts/test-slurm.sh            (run by scripts/test.sh; MRS=path/to/mrs to use a given binary)
set -euo pipefail
cd "$(dirname "$0")/.."
start=$SECONDS
skip() { echo "SKIPPED scripts/test-slurm.sh: $*" >&2; exit 0; }
fail() { echo "FAILED scripts/test-slurm.sh: $*" >&2; exit 1; }

missing=()
for b in munged munge slurmctld slurmd sbatch sinfo scancel; do
  command -v "$b" >/dev/null || missing+=("$b")
done
if ((${#missing[@]})); then
  [[ $(id -u) == 0 ]] || skip "Slurm is not installed (${missing[*]} missing) and installing it needs root"
  command -v apt-get >/dev/null || skip "Slurm is not installed (${missing[*]} missing) and there is no apt-get"
  echo "installing slurm-wlm and munge (apt-get) ..." >&2
  export DEBIAN_FRONTEND=noninteractive
  apt-get install -y -q slurm-wlm munge >/tmp/mrs-test-slurm-apt.log 2>&1 ||
    { apt-get update -q && apt-get install -y -q slurm-wlm munge; } >>/tmp/mrs-test-slurm-apt.log 2>&1 ||
    skip "apt-get install slurm-wlm munge failed (no network or no package source?); see /tmp/mrs-test-slurm-apt.log"
  for b in "${missing[@]}"; do
    command -v "$b" >/dev/null || skip "$b is still not on PATH after installing slurm-wlm and munge"
  done
fi
[[ $(id -u) == 0 ]] || skip "slurmctld and slurmd run as root in this test, and this is not root"

if [[ -z ${MRS:-} ]]; then
  source scripts/env.sh
  # The test profile: the binary `cargo test` already built, so nothing is compiled again.
  cargo build --locked --quiet --profile test --bin mrs
  MRS=$PWD/target/debug/mrs
fi
[[ -x $MRS ]] || fail "no mrs binary at $MRS"

tmp=$(mktemp -d /tmp/mrs-test-slurm.XXXXXX)
cleanup() {
  scancel --quiet --user=root 2>/dev/null || true
  for pid in "$tmp/slurmd.pid" "$tmp/slurmctld.pid" "$tmp/munge/munged.pid"; do
    [[ -s $pid ]] && kill "$(cat "$pid")" 2>/dev/null || true
  done
  sleep 1
  rm -rf "$tmp"
}
trap cleanup EXIT

# munge: a fresh key and its own socket, so a system munged (if any) is left alone.
mkdir -p "$tmp/munge" "$tmp/state" "$tmp/spool" "$tmp/log"
chmod 700 "$tmp/munge"
dd if=/dev/urandom of="$tmp/munge/munge.key" bs=1024 count=1 status=none
chmod 400 "$tmp/munge/munge.key"
munged --force --key-file="$tmp/munge/munge.key" --socket="$tmp/munge/munge.socket" \
  --pid-file="$tmp/munge/munged.pid" --log-file="$tmp/munge/munged.log" --seed-file="$tmp/munge/seed" ||
  skip "munged did not start: $(tail -n 3 "$tmp/munge/munged.log" 2>/dev/null)"
munge -S "$tmp/munge/munge.socket" -n | unmunge -S "$tmp/munge/munge.socket" >/dev/null ||
  skip "munge cannot encode and decode a credential"

# One node: this machine as slurmd -C sees it (CPUs, memory), under its short host name.
host=$(hostname -s)
node=$(slurmd -C | head -n 1 | sed -e "s/^NodeName=[^ ]*//" -e "s/UpTime=.*//")
port=$((20000 + ($$ % 5000) * 2))
export SLURM_CONF=$tmp/slurm.conf
cat >"$SLURM_CONF" <<EOF
ClusterName=mrstest
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=$port
SlurmdPort=$((port + 1))
AuthType=auth/munge
AuthInfo=socket=$tmp/munge/munge.socket
CredType=cred/munge
SlurmUser=root
SlurmdUser=root
StateSaveLocation=$tmp/state
SlurmdSpoolDir=$tmp/spool
SlurmctldPidFile=$tmp/slurmctld.pid
SlurmdPidFile=$tmp/slurmd.pid
SlurmctldLogFile=$tmp/log/slurmctld.log
SlurmdLogFile=$tmp/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
SchedulerType=sched/backfill
SchedulerParameters=sched_interval=1
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
MpiDefault=none
ReturnToService=2
KillWait=5
MinJobAge=300
NodeName=$host NodeAddr=127.0.0.1 $node State=UNKNOWN
PartitionName=debug Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
slurmctld -i -f "$SLURM_CONF" || skip "slurmctld did not start: $(tail -n 5 "$tmp/log/slurmctld.log" 2>/dev/null)"
slurmd -f "$SLURM_CONF" || skip "slurmd did not start: $(tail -n 5 "$tmp/log/slurmd.log" 2>/dev/null)"
for _ in $(seq 60); do
  [[ $(sinfo -h -o %T 2>/dev/null) == idle ]] && break
  sleep 0.5
done
[[ $(sinfo -h -o %T 2>/dev/null) == idle ]] ||
  skip "the Slurm node did not come up: $(sinfo 2>&1 | tail -n 2); $(tail -n 5 "$tmp/log/slurmd.log")"
echo "slurm up after $((SECONDS - start)) s" >&2

sweep=tests/sweeps/tiny.ron
out=$tmp/on-slurm
"$MRS" sweep "$sweep" --on slurm --jobs 2 --out "$out" --quiet
tasks=$(find "$out" -maxdepth 1 -mindepth 1 -type d -name '0*' | wc -l)
((tasks == 0)) || fail "submission already created task directories"
# Wait for every task's done-marker and the report the pairings job writes (no accounting: no sacct).
expect=$("$MRS" sweep "$sweep" --dry-run --out "$out" | tail -n +2 | wc -l)
for _ in $(seq 600); do
  done_tasks=$(find "$out" -maxdepth 2 -name task.json | wc -l)
  ((done_tasks == expect)) && [[ -s $out/sweep.json ]] && break
  sleep 0.5
done
if ! [[ -s $out/sweep.json ]] || ((done_tasks != expect)); then
  squeue >&2 || true
  tail -n 20 "$out"/logs/* "$tmp"/log/* >&2 || true
  fail "$done_tasks of $expect tasks (and the pairings job) finished within 300 s"
fi
"$MRS" report --sweep "$out" >/dev/null
grep -q '"complete": true' "$out/sweep.json" || fail "the report says the sweep is incomplete"
cells=$(grep -c '"arm": "self"' "$out/sweep.json")
((cells == 2)) || fail "expected 2 grid cells in sweep.json, found $cells"
grep -q '"cross_play": \[$' "$out/sweep.json" && grep -q '"opponents": ' "$out/sweep.json" ||
  fail "sweep.json has no cross-play rows"
grep -q 'task-0.log' <<<"$(ls "$out/logs")" || fail "no per-task Slurm log"
echo "slurm sweep done after $((SECONDS - start)) s" >&2

# The same sweep here: identical metrics per task (wall seconds aside) and identical cross-play.
local_out=$tmp/on-local
"$MRS" sweep "$sweep" --jobs 2 --out "$local_out" --quiet >/dev/null
for marker in "$out"/*/task.json; do
  id=$(basename "$(dirname "$marker")")
  diff <(grep -v '"wall s"' "$marker") <(grep -v '"wall s"' "$local_out/$id/task.json") >&2 ||
    fail "task $id: Slurm and local runs differ"
done
diff <(sed -n '/"cross_play"/,$p' "$out/sweep.json") <(sed -n '/"cross_play"/,$p' "$local_out/sweep.json") >&2 ||
  fail "cross-play differs between the Slurm and the local run"
echo "ok: scripts/test-slurm.sh: $expect tasks on Slurm, same metrics as --on local, $((SECONDS - start)) s" >&2
