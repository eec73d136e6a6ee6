"""What a local Ray costs apps/benchmark.py before its first trial trains.

    uv run python benchmarks/bench_ray_start.py --repeats 3

Each repeat, in a fresh process: ``import ray`` and ``ray.tune``; ``ray.init`` as the app calls
it (local, no dashboard, the app's ``uv run`` hook off); a Ray Tune grid of two no-op trials of
1 CPU each (worker start, trial bookkeeping); ``ray.shutdown``. Prints each phase's seconds per
repeat and the median.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys

_CHILD = r"""
import json, os, time, tempfile
os.environ.setdefault("RAY_ENABLE_UV_RUN_RUNTIME_ENV", "0")
t = [time.perf_counter()]
import ray
from ray import tune
t.append(time.perf_counter())
ray.init(num_cpus=NUM_CPUS, include_dashboard=False, log_to_driver=False)
t.append(time.perf_counter())

def noop(config):
    tune.report({"x": config["x"]})

with tempfile.TemporaryDirectory() as storage:
    tune.Tuner(
        tune.with_resources(noop, {"cpu": 1}),
        param_space={"x": tune.grid_search([0, 1])},
        run_config=tune.RunConfig(storage_path=storage, verbose=0),
    ).fit()
    t.append(time.perf_counter())
ray.shutdown()
t.append(time.perf_counter())
names = ["import", "init", "two no-op trials", "shutdown"]
print(json.dumps({n: b - a for n, a, b in zip(names, t, t[1:])}))
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--num-cpus", type=int, default=2)
    args = parser.parse_args()
    runs = []
    for k in range(args.repeats):
        code = _CHILD.replace("NUM_CPUS", str(args.num_cpus))
        out = subprocess.run(
            [sys.executable, "-c", code], capture_output=True, text=True, check=True
        ).stdout
        runs.append(json.loads(out.strip().splitlines()[-1]))
        print(f"repeat {k}: " + ", ".join(f"{n} {s:.1f} s" for n, s in runs[-1].items()))
    print(
        "median:   "
        + ", ".join(f"{n} {statistics.median(r[n] for r in runs):.1f} s" for n in runs[0])
        + f"; total {statistics.median(sum(r.values()) for r in runs):.1f} s"
    )


if __name__ == "__main__":
    main()
