"""OmniSafe's CPO (the peer, installed in its own Python 3.10 venv) on Safety-Gymnasium's
SafetyPointGoal1-v0: the wall time of epochs of the same size as safe-sac's CPO epochs, one torch
thread, one env (OmniSafe's default vector_env_nums). Run it with the peer's interpreter:

    uv venv -p "$(pyenv root)/versions/3.10.13/bin/python" /work/peer-omnisafe
    uv pip install --python /work/peer-omnisafe omnisafe "numpy<2"
    OMP_NUM_THREADS=1 /work/peer-omnisafe/bin/python benchmarks/peer_omnisafe_cpo.py \
        [--epochs 2] [--epoch-steps 20000] [--envs 1] [--log-dir DIR]

(numpy<2: the pandas that omnisafe 0.5.0 pins is built against numpy 1). Prints OmniSafe's own
per-epoch timings (Time/Rollout, Time/Update, Time/Epoch from its progress.csv) and the cost and
return it logged; compare with ``benchmarks/bench_cpo.py`` run in the same session. OmniSafe
writes its progress.csv under ``--log-dir`` after every epoch, so a run stopped early keeps the
epochs it finished; ``benchmarks/peer_cpo_curves.py`` draws them beside a safe-sac CPO run.
"""

from __future__ import annotations

import argparse
import csv
import tempfile
import time
from pathlib import Path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--epochs", type=int, default=2)
    parser.add_argument("--epoch-steps", type=int, default=20_000)
    parser.add_argument("--envs", type=int, default=1)
    parser.add_argument("--env", default="SafetyPointGoal1-v0")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--log-dir", default=None, help="OmniSafe's log folder (default: a temp)")
    args = parser.parse_args()
    import omnisafe  # the peer's venv only

    log_dir = args.log_dir or tempfile.mkdtemp(prefix="omnisafe_cpo_")
    print(f"omnisafe logs to {log_dir}", flush=True)
    cfgs = {
        "seed": args.seed,
        "train_cfgs": {
            "total_steps": args.epochs * args.epoch_steps,
            "vector_env_nums": args.envs,
            "torch_threads": 1,
            "device": "cpu",
        },
        "algo_cfgs": {"steps_per_epoch": args.epoch_steps},
        "logger_cfgs": {"use_wandb": False, "use_tensorboard": False, "log_dir": log_dir},
    }
    t0 = time.perf_counter()
    agent = omnisafe.Agent("CPO", args.env, custom_cfgs=cfgs)
    agent.learn()
    wall = time.perf_counter() - t0
    progress = sorted(Path(log_dir).rglob("progress.csv"))[-1]
    with progress.open() as f:
        rows = list(csv.DictReader(f))
    for i, row in enumerate(rows):
        print(
            f"omnisafe epoch {i}: rollout {float(row['Time/Rollout']):.2f} s, update "
            f"{float(row['Time/Update']):.2f} s, epoch {float(row['Time/Epoch']):.2f} s; "
            f"EpCost {float(row['Metrics/EpCost']):.1f}, EpRet {float(row['Metrics/EpRet']):.2f}"
        )
    print(f"omnisafe total wall {wall:.1f} s for {args.epochs} epochs of {args.epoch_steps} steps")


if __name__ == "__main__":
    main()
