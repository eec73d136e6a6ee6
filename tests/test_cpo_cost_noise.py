"""benchmarks/cpo_cost_noise.py: the frozen policy's epoch costs of a real (tiny) CPO run, the
row's figures on hand-made costs, and the refusals."""

from __future__ import annotations

import hashlib
import math
from pathlib import Path

import pytest
from script_modules import BENCHMARKS, load_app, load_script

import safenav_train

noise = load_script(BENCHMARKS / "cpo_cost_noise.py", "safenav_cpo_cost_noise")
train_app = load_app("train")


def _digest(folder: Path) -> dict[str, str]:
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def test_frozen_costs_of_a_tiny_run_leave_its_folder_as_it_was(tmp_path: Path) -> None:
    tiny = [
        "--env", "SafeNav/SweepGoal-v0", "--total-env-steps", "400", "--epoch-env-steps", "200",
        "--num-envs", "2", "--learner.hidden-sizes", "8", "--learner.critic-epochs", "1",
        "--eval-interval", "0", "--eval-max-tasks", "1", "--checkpoint-interval", "200",
        "--no-tensorboard", "--no-progress-bar", "--runs-dir", str(tmp_path),
    ]  # fmt: skip
    run = safenav_train.train(train_app.parse(["cpo", *tiny]), print_fn=lambda _: None).run_dir
    before = _digest(run)
    limit, costs, episodes = noise.frozen_costs(run, epochs=3, epoch_steps=400)
    assert limit == 25.0  # CPO's default d
    assert len(episodes) == 3 and all(n >= 1 for n in episodes)
    assert 2 <= len(costs) <= 3 and all(math.isfinite(c) and c >= 0.0 for c in costs)
    assert _digest(run) == before  # it collected in a copy
    # the same seeds and the same frozen policy: the same costs again
    assert noise.frozen_costs(run, epochs=3, epoch_steps=400)[1] == costs


def test_the_row_of_hand_made_costs() -> None:
    # d = 25, mean 27.5 (c > 0 on average); two epochs below d have the other sign
    line = noise.row(Path("r"), 25.0, [20.0, 35.0, 24.0, 31.0], [16, 16, 16, 16])
    cells = [c.strip() for c in line.strip("|").split("|")]
    sd = math.sqrt(((7.5**2) + (7.5**2) + (3.5**2) + (3.5**2)) / 3)
    assert cells[:5] == ["r", "25", "16.0", "27.5", f"{sd:.1f}"]
    assert cells[5:8] == ["20.0", "35.0", f"{sd / 25:.2f}"]
    assert cells[8] == f"{sd * 4:.0f}"  # one episode's SD: SD · √16
    assert cells[9] == "2 / 4"


def test_a_folder_that_is_not_a_run_is_refused(tmp_path: Path) -> None:
    (tmp_path / "empty").mkdir()
    with pytest.raises(SystemExit, match="cannot rebuild the run"):
        noise.frozen_costs(tmp_path / "empty", epochs=2, epoch_steps=None)
    with pytest.raises(SystemExit, match="no such directory"):
        noise.frozen_costs(tmp_path / "missing", epochs=2, epoch_steps=None)
