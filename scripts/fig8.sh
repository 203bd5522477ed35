#!/usr/bin/env bash
# Fig. 7 and Fig. 8 equivalents in one go: MADDPG and DDPG trained on one scenario for each seed; each
# pair evaluated in self-play and cross-play (predators of one algorithm against opponents of the other,
# same seed), results kept in the run directories' evals.json; then `mrs report --compare` writes
# OUT_DIR/compare.md (summary per algorithm, win-rate table with 95% Wilson intervals, every run) and
# OUT_DIR/plots/compare-returns.{svg,png} (return per role over env steps, mean over seeds, min–max band).
#
# Usage: scripts/fig8.sh [SCENARIO] [STEPS] [SEEDS] [ROUNDS] [OUT_DIR] [TRAIN_FLAGS...]
#   SCENARIO  default scenarios/scenario4.ron      STEPS   env steps per run, default 40000
#   SEEDS     comma-separated, default 1,2,3,4      ROUNDS  evaluation rounds per pairing, default 300
#   OUT_DIR   default runs/fig8 (its maddpg/ and ddpg/ are replaced)
#   TRAIN_FLAGS  passed to every `mrs train` (e.g. --device cuda, --num-envs 64)
#   WINDOW    (environment) smoothing window of the curves in episodes, default 50
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
scenario="${1:-scenarios/scenario4.ron}"; steps="${2:-40000}"; seeds="${3:-1,2,3,4}"; rounds="${4:-300}"
out="${5:-runs/fig8}"
shift $(($# < 5 ? $# : 5))
mrs="$root/scripts/mrs"
IFS=, read -ra seed_list <<<"$seeds"
algos=(maddpg ddpg)
mkdir -p "$out"
for algo in "${algos[@]}"; do rm -rf "${out:?}/$algo"; done
start=$SECONDS
for seed in "${seed_list[@]}"; do
  for algo in "${algos[@]}"; do
    "$mrs" train "$scenario" --algo "$algo" --steps "$steps" --seed "$seed" --runs "$out/$algo/seed-$seed" "$@" >&2
  done
done
run() { local dirs=("$out/$1/seed-$2"/*/); echo "${dirs[0]%/}"; }
for seed in "${seed_list[@]}"; do
  for pred in "${algos[@]}"; do
    for opp in "${algos[@]}"; do
      echo "seed $seed: $pred predators vs $opp opponents" >&2
      "$mrs" eval "$(run "$pred" "$seed")" --scenario "$scenario" --predators "$(run "$pred" "$seed")" \
        --opponents "$(run "$opp" "$seed")" --rounds "$rounds" --save >&2
    done
  done
done
"$mrs" report --compare "$out/maddpg" "$out/ddpg" --out "$out" --window "${WINDOW:-50}"
echo "$((SECONDS - start)) s wall (training, evaluation, report)" >&2
