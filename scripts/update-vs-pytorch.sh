#!/usr/bin/env bash
# The README's update-speed rows: `mrs bench --train` (MADDPG update rounds/s) against the PyTorch anchor
# (all agents' networks batched with bmm, `maddpg_torch_batched.py` of the team's shared benchmark folder),
# at batch 1024 and 256, interleaved run by run so that both see the same machine load; prints every run
# and the medians with their ratios.
#
#   scripts/update-vs-pytorch.sh [BENCH_DIR] [REPS]
#
# BENCH_DIR holds anchors/maddpg_torch_batched.py (default ../shared/bench beside the clone). It is copied
# to a temporary directory with its shape line set to scenario 4's (6 agents, obs 42, act 2, hidden 64) and
# the batch under test, and run there on the libtorch venv's Python (torch 2.13.0, the library mrs links),
# two threads as mrs; never copied into this repository. REPS defaults to 3. MRS_BIN overrides the mrs
# binary (default: the release build, built first).
set -euo pipefail
cd "$(dirname "$0")/.."
bench_dir="${1:-../shared/bench}"
reps="${2:-3}"
scenario=scenarios/scenario4.ron
source scripts/env.sh
python="$(cd "$LIBTORCH/../../../.." && pwd)/bin/python"
if [[ -z "${MRS_BIN:-}" ]]; then
    cargo build --release --quiet
    MRS_BIN="${CARGO_TARGET_DIR:-target}/release/mrs"
fi
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
dims="$("$MRS_BIN" compile "$scenario" --format json | python3 -c '
import json, sys
plan = json.load(sys.stdin)["plan"]
print(len(plan["agents"]), plan["obs_dim"], 2)')"   # every action space is two floats
read -r agents obs act <<<"$dims"
for batch in 1024 256; do
    sed -E "s/^N, OBS, ACT, B, H = .*/N, OBS, ACT, B, H = $agents, $obs, $act, $batch, 64/" \
        "$bench_dir/anchors/maddpg_torch_batched.py" >"$tmp/anchor_$batch.py"
    grep -q "^N, OBS, ACT, B, H = $agents, $obs, $act, $batch, 64$" "$tmp/anchor_$batch.py"
    echo "(batch_size: $batch)" >"$tmp/batch_$batch.ron"
done
rate() { python3 -c 'import json, sys; print(round(json.load(sys.stdin)["update_rounds_per_s"], 1))'; }
out="$tmp/runs.txt"
for _ in $(seq "$reps"); do
    echo "load $(cut -d' ' -f1 /proc/loadavg)" | tee -a "$out"
    for batch in 1024 256; do
        echo "pytorch_$batch $("$python" "$tmp/anchor_$batch.py" 2 2>/dev/null | sed -E 's/.*: ([0-9.]+) update rounds.*/\1/')" | tee -a "$out"
        echo "mrs_$batch $("$MRS_BIN" bench --train "$scenario" --config "$tmp/batch_$batch.ron" --format json | rate)" | tee -a "$out"
    done
done
python3 - "$out" <<'EOF'
import sys
sys.path.insert(0, "scripts")
from medians import read_runs
runs, med = read_runs(sys.argv[1])
print(f"load average during the runs: {min(runs['load']):.2f}-{max(runs['load']):.2f}")
for batch in (1024, 256):
    m, p = med[f"mrs_{batch}"], med[f"pytorch_{batch}"]
    print(f"batch {batch}: mrs {m:.1f} update rounds/s, PyTorch batched {p:.1f}: mrs / PyTorch {m / p:.2f}")
EOF
