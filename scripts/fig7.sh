#!/usr/bin/env bash
# Fig. 7 equivalent: MADDPG and DDPG trained on one scenario, evaluated in self-play and cross-play
# (predators of one algorithm against opponents of the other), with 95% Wilson intervals.
# Usage: scripts/fig7.sh [SCENARIO] [STEPS] [SEED] [ROUNDS] [OUT_DIR]
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
scenario="${1:-scenarios/scenario4.ron}"; steps="${2:-40000}"; seed="${3:-1}"; rounds="${4:-300}"
out="${5:-runs/fig7}"
mrs="$root/scripts/mrs"
mkdir -p "$out"
for algo in maddpg ddpg; do
  rm -rf "${out:?}/$algo"
  "$mrs" train "$scenario" --algo "$algo" --steps "$steps" --seed "$seed" --runs "$out/$algo" >&2
done
run() { echo "$out/$1"/*/; }
for pred in maddpg ddpg; do
  for opp in maddpg ddpg; do
    printf '%s predators vs %s opponents: ' "$pred" "$opp"
    "$mrs" eval "$(run "$pred")" --predators "$(run "$pred")" --opponents "$(run "$opp")" --rounds "$rounds" --json
  done
done
