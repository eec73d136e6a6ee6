"""Per-action CPU inference latency of SPEIS (one observation, deterministic action).

SPEIS acts with one actor forward pass (no subgoals at test time). This script times
``SPEIS.act`` (numpy in → numpy out, what an env loop calls) and the bare actor forward under
``torch.inference_mode`` for the obs sizes of PointGoal (24) and POLAMP (44), at the authors'
256×256 and at 128×128. SAC-Lag's ``act`` (the same actor class) is timed in the same loop as the
peer. Repetitions are interleaved; medians of per-call times are printed.

    uv run python benchmarks/bench_speis_inference.py [--calls 2000] [--rounds 7]
"""

from __future__ import annotations

import argparse
import functools
import statistics
import time

import numpy as np
import torch

from safe_sac import SACLag, SACLagConfig
from safe_sac.learner import EnvDims
from speis import SPEIS, SPEISConfig
from subgoals import SubgoalConfig


def _time(fn, calls: int) -> float:  # type: ignore[no-untyped-def]
    t0 = time.perf_counter()
    for _ in range(calls):
        fn()
    return (time.perf_counter() - t0) / calls


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=2000)
    parser.add_argument("--rounds", type=int, default=7)
    args = parser.parse_args()
    torch.set_num_threads(1)
    print(
        f"torch {torch.__version__}, 1 thread, {args.calls} calls x {args.rounds} rounds (median)"
    )
    print(
        f"{'obs':>4} {'hidden':>9} | {'SPEIS.act':>10} {'actor fwd':>10} {'SACLag.act':>11}  (ms/action)"
    )
    for obs_dim in (24, 44):
        for hidden in ((256, 256), (128, 128)):
            dims = EnvDims(obs_dim, obs_dim, 2)
            speis = SPEIS(
                dims,
                SPEISConfig(hidden_sizes=hidden, subgoal=SubgoalConfig(hidden_sizes=hidden)),
            )
            lag = SACLag(dims, SACLagConfig(hidden_sizes=hidden))
            rng = np.random.default_rng(0)
            obs = rng.normal(size=(1, obs_dim)).astype(np.float32)
            goal = rng.normal(size=(1, obs_dim)).astype(np.float32)
            x = torch.as_tensor(np.concatenate((obs, goal), axis=1))

            speis_act = functools.partial(speis.act, obs, goal, deterministic=True)
            lag_act = functools.partial(lag.act, obs, goal, deterministic=True)

            def forward(actor: torch.nn.Module = speis.nets.actor, x: torch.Tensor = x) -> None:
                with torch.inference_mode():
                    actor(x, deterministic=True)

            times: dict[str, list[float]] = {"speis": [], "fwd": [], "lag": []}
            for fn in (speis_act, forward, lag_act):
                _time(fn, 200)  # warm-up
            for _ in range(args.rounds):  # interleaved
                times["speis"].append(_time(speis_act, args.calls))
                times["fwd"].append(_time(forward, args.calls))
                times["lag"].append(_time(lag_act, args.calls))
            med = {k: statistics.median(v) * 1e3 for k, v in times.items()}
            print(
                f"{obs_dim:>4} {'x'.join(map(str, hidden)):>9} | {med['speis']:>10.4f} "
                f"{med['fwd']:>10.4f} {med['lag']:>11.4f}"
            )


if __name__ == "__main__":
    main()
