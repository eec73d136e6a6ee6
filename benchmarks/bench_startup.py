"""How long `apps/train.py` takes to answer `--help`, to reject a bad option, and to make its
first env step (the embedded default), on a warm cache.

    uv run python benchmarks/bench_startup.py                  # this tree, 5 rounds
    uv run python benchmarks/bench_startup.py --peer /tmp/old  # and an older checkout, interleaved

Each measurement is a fresh interpreter (``sys.executable``, so without ``uv run``'s own start of
about 0.1 s); the wall time runs from just before the process is spawned. The first env step is
found by a probe that wraps the vector env's ``step`` as its module loads and exits the process
there. A warm-up round compiles the bytecode and is not counted (``PYTHONDONTWRITEBYTECODE`` is
cleared for the children, as on a user's machine). ``--peer`` runs another source tree with this
tree's virtual environment (its packages' ``src`` folders go first on ``PYTHONPATH``); the rounds
alternate between the trees so that a slow phase of the machine hits both. Prints medians.
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import tyro

ROOT = Path(__file__).resolve().parent.parent

PROBE = r"""
import importlib.abc, importlib.util, os, runpy, sys, time

TARGETS = ("safenav_envs.safety_gym.vector", "safenav_envs.polamp.vector")


class _Wrap(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path, target=None):
        if name not in TARGETS:
            return None
        sys.meta_path.remove(self)
        spec = importlib.util.find_spec(name)
        sys.meta_path.insert(0, self)
        loader = spec.loader
        run = loader.exec_module

        def exec_module(module):
            run(module)
            for value in list(vars(module).values()):
                if isinstance(value, type) and "step" in vars(value):
                    original = value.step

                    def step(self, *args, _original=original, **kwargs):
                        print(f"FIRST_STEP {time.time():.6f}", flush=True)
                        os._exit(0)

                    value.step = step

        loader.exec_module = exec_module
        return spec


sys.meta_path.insert(0, _Wrap())
sys.argv = ["apps/train.py", *sys.argv[1:]]
runpy.run_path("apps/train.py", run_name="__main__")
"""


@dataclass(frozen=True)
class Args:
    rounds: int = 5
    """Counted rounds (after one warm-up round)."""
    peer: Path | None = None
    """Another checkout of this repository to measure beside this one."""


def _env(tree: Path) -> dict[str, str]:
    env = dict(os.environ)
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    env["OMP_NUM_THREADS"] = env.get("OMP_NUM_THREADS", "1")
    if tree != ROOT:
        srcs = sorted(str(p) for p in (tree / "packages").glob("*/src"))
        env["PYTHONPATH"] = os.pathsep.join([*srcs, env.get("PYTHONPATH", "")])
    return env


def _timed(cmd: list[str], tree: Path, runs_dir: str) -> float:
    start = time.time()
    proc = subprocess.run(
        cmd, cwd=tree, env=_env(tree), capture_output=True, text=True, check=False
    )
    end = time.time()
    for line in proc.stdout.splitlines():
        if line.startswith("FIRST_STEP "):
            return float(line.split()[1]) - start
    if cmd[-1] == "--help" and proc.returncode == 0:
        return end - start
    if "--no-such-option" in cmd and proc.returncode != 0:
        return end - start
    raise RuntimeError(f"{cmd} in {tree} failed (rc {proc.returncode}):\n{proc.stderr[-2000:]}")


def measure(tree: Path, runs_dir: str) -> dict[str, float]:
    py = sys.executable
    return {
        "--help": _timed([py, "apps/train.py", "--help"], tree, runs_dir),
        "bad option": _timed([py, "apps/train.py", "--no-such-option"], tree, runs_dir),
        "first env step": _timed([py, "-c", PROBE, "--runs-dir", runs_dir], tree, runs_dir),
    }


def main(args: Args) -> None:
    trees = {"this tree": ROOT}
    if args.peer is not None:
        trees["peer"] = args.peer.resolve()
    seconds: dict[str, dict[str, list[float]]] = {name: {} for name in trees}
    with tempfile.TemporaryDirectory() as runs_dir:
        for i in range(args.rounds + 1):
            for name, tree in trees.items():
                result = measure(tree, runs_dir)
                if i == 0:
                    continue  # warm-up: bytecode, page cache
                for key, value in result.items():
                    seconds[name].setdefault(key, []).append(value)
    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    print(
        f"apps/train.py start-up, median of {args.rounds} rounds (s), {sys.executable}; "
        f"load average at the end {load} on {os.cpu_count()} CPUs"
    )
    keys = list(next(iter(seconds.values())))
    print("| tree | " + " | ".join(keys) + " |")
    print("|---|" + "---|" * len(keys))
    for name, per_key in seconds.items():
        cells = [f"{statistics.median(per_key[k]):.2f}" for k in keys]
        print(f"| {name} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main(tyro.cli(Args))
