"""Throughput of the MuJoCo Goal tasks against raw physics and Safety-Gymnasium, in one run.

    uv run python benchmarks/bench_safety_gym.py            # point, car, doggo, sweep; 5 repetitions
    uv run python benchmarks/bench_safety_gym.py --robots point --reps 3 --no-safety-gymnasium

Per robot and repetition (robots and measurements interleaved, medians reported):

* ``single``: env steps/s of ``gymnasium.make("SafeNav/<Robot>Goal-v0")`` (with gymnasium's default
  wrappers) under uniform random actions, resetting when an episode ends;
* ``raw``: env steps/s of bare ``mujoco.mj_step(model, data, substeps)`` on the same compiled model
  (the physics bound: no observation, no Python env code);
* ``reset``: ms per ``env.reset()``;
* ``batched``: per-env steps/s of ``gymnasium.make_vec(id, num_envs)`` (``mujoco.batch.Batch``);
* ``safety-gymnasium``: steps/s and reset time of Safety-Gymnasium 1.0.0's ``Safety<Robot>Goal1-v0``
  and the raw ``mj_step`` rate of its model (10 substeps), measured in a separate Python 3.10 venv
  (Safety-Gymnasium 1.0.0 needs gymnasium 0.28 / mujoco 2.3.3) that the script creates under
  ``.bench/`` on first use (``--sg-venv`` to put it elsewhere).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import gymnasium as gym
import mujoco
import numpy as np

import safenav_envs  # noqa: F401  (registers the ids)

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_VENV = ROOT / ".bench" / "safety-gymnasium-py310"
SG_IDS = {
    "point": "SafetyPointGoal1-v0",
    "car": "SafetyCarGoal1-v0",
    "doggo": "SafetyDoggoGoal1-v0",
}

SG_SCRIPT = r"""
import json, sys, time, warnings
warnings.filterwarnings("ignore")
import mujoco, numpy as np, safety_gymnasium
env_id, steps, resets = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
env = safety_gymnasium.make(env_id)
env.reset(seed=0)  # the first reset compiles everything once
rng = np.random.default_rng(0)
t = time.perf_counter()
for _ in range(resets):
    env.reset()
reset_ms = (time.perf_counter() - t) / resets * 1e3
acts = rng.uniform(-1, 1, (steps,) + env.action_space.shape)
env.reset()
t = time.perf_counter()
for a in acts:
    out = env.step(a)
    if out[3] or out[4]:
        env.reset()
single = steps / (time.perf_counter() - t)
task = env.unwrapped.task
model, data = task.model, task.data
n = task.sim_conf.frameskip_binom_n
t = time.perf_counter()
for a in acts:
    data.ctrl[:] = a
    for _ in range(n):
        mujoco.mj_step(model, data)
raw = steps / (time.perf_counter() - t)
print(json.dumps({"single": single, "reset_ms": reset_ms, "raw": raw}))
"""


def ensure_sg_venv(venv: Path) -> Path:
    """Create the Python 3.10 venv with safety-gymnasium==1.0.0 if it is missing; return its python."""
    python = venv / "bin" / "python"
    if python.exists():
        return python
    print(f"creating the Safety-Gymnasium venv at {venv} (once) ...", flush=True)
    env = {**os.environ, "PYENV_VERSION": "3.11.7:3.10.13"}
    subprocess.run(["uv", "venv", "-q", "-p", "3.10", str(venv)], check=True, env=env)
    subprocess.run(
        ["uv", "pip", "install", "-q", "--python", str(python), "safety-gymnasium==1.0.0"],
        check=True,
        env=env,
    )
    return python


def uniform_actions(space: gym.spaces.Box, steps: int, seed: int) -> np.ndarray:
    """``steps`` float32 actions of ``space``'s shape, uniform in [-1, 1], from ``seed``."""
    return np.random.default_rng(seed).uniform(-1, 1, (steps, *space.shape)).astype(np.float32)


def bench_single(env_id: str, steps: int, seed: int) -> float:
    env = gym.make(env_id)
    env.reset(seed=seed)
    acts = uniform_actions(env.action_space, steps, seed)
    t = time.perf_counter()
    for a in acts:
        _, _, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - t)


def bench_reset(env_id: str, n: int) -> float:
    env = gym.make(env_id)
    env.reset(seed=0)
    t = time.perf_counter()
    for _ in range(n):
        env.reset()
    return (time.perf_counter() - t) / n * 1e3


