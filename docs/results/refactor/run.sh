#!/usr/bin/env bash
# Behaviour check for the #29 refactor: the same trainings before and after must give the same
# eval.csv bytes and the same final parameters. Usage (from the repo root):
#   bash docs/results/refactor/run.sh OUT_DIR [CASE ...] > fingerprints.txt
# (no CASE: all six; e.g. `run.sh /tmp/fp sweep-sac sweep-ris` runs the two quick ones only)
# then compare with docs/results/refactor/baseline.txt (recorded at the commit it names).
set -euo pipefail
out=${1:?usage: run.sh OUT_DIR [CASE ...]}
shift
all=(default polamp-speis point-saclag sweep-sac sweep-ris polamp-saclag-demos)
cases=("${@:-${all[@]}}")
[ $# -gt 0 ] || cases=("${all[@]}")
wanted() { local c; for c in "${cases[@]}"; do [ "$c" = "$1" ] && return 0; done; return 1; }
train() { local name=$1; shift; wanted "$name" || return 0; uv run apps/train.py "$@" --runs-dir "$out/$name" --no-progress-bar > "$out/$name.log" 2>&1; }
short=(--total-env-steps 3000 --learning-starts 1000 --eval-interval 1500 --eval-max-tasks 5)
mkdir -p "$out"
# the CLI of the #29 refactor (one subcommand per algorithm); the same six trainings as the
# pre-refactor commands in the comments
train default                    # uv run apps/train.py
train polamp-speis speis --env SafeNav/PolampLevel1-v0 --total-env-steps 20000 --eval-max-tasks 10
#   --env SafeNav/PolampLevel1-v0 --total-env-steps 20000 --eval-max-tasks 10
train point-saclag sac-lag --env SafeNav/PointGoal-v0 --total-env-steps 20000 --eval-max-tasks 10
#   --algo sac-lag --env SafeNav/PointGoal-v0 --total-env-steps 20000 --eval-max-tasks 10
train sweep-sac sac "${short[@]}"
#   --algo sac --total-env-steps 3000 --learning-starts 1000 --eval-interval 1500 --eval-max-tasks 5
train sweep-ris speis-nosafety "${short[@]}"
#   --algo speis-nosafety --total-env-steps 3000 --learning-starts 1000 --eval-interval 1500 --eval-max-tasks 5
train polamp-saclag-demos sac-lag --env SafeNav/PolampLevel1-v0 --demo-episodes 3 "${short[@]}" --learner.goal-frame env
#   --algo sac-lag --env SafeNav/PolampLevel1-v0 --demo-episodes 3 --total-env-steps 3000
#   --learning-starts 1000 --eval-interval 1500 --eval-max-tasks 5 --goal-frame
for name in "${cases[@]}"; do
  echo "$name $(uv run python benchmarks/behaviour_check.py "$out/$name"/*)"
done
