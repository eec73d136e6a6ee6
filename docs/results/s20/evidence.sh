#!/bin/bash
# Prints docs/results/s20/evidence.md: each command, then its output.
# Run from the repository root on the machine that holds the run folders:
#   bash docs/results/s20/evidence.sh > docs/results/s20/evidence.md
set -euo pipefail
run() { echo; echo "\`uv run python $*\`"; echo; uv run python "$@" 2>&1; }
matched() { run benchmarks/compare_evals.py matched "$@" --from 100000 --to 500000 | sed 's/^\(A\|B\|[0-9]\|best\)/- \1/'; }
ENT0_S0=$(ls -d runs/s20/pl2_demo500_n5_a005_ent0/*seed0*)
ENT0_S1=$(ls -d runs/s20/pl2_demo500_n5_a005_ent0/*seed1*)
SP_S0=$(ls -d runs/s17/pl2_demo500_n5_a005/*seed0*)
SP_S1=$(ls -d runs/s19/pl2_demo500_n5_a005/*seed1*)
SL_S0=$(ls -d runs/s17/pl2_demo500_n5_saclag/*seed0*)
SL_S1=$(ls -d runs/s19/pl2_demo500_n5_saclag/*seed1*)
ALL="$ENT0_S0 $ENT0_S1 $SP_S0 $SP_S1 $SL_S0 $SL_S1"
echo "# Twentieth session: SPEIS with an entropy floor on level 2 (500 demonstrations)"
run benchmarks/compare_evals.py table $ALL --steps 100000 150000 200000 250000 300000 400000 500000 --target-sr 70 --target-cr 5
echo; echo "## SPEIS + entropy floor against SAC-Lag, same seed"
matched "$ENT0_S0" "$SL_S0"
matched "$ENT0_S1" "$SL_S1"
echo; echo "## SPEIS + entropy floor against SPEIS without it, same seed"
matched "$ENT0_S0" "$SP_S0"
matched "$ENT0_S1" "$SP_S1"
echo; echo "## Cross-seed pairs (SPEIS + floor against the other SAC-Lag seed)"
matched "$ENT0_S0" "$SL_S1"
matched "$ENT0_S1" "$SL_S0"
echo; echo "## Batch entropy, the floor's coefficient β and λ after 100k"
run benchmarks/progress_column.py $ALL --column train/entropy --after 100000
run benchmarks/progress_column.py $ENT0_S0 $ENT0_S1 --column train/entropy_coef --after 100000
run benchmarks/progress_column.py $ALL --column train/lambda --after 100000
run benchmarks/progress_column.py $ENT0_S0 $ENT0_S1 --column perf/sps --after 25000
run benchmarks/progress_column.py "$SL_S0" --column perf/sps --after 385000
