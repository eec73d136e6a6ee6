"""benchmarks/cpo_cost_summary.py on hand-made run folders: the figures, and the refusals."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from script_modules import BENCHMARKS, load_script

costs = load_script(BENCHMARKS / "cpo_cost_summary.py", "safenav_cpo_cost_summary")


def _run(folder: Path, rows: list[tuple[str, str]], limit: float = 25.0) -> Path:
    folder.mkdir()
    (folder / "config.json").write_text(json.dumps({"learner": {"cost_limit": limit}}))
    lines = ["global_step,train/epoch_episode_cost,train/cpo_case"]
    lines += [f"{k * 100},{c},{case}" for k, (c, case) in enumerate(rows)]
    (folder / "progress.csv").write_text("\n".join(lines) + "\n")
    return folder


def test_the_summary_of_a_hand_made_run(tmp_path: Path) -> None:
    # 12 epochs: one without a finished episode (no cost), the last ten at 30 against d = 25
    rows = [("10", "3.0"), ("", "4.0"), *[("30", "0.0")] * 10, ("20", "3.0")]
    s = costs.summary(_run(tmp_path / "r", rows))
    assert s["epochs"] == 12 and s["limit"] == 25.0
    assert s["mean"] == pytest.approx((10 + 300 + 20) / 12)
    assert s["last10"] == pytest.approx((9 * 30 + 20) / 10) and s["held"] is False
    assert s["cases"] == {"0": 10, "3": 2, "4": 1}
    assert s["first"] == 10.0
    # the epoch after the first case-3 epoch (no cost) is skipped: its pair is (10 → 30)
    # case 0 epochs: nine are followed by 30 (0), the last by 20 (−10); the case-3 pair: +20
    assert s["after"] == {"0": pytest.approx(-1.0), "3": pytest.approx(20.0)}
    # no return or std columns in this progress.csv: NaN, not an error
    assert math.isnan(s["return10"]) and all(math.isnan(x) for x in s["std"])
    assert all(math.isnan(x) for x in s["collisions"])


def test_the_return_and_the_policy_std(tmp_path: Path) -> None:
    folder = _run(tmp_path / "r", [("10", "3.0")] * 12)
    lines = (folder / "progress.csv").read_text().splitlines()
    lines = [lines[0] + ",charts/episode_return,train/policy_std,charts/collision_rate"] + [
        f"{line},{k},{0.6 - k / 100},{0.9 - k / 20}" for k, line in enumerate(lines[1:])
    ]
    (folder / "progress.csv").write_text("\n".join(lines) + "\n")
    s = costs.summary(folder)
    assert s["return10"] == pytest.approx(sum(range(2, 12)) / 10)
    assert s["std"] == (pytest.approx(0.6), pytest.approx(0.49))
    # rows k = 0..11 hold 0.9 − k/20: the first, and the mean of the last ten (k = 2..11)
    assert s["collisions"] == (pytest.approx(0.9), pytest.approx(0.9 - 6.5 / 20))


def test_the_plot_draws_every_run(tmp_path: Path) -> None:
    runs = [_run(tmp_path / f"r{i}", [("10", "3.0"), ("40", "0.0"), ("20", "3.0")]) for i in (0, 1)]
    out = costs.plot(runs, tmp_path / "cost.png")
    assert out.stat().st_size > 5_000


def test_a_folder_that_is_not_a_cpo_run_is_refused(tmp_path: Path) -> None:
    with pytest.raises(SystemExit, match="not a CPO run folder"):
        costs.summary(tmp_path)
    folder = _run(tmp_path / "empty", [("", "4.0")])
    with pytest.raises(SystemExit, match="no epoch finished an episode"):
        costs.summary(folder)
    corrupt = _run(tmp_path / "corrupt", [("12", "3.0"), ("abc", "0.0")])
    with pytest.raises(SystemExit, match="column 'train/epoch_episode_cost' holds 'abc'"):
        costs.summary(corrupt)
