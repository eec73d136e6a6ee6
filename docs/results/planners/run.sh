#!/usr/bin/env bash
# Every planner figure in docs/RESULTS.md ("planners"): the table rows and the ablations.
#   bash docs/results/planners/run.sh            # ≈ 25 min on the 2-core development machine
#   FORCE=1 bash docs/results/planners/run.sh    # rerun the folders that already have results
# then: uv run python benchmarks/planner_table.py docs/results/planners/*/ > docs/results/planners/table.md
set -euo pipefail
cd "$(dirname "$0")/../../.."
OUT=docs/results/planners
run() {
  local name=$1; shift
  if [[ -f "$OUT/$name/results.json" && -z "${FORCE:-}" ]]; then echo "$name: done before"; return; fi
  rm -rf "${OUT:?}/$name"
  uv run apps/plan.py --out "$OUT/$name" "$@" > "$OUT/$name.log" 2>&1
  tail -n 6 "$OUT/$name.log"
}
# the table: 50 validation tasks × 5 runs (the paper's 5 runs per task), defaults otherwise
run l1_rrt-dubins --env SafeNav/PolampLevel1-v0 --planner rrt-dubins
run l2_rrt-dubins --env SafeNav/PolampLevel2-v0 --planner rrt-dubins
run l1_rrt-star --env SafeNav/PolampLevel1-v0 --planner rrt-star
# RRT* on level 2: one run of the 50 tasks (151 s here; 5 runs would take ~13 min)
run l2_rrt-star --env SafeNav/PolampLevel2-v0 --planner rrt-star --runs 1
# ablations of the defaults: 2 runs each
run ablation_l1_inflation0 --env SafeNav/PolampLevel1-v0 --runs 2 --plots 1 --inflation 0
run ablation_l1_inflation0.3 --env SafeNav/PolampLevel1-v0 --runs 2 --plots 1 --inflation 0.3
run ablation_l1_lookahead3.5 --env SafeNav/PolampLevel1-v0 --runs 2 --plots 1 --lookahead 3.5
run ablation_l1_range5 --env SafeNav/PolampLevel1-v0 --runs 2 --plots 1 --planner-range 5
run ablation_l2_inflation0 --env SafeNav/PolampLevel2-v0 --runs 2 --plots 1 --inflation 0
run ablation_l2_range5 --env SafeNav/PolampLevel2-v0 --runs 2 --plots 1 --planner-range 5
