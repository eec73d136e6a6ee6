"""Row blocking of graph-free MLP forwards (``safe_sac.nets.ROW_BLOCK``): speed and equality.

SPEIS' prior evaluates the target actor on K·B subgoal-conditioned rows (the embedded default:
K 20, batch 256, so 5120 rows of 20 inputs through 64×64). ``MLP`` splits such graph-free inputs
into blocks of ``ROW_BLOCK`` rows so that each block's activations stay in the CPU cache. This
script times, with repetitions interleaved (medians, and the ratio in each round):

1. the bare MLP forward on 5120 rows, whole against blocked, and checks the outputs are equal;
2. one whole SPEIS update of the embedded default's sizes (preset ``safety-gym/authors-code``,
   64×64, batch 256, a synthetic batch of obs dim 10), blocking off against on.

    uv run python benchmarks/bench_mlp_blocks.py [--rounds 7] [--updates 50]
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable

import torch

from safe_sac import nets
from safe_sac.learner import EnvDims, TrainBatch
from speis import SPEIS, get_preset

OBS_DIM, ACTION_DIM, HIDDEN, BATCH = 10, 2, (64, 64), 256


def _per_call_ms(fn: Callable[[], object], calls: int) -> float:
    t0 = time.perf_counter()
    for _ in range(calls):
        fn()
    return (time.perf_counter() - t0) / calls * 1e3


def _batch(generator: torch.Generator) -> TrainBatch:
    def normal(*shape: int) -> torch.Tensor:
        return torch.randn(*shape, generator=generator)

    return TrainBatch(
        obs=normal(BATCH, OBS_DIM),
        action=torch.rand(BATCH, ACTION_DIM, generator=generator) * 2 - 1,
        reward=-torch.ones(BATCH),
        cost=(torch.rand(BATCH, generator=generator) < 0.1).float(),
        next_obs=normal(BATCH, OBS_DIM),
        goal=normal(BATCH, OBS_DIM),
        terminated=torch.zeros(BATCH),
        truncated=torch.zeros(BATCH),
        state_samples=normal(BATCH, OBS_DIM),
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=7)
    parser.add_argument("--calls", type=int, default=100, help="MLP forwards per round")
    parser.add_argument("--updates", type=int, default=50, help="SPEIS updates per round")
    parser.add_argument(
        "--blocks",
        type=int,
        nargs="+",
        default=[nets.ROW_BLOCK],
        help="block sizes (rows) to time the SPEIS update with, next to blocking off",
    )
    args = parser.parse_args()
    torch.set_num_threads(1)
    generator = torch.Generator().manual_seed(0)
    preset = get_preset("safety-gym/authors-code").config
    k = preset.prior_samples
    rows = k * BATCH
    print(f"torch {torch.__version__}, 1 thread, ROW_BLOCK {nets.ROW_BLOCK}, {args.rounds} rounds")

    mlp = nets.MLP(2 * OBS_DIM, HIDDEN, 2 * ACTION_DIM, generator=generator)
    nets.freeze(mlp)
    x = torch.randn(rows, 2 * OBS_DIM, generator=generator)
    blocked = mlp(x)
    mlp.row_block = rows * 10
    whole = mlp(x)
    print(
        f"1. MLP {2 * OBS_DIM}->{HIDDEN}->{2 * ACTION_DIM} on {rows} rows: outputs bit-identical: "
        f"{torch.equal(whole, blocked)}, max |diff| {float((whole - blocked).abs().max()):.3g}"
    )
    cfg = preset.__class__(**{**preset.__dict__, "hidden_sizes": HIDDEN, "batch_size": BATCH})
    learner = SPEIS(EnvDims(OBS_DIM, OBS_DIM, ACTION_DIM), cfg, seed=0)
    batches = [_batch(generator) for _ in range(8)]
    counter = iter(range(10**9))

    def update() -> None:
        learner.update(batches[next(counter) % len(batches)])

    sizes = {"off": 10**9, **{str(b): int(b) for b in args.blocks}}
    results: dict[str, list[float]] = {"mlp whole": [], "mlp blocked": []}
    results.update({f"up {name}": [] for name in sizes})
    for _ in range(3):
        update()
    for _ in range(args.rounds):
        for name, block in (("whole", rows * 10), ("blocked", nets.ROW_BLOCK)):
            mlp.row_block = block
            results[f"mlp {name}"].append(_per_call_ms(lambda: mlp(x), args.calls))
        for name, block in sizes.items():
            nets.MLP.row_block = block
            results[f"up {name}"].append(_per_call_ms(update, args.updates))
    nets.MLP.row_block = nets.ROW_BLOCK

    def report(label: str, slow: str, fast: str) -> None:
        a, b = results[slow], results[fast]
        ratios = [s / f for s, f in zip(a, b, strict=True)]
        print(
            f"{label}: {statistics.median(a):.2f} ms -> {statistics.median(b):.2f} ms "
            f"(median ratio {statistics.median(ratios):.2f}x, per round "
            f"{', '.join(f'{r:.2f}' for r in ratios)})"
        )

    report(f"   MLP forward, {rows} rows, whole -> blocked", "mlp whole", "mlp blocked")
    for name in sizes:
        if name != "off":
            report(
                f"2. SPEIS update (K {k}, batch {BATCH}), blocking off -> {name} rows",
                "up off",
                f"up {name}",
            )


if __name__ == "__main__":
    main()
