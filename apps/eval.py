"""Evaluate a trained run or checkpoint on its env's fixed validation tasks.

    uv run apps/eval.py runs/<run-folder>                  # latest checkpoint of the run
    uv run apps/eval.py runs/<run>/checkpoints/step_0000060000
    uv run apps/eval.py path/to/learner.json --env SafeNav/SweepGoal-v0

Prints and writes (``<run>/eval/<time>/`` or ``--out``) a Markdown table with SR, CR, MTSC, TTR,
mean cost and the median per-action inference time, and trajectory PNGs of the first ``--plots``
validation tasks (with SPEIS' predicted subgoals and their spread along the path).
"""

from __future__ import annotations

import tyro

from safenav_train import EvalOptions, evaluate_run, run_cli


def main() -> None:
    run_cli(evaluate_run, tyro.cli(EvalOptions, description=__doc__))


if __name__ == "__main__":
    main()