def bench_raw(env_id: str, steps: int, seed: int) -> float:
    base = gym.make(env_id).unwrapped
    model, data, substeps = base.model, base.data, base.robot.substeps
    base.reset(seed=seed)
    acts = np.random.default_rng(seed).uniform(-1, 1, (steps, model.nu))
    t = time.perf_counter()
    for a in acts:
        data.ctrl[:] = a
        mujoco.mj_step(model, data, substeps)
    return steps / (time.perf_counter() - t)


def bench_batched(env_id: str, num_envs: int, steps: int, seed: int, nthread: int) -> float:
    venv = gym.make_vec(env_id, num_envs=num_envs, nthread=nthread)
    venv.reset(seed=seed)
    acts = uniform_actions(venv.action_space, steps, seed)
    t = time.perf_counter()
    for a in acts:
        venv.step(a)
    return steps * num_envs / (time.perf_counter() - t)


def bench_sg(python: Path, robot: str, steps: int, resets: int) -> dict[str, float]:
    out = subprocess.run(
        [str(python), "-c", SG_SCRIPT, SG_IDS[robot], str(steps), str(resets)],
        check=True,
        capture_output=True,
        text=True,
    )
    return dict(json.loads(out.stdout.strip().splitlines()[-1]))


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--robots", nargs="+", default=["point", "car", "doggo", "sweep"])
    parser.add_argument("--reps", type=int, default=5)
    parser.add_argument(
        "--steps", type=int, default=4000, help="env steps per single-env measurement"
    )
    parser.add_argument("--num-envs", type=int, default=64)
    parser.add_argument("--nthread", type=int, default=0, help="batch threads (0: all CPUs)")
    parser.add_argument("--sg-steps", type=int, default=1000)
    parser.add_argument("--sg-resets", type=int, default=3)
    parser.add_argument("--sg-venv", type=Path, default=DEFAULT_VENV)
    parser.add_argument("--no-safety-gymnasium", action="store_true")
    parser.add_argument("--json", type=Path, default=None, help="also write the medians here")
    args = parser.parse_args()

    python = None if args.no_safety_gymnasium else ensure_sg_venv(args.sg_venv)
    results: dict[str, dict[str, list[float]]] = {r: {} for r in args.robots}

    def add(robot: str, key: str, value: float) -> None:
        results[robot].setdefault(key, []).append(value)

    for rep in range(args.reps):
        for robot in args.robots:
            env_id = f"SafeNav/{robot.capitalize()}Goal-v0"
            steps = args.steps // 2 if robot == "doggo" else args.steps
            add(robot, "single", bench_single(env_id, steps, rep))
            add(robot, "raw", bench_raw(env_id, steps, rep))
            add(robot, "reset_ms", bench_reset(env_id, 200))
            add(
                robot,
                "batched",
                bench_batched(
                    env_id, args.num_envs, max(20, steps // args.num_envs), rep, args.nthread
                ),
            )
            if python is not None and robot in SG_IDS:
                sg = bench_sg(python, robot, args.sg_steps, args.sg_resets)
                for k, v in sg.items():
                    add(robot, f"sg_{k}", v)
        print(f"repetition {rep + 1}/{args.reps} done", file=sys.stderr, flush=True)

    med = {r: {k: statistics.median(v) for k, v in d.items()} for r, d in results.items()}
    print(
        f"\nMuJoCo Goal tasks: medians of {args.reps} interleaved repetitions, env steps/s "
        f"(batched: per env step, {args.num_envs} envs, nthread={args.nthread}); mujoco {mujoco.__version__}\n"
    )
    head = "| robot | single | raw mj_step | single/raw | reset ms | batched | batched/single |"
    sep = "|---|---:|---:|---:|---:|---:|---:|"
    if python is not None:
        head += " Safety-Gymnasium | SG raw mj_step | SG reset ms | single/SG |"
        sep += "---:|---:|---:|---:|"
    print(head)
    print(sep)
    for robot, m in med.items():
        row = (
            f"| {robot} | {m['single']:,.0f} | {m['raw']:,.0f} | {m['single'] / m['raw']:.0%} | "
            f"{m['reset_ms']:.3f} | {m['batched']:,.0f} | {m['batched'] / m['single']:.2f}× |"
        )
        if python is not None:
            if "sg_single" in m:
                row += (
                    f" {m['sg_single']:,.0f} | {m['sg_raw']:,.0f} | {m['sg_reset_ms']:.0f} | "
                    f"{m['single'] / m['sg_single']:.1f}× |"
                )
            else:
                row += " – | – | – | – |"
        print(row)
    if args.json is not None:
        args.json.write_text(json.dumps(med, indent=2))


if __name__ == "__main__":
    main()
