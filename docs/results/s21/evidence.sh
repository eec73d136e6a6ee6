#!/bin/bash
# Prints docs/results/s21/evidence.md: each command, then its output.
# Run from the repository root on the machine that holds the run folders:
#   bash docs/results/s21/evidence.sh > docs/results/s21/evidence.md
set -euo pipefail
run() { echo; echo "\`uv run python $*\`"; echo; uv run python "$@" 2>&1; }
one() { local d; d=$(ls -d $1); [ "$(echo "$d" | wc -l)" = 1 ] || { echo "not one run: $1" >&2; exit 1; }; echo "$d"; }
SP0=$(one 'runs/s20/pl2_demo500_n5_a005_ent0/*seed0*')
SP1=$(one 'runs/s20/pl2_demo500_n5_a005_ent0/*seed1*')
SP2=$(one 'runs/s21/pl2_demo500_n5_a005_ent0/*seed2*')
SL0=$(one 'runs/s17/pl2_demo500_n5_saclag/*seed0*')
SL1=$(one 'runs/s19/pl2_demo500_n5_saclag/*seed1*')
SL2=$(one 'runs/s21/pl2_demo500_n5_saclag/*seed2*')
RANGE="--from 100000 --to 500000"
echo "# Twenty-first session: a third seed pair on level 2 (500 demonstrations; SPEIS with the entropy floor)"
run benchmarks/compare_evals.py table $SP0 $SP1 $SP2 $SL0 $SL1 $SL2 --steps 100000 150000 200000 250000 300000 400000 500000 --target-sr 70 --target-cr 5
echo; echo "## SPEIS + floor (A) against SAC-Lag (B), same seed, pooled over the three seeds"
run benchmarks/compare_evals.py pooled --pair $SP0 $SL0 --pair $SP1 $SL1 --pair $SP2 $SL2 $RANGE
echo; echo "## The same three pairs at 500k alone (the mean SR row is the mean final SR over the seeds)"
run benchmarks/compare_evals.py pooled --pair $SP0 $SL0 --pair $SP1 $SL1 --pair $SP2 $SL2 --from 500000 --to 500000
echo; echo "## Every SPEIS seed against every SAC-Lag seed (nine pairs)"
run benchmarks/compare_evals.py pooled \
  --pair $SP0 $SL0 --pair $SP0 $SL1 --pair $SP0 $SL2 \
  --pair $SP1 $SL0 --pair $SP1 $SL1 --pair $SP1 $SL2 \
  --pair $SP2 $SL0 --pair $SP2 $SL1 --pair $SP2 $SL2 $RANGE
echo; echo "## The new runs: batch entropy, the floor's β, λ and speed"
run benchmarks/progress_column.py $SP2 $SL2 --column train/entropy --after 100000
run benchmarks/progress_column.py $SP2 --column train/entropy_coef --after 100000
run benchmarks/progress_column.py $SP2 $SL2 --column train/lambda --after 100000
run benchmarks/progress_column.py $SP2 $SL2 --column perf/sps --after 25000
echo; echo "## The paper's level 1 with the floor (one seed, stopped at the session's end)"
L1H=$(one 'runs/s21/pl1_demo500_n5_a005_ent0/*seed0*')
L1S0=$(one 'runs/s16/pl1_demo500_n5_a005/*seed0*')
L1S1=$(one 'runs/s16/pl1_demo500_n5_a005/*seed1*')
L1S2=$(one 'runs/s16/pl1_demo500_n5_a005/*seed2*')
L1SL=$(one 'runs/s18/pl1_demo500_n5_saclag/*seed0*')
run benchmarks/compare_evals.py table $L1H $L1S0 $L1S1 $L1S2 $L1SL --steps 50000 80000 100000 120000 150000 200000 --target-sr 70 --target-cr 5
run benchmarks/compare_evals.py pooled --pair $L1H $L1S0 --pair $L1H $L1SL
run benchmarks/progress_column.py $L1H $L1S0 --column train/entropy --after 50000
