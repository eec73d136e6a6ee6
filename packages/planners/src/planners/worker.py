"""One planner run in its own process: ``python -m planners.worker '<json request>'``.

Started by :func:`planners.evaluation.evaluate_runs`. It prints a line ``task`` after each task
and finally ``result <json list of outcomes>``; errors go to stderr with a non-zero exit."""

from __future__ import annotations

import json
import sys
from typing import Any

from planners.evaluation import evaluate_run
from planners.planning import PlannerConfig
from planners.tracking import TrackerConfig


def main(argv: list[str]) -> int:
    if len(argv) != 1:
        print("usage: python -m planners.worker '<json request>'", file=sys.stderr)
        return 2
    request: dict[str, Any] = json.loads(argv[0])
    planner = PlannerConfig(**request["planner"])
    if planner.planner == "lyapunov-rrt":
        from planners.lyapunov.evaluation import LyapunovRRTConfig
        from planners.lyapunov.evaluation import evaluate_run as evaluate_lyapunov

        outcomes = evaluate_lyapunov(
            request["env_id"],
            LyapunovRRTConfig(**request["lyapunov"]),
            run=int(request["run"]),
            seed=int(request["seed"]),
            max_tasks=request["max_tasks"],
            planner=planner,
            on_task=lambda _: print("task", flush=True),
            plot_dir=request.get("plot_dir"),
            plots=int(request.get("plots", 0)),
        )
        print("result " + json.dumps([o.to_dict() for o in outcomes]), flush=True)
        return 0
    outcomes = evaluate_run(
        request["env_id"],
        run=int(request["run"]),
        seed=int(request["seed"]),
        max_tasks=request["max_tasks"],
        planner=planner,
        tracker=TrackerConfig(**request["tracker"]),
        on_task=lambda _: print("task", flush=True),
        plot_dir=request.get("plot_dir"),
        plots=int(request.get("plots", 0)),
    )
    print("result " + json.dumps([o.to_dict() for o in outcomes]), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
