#!/usr/bin/env bash
# The README's speed table: `mrs bench` on scenario 4 with the plain loop's rules (1024 envs on 1 and 2
# threads, 1 env; and the shipped scenario 4, whose robots steer clear of obstacles, on 1 thread) against the
# plain-loop reference step, interleaved run by run so that both see the same machine load; prints every
# run and the medians with their ratios.
#
#   scripts/speed-vs-plain.sh [BENCH_DIR] [REPS]
#
# BENCH_DIR holds the reference (plain_loop_step.rs and its Cargo.toml; default ../shared/bench beside the clone); it
# is copied to a temporary directory and built there, never into this repository. REPS defaults to 7.
# MRS_BIN overrides the mrs binary (default: the release build, built first).
set -euo pipefail
cd "$(dirname "$0")/.."
bench_dir="${1:-../shared/bench}"
reps="${2:-7}"
shipped=scenarios/scenario4.ron
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
# The plain loop's rules: scenario 4 without the robots' own obstacle steering (`steer_clear`, which the
# reference step does not have); the shipped scenario 4, which steers, gets a row of its own.
scenario="$tmp/scenario4-plain-rules.ron"
printf 'Scenario(extends: "%s", obstacles: (steer_clear: false))\n' "$PWD/$shipped" >"$scenario"
cp "$bench_dir/Cargo.toml" "$bench_dir/plain_loop_step.rs" "$tmp/"
(cd "$tmp" && CARGO_TARGET_DIR="$tmp/target" cargo build --release --quiet)
plain="$tmp/target/release/simfeas"
if [[ -z "${MRS_BIN:-}" ]]; then
    source scripts/env.sh
    cargo build --release --quiet
    MRS_BIN="${CARGO_TARGET_DIR:-target}/release/mrs"
fi
rate() { python3 -c 'import json, sys; print(round(json.load(sys.stdin)["env_steps_per_s"]))'; }
out="$tmp/runs.txt"
for _ in $(seq "$reps"); do
    echo "load $(cut -d' ' -f1 /proc/loadavg)" | tee -a "$out"
    echo "plain $("$plain" 1024 | sed -E 's/.*: ([0-9]+) env-steps.*/\1/')" | tee -a "$out"
    echo "mrs_1024_1t $(MRS_SIM_THREADS=1 "$MRS_BIN" bench $scenario --num-envs 1024 --steps 300 --format json | rate)" | tee -a "$out"
    echo "mrs_1024_2t $(MRS_SIM_THREADS=2 "$MRS_BIN" bench $scenario --num-envs 1024 --steps 300 --format json | rate)" | tee -a "$out"
    echo "mrs_1024_1t_steer $(MRS_SIM_THREADS=1 "$MRS_BIN" bench $shipped --num-envs 1024 --steps 300 --format json | rate)" | tee -a "$out"
    echo "mrs_1 $("$MRS_BIN" bench $scenario --num-envs 1 --steps 200000 --format json | rate)" | tee -a "$out"
done
python3 - "$out" <<'EOF'
import sys
sys.path.insert(0, "scripts")
from medians import read_runs
runs, med = read_runs(sys.argv[1])
print(f"medians of {len(runs['plain'])} interleaved runs (load average {min(runs['load'])}-{max(runs['load'])}):")
print(f"  plain loop, 1024 envs, 1 core:  {med['plain']:>12,.0f} env-steps/s")
for k, what in [("mrs_1024_1t", "mrs, 1024 envs, 1 thread"), ("mrs_1024_2t", "mrs, 1024 envs, 2 threads"), ("mrs_1", "mrs, 1 env"), ("mrs_1024_1t_steer", "mrs, steering, 1024 envs, 1 t")]:
    print(f"  {what + ':':<31} {med[k]:>12,.0f} env-steps/s  ({med[k] / med['plain']:.2f} of the plain loop)")
print(f"  2 threads / 1 thread: {med['mrs_1024_2t'] / med['mrs_1024_1t']:.2f}")
EOF
