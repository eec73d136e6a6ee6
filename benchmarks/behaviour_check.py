"""Fingerprint a finished run folder: the bytes of its ``eval.csv`` and its final parameters.

    uv run python benchmarks/behaviour_check.py RUN_DIR [RUN_DIR ...]

Prints one line per run folder: ``eval.csv`` SHA-256, the SHA-256 of the final checkpoint's
tensors (name and bytes, names sorted) and the SHA-256 of the sorted per-tensor digests (the
same value when only tensor names changed). A refactor that must not change behaviour reruns the
same training and compares these lines; ``docs/results/refactor/run.sh`` does that.
"""

from __future__ import annotations

import argparse
import hashlib
import json
from pathlib import Path

from safetensors.numpy import load_file


def fingerprint(run_dir: Path) -> dict[str, str]:
    eval_csv = run_dir / "eval.csv"
    latest = json.loads((run_dir / "checkpoints" / "latest.json").read_text())["checkpoint"]
    tensors = load_file(str(run_dir / "checkpoints" / latest / "learner.safetensors"))
    named = hashlib.sha256()
    digests = []
    for name in sorted(tensors):
        data = tensors[name].tobytes()
        named.update(name.encode() + b"\0" + str(tensors[name].dtype).encode() + data)
        digests.append(hashlib.sha256(data).hexdigest())
    return {
        "eval_csv": hashlib.sha256(eval_csv.read_bytes()).hexdigest()[:16],
        "params": named.hexdigest()[:16],
        "params_unnamed": hashlib.sha256("".join(sorted(digests)).encode()).hexdigest()[:16],
        "tensors": str(len(tensors)),
        "checkpoint": latest,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dirs", nargs="+", type=Path)
    for run_dir in parser.parse_args().run_dirs:
        fp = fingerprint(run_dir)
        print(" ".join(f"{k}={v}" for k, v in fp.items()))


if __name__ == "__main__":
    main()
