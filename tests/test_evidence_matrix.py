"""benchmarks/evidence_matrix.py: labels, the target columns of its table, its plots and errors."""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from script_modules import BENCHMARKS, load_script

pytest.importorskip("matplotlib")

em = load_script(BENCHMARKS / "evidence_matrix.py", "safenav_evidence_matrix")


def _write_csv(path: Path, rows: list[dict[str, Any]]) -> None:
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


def make_run(
    parent: Path,
    name: str,
    evals: list[tuple[int, float, float]],
    algo: str = "speis",
    **config: Any,
) -> Path:
    """A run folder like apps/train.py writes: evals are (step, SR, CR)."""
    folder = parent / name
    folder.mkdir(parents=True)
    learner = {"alpha": 0.05, "goal_frame": None, "lambda_rule": "per_epoch", "lambda_lr": 0.1}
    learner.update(config)
    meta = {
        "format": "safenav-app-run",
        "env": "SafeNav/PointGoal-v0",
        "algo": algo,
        "learner": {"algo": algo, "config": learner},
        "trainer_overrides": {"collision_cost": 100.0},
        "command": "apps/train.py --algo speis",
    }
    (folder / "app.json").write_text(json.dumps(meta))
    _write_csv(
        folder / "eval.csv",
        [
            {
                "global_step": step,
                "eval/success_rate": sr,
                "eval/collision_rate": cr,
                "eval/mtsc": 3.0,
                "eval/ttr": 100.0,
            }
            for step, sr, cr in evals
        ],
    )
    _write_csv(
        folder / "progress.csv",
        [
            {"global_step": step, "time_s": 10.0 * k, "train/lambda": 0.5 + 0.1 * k}
            for k, (step, _, _) in enumerate(evals)
        ],
    )
    return folder


EVALS = [(10_000, 0.30, 0.20), (20_000, 0.80, 0.10), (30_000, 0.60, 0.05), (40_000, 0.72, 0.04)]


def test_labels_name_the_options_that_change_the_problem(tmp_path: Path) -> None:
    run = em.load_run(
        make_run(
            tmp_path,
            "E__speis__seed1__x",
            EVALS,
            lambda_max=1.5,
            cost_aggregation="max",
            cost_limit=20.0,
            lambda_init=1.3133,
            subgoal_value="lagrangian",
            entropy_target=-2.0,
            subgoal={"components": 2},
            critic_max_grad_norm=6.0,
        )
    )
    assert run.label == "speis(α0.05)+λepoch0.1+d20+λ0=1.31+λmax1.5+ψL+H-2+M2+gc-/6+Qcmax+cc100"
    assert run.seed == 1
    assert run.lambda_values.tolist() == pytest.approx([0.5, 0.6, 0.7, 0.8])


def test_table_reports_the_best_safe_sr_and_when_the_target_is_first_met(tmp_path: Path) -> None:
    runs = [em.load_run(make_run(tmp_path, "E__speis__seed0__x", EVALS))]
    row = em.table(runs).splitlines()[2].split(" | ")
    # best SR overall is 80% at 20k (CR 10%); with CR ≤ 5% it is 72% at 40k, which also is the
    # first evaluation that meets SR ≥ 70% with CR ≤ 5%
    assert row[9] == "80 (20000)"
    assert row[10] == "72 (40000)"
    assert row[11] == "40000"
    strict = em.table(runs, target_sr=0.75, target_cr=0.05).splitlines()[2].split(" | ")
    assert strict[11] == "not met"


def test_coverage_has_every_algo_for_every_env_and_the_best_safe_run(tmp_path: Path) -> None:
    runs = [
        em.load_run(make_run(tmp_path, "E__speis__seed0__x", EVALS)),
        em.load_run(make_run(tmp_path, "E__speis__seed1__x", [(10_000, 0.9, 0.2)])),
        em.load_run(
            make_run(tmp_path, "E__speis__seed1__y", [(10_000, 0.5, 0.0)], cost_limit=20.0)
        ),
        em.load_run(make_run(tmp_path, "E__sac__seed0__x", [(10_000, 0.1, 0.3)], algo="sac")),
    ]
    rows = {line.split(" | ")[1]: line.split(" | ") for line in em.coverage(runs).splitlines()[2:]}
    assert list(rows) == ["speis", "speis-nosafety", "sac-lag", "sac"]
    speis = rows["speis"]
    assert speis[2:5] == ["3", "0, 1", "40000"]
    # the best SR with CR ≤ 5% over all three SPEIS runs is seed 0's 72% at 40k, which meets both
    assert speis[5] == "72 (speis(α0.05)+λepoch0.1+cc100, 0, 40000)"
    assert speis[6] == "speis(α0.05)+λepoch0.1+cc100 seed 0 |"
    assert rows["speis-nosafety"][2:] == ["0", "–", "–", "–", "– |"]
    assert rows["sac"][5:] == ["–", "no |"]  # no evaluation with CR ≤ 5%


def test_plot_has_a_lambda_panel(tmp_path: Path) -> None:
    runs = [em.load_run(make_run(tmp_path, "E__speis__seed0__x", EVALS))]
    out = tmp_path / "plot.png"
    em.plot_env("SafeNav/PointGoal-v0", runs, out)
    assert out.stat().st_size > 1000


def test_bad_input_is_a_one_line_error(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    bad = tmp_path / "bad__seed0__x"
    bad.mkdir()
    (bad / "app.json").write_text("{not json")
    with pytest.raises(SystemExit, match="not an apps/train.py run record"):
        em.load_run(bad)
    monkeypatch.setattr(sys, "argv", ["evidence_matrix.py", str(tmp_path / "missing")])
    with pytest.raises(SystemExit, match="no such directory"):
        em.main()
    good = make_run(tmp_path, "E__speis__seed0__x", EVALS)
    monkeypatch.setattr(sys, "argv", ["evidence_matrix.py", str(good), "--target-cr", "5"])
    with pytest.raises(SystemExit, match="--target-cr must be a fraction"):
        em.main()


def test_labels_name_demonstrations_and_the_trainer_options(tmp_path: Path) -> None:
    folder = make_run(tmp_path, "E__speis__seed0__x", EVALS, n_step=5)
    meta = json.loads((folder / "app.json").read_text())
    meta["trainer_overrides"].update(updates_per_step=1.0, exploration_noise_beta=1.0)
    meta["demonstrations"] = {"episodes": 500, "transitions": 26_439, "speed": 1.5}
    (folder / "app.json").write_text(json.dumps(meta))
    label = em.load_run(folder).label
    assert label == "speis(α0.05)+λepoch0.1+cc100+n5+utd1+beta1+demo500@1.5"


def test_mean_curves_use_the_steps_every_seed_evaluated(tmp_path: Path) -> None:
    a = make_run(tmp_path, "E__speis__seed0__x", [(10_002, 0.2, 0.1), (20_001, 0.6, 0.0)])
    b = make_run(
        tmp_path,
        "E__speis__seed1__x",
        [(9_999, 0.4, 0.3), (20_003, 1.0, 0.2), (30_000, 0.9, 0.0)],
    )
    alone = make_run(tmp_path, "E__sac-lag__seed0__x", EVALS, algo="sac-lag")
    runs = [em.load_run(f) for f in (a, b, alone)]
    (curve,) = em.mean_curves(runs)  # sac-lag has one seed: no mean curve
    assert curve.seeds == [0, 1]
    assert curve.steps.tolist() == [10_000, 20_000]  # 30k: only seed 1 reached it
    np.testing.assert_allclose(curve.sr, [[30.0, 80.0], [20.0, 60.0], [40.0, 100.0]])
    np.testing.assert_allclose(curve.cr, [[20.0, 10.0], [10.0, 0.0], [30.0, 20.0]])
    out = tmp_path / "mean.png"
    em.plot_env_mean("SafeNav/PointGoal-v0", [curve], out)
    assert out.stat().st_size > 1000
    with pytest.raises(SystemExit, match="use a smaller --every"):
        em.mean_curves(runs, every=100_000)
