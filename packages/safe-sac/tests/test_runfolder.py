"""A run folder is untrusted on resume: latest.json confinement, trainer.json fields, the
checkpoint's SHA-256s, TensorBoard compaction, and Ctrl-C."""

from __future__ import annotations

import json
import signal
from pathlib import Path
from typing import Any

import pytest
from safe_sac_testenvs import CountingEnv, counting_config, counting_vec
from safe_sac_testenvs import tiny_sac as sac

from safe_sac.runfolder import check_trainer_state, latest_checkpoint
from safe_sac.runlog import event_files, read_scalars
from safe_sac.trainer import OffPolicyTrainer, TrainerConfig, TrainingInterrupted


def _config(tmp_path: Path, **kw: Any) -> TrainerConfig:
    """A counting run named ``run`` with a checkpoint every 100 steps and TensorBoard on."""
    checkpoints = {"learning_starts": 60, "checkpoint_interval": 100, "buffer_capacity": 2_000}
    return counting_config(
        tmp_path, **{**checkpoints, "run_name": "run", "tensorboard": True, **kw}
    )


def _train(tmp_path: Path, **kw: Any) -> OffPolicyTrainer:
    trainer = OffPolicyTrainer(
        counting_vec(2), sac, _config(tmp_path, **kw), eval_env=CountingEnv()
    )
    trainer.train()
    return trainer


def _resume(run: Path, total: int | None = None) -> OffPolicyTrainer:
    return OffPolicyTrainer.resume(
        run, counting_vec(2), sac, eval_env=CountingEnv(), total_env_steps=total
    )


def test_latest_json_must_name_a_checkpoint_of_the_run(tmp_path: Path) -> None:
    run = _train(tmp_path).run_dir
    checkpoints = run / "checkpoints"
    assert latest_checkpoint(checkpoints).name == "step_0000000300"
    for pointer, message in (
        ({"checkpoint": "../x/step_0000000300", "env_steps": 300}, "step_<10 digits>"),
        ({"checkpoint": "step_0000000300", "env_steps": 299}, "does not match"),
        ({"checkpoint": "step_0000000299", "env_steps": 299}, "missing"),
        ({"env_steps": 300}, "no field 'checkpoint'"),
        ([], "must be a JSON object"),
    ):
        (checkpoints / "latest.json").write_text(json.dumps(pointer))
        with pytest.raises(ValueError, match=message):
            latest_checkpoint(checkpoints)
        with pytest.raises(ValueError, match="latest.json"):
            _resume(run)


def test_trainer_state_fields_are_checked(tmp_path: Path) -> None:
    run = _train(tmp_path).run_dir
    state = json.loads((latest_checkpoint(run / "checkpoints") / "trainer.json").read_text())
    assert check_trainer_state(state, "t")["env_steps"] == 300
    for key, value in (("env_steps", -1), ("updates", 1.5), ("elapsed", "x"), ("window", [])):
        with pytest.raises(ValueError, match=f"t field '{key}'"):
            check_trainer_state({**state, key: value}, "t")


def test_the_checkpoint_hash_covers_buffer_and_trainer_state(tmp_path: Path) -> None:
    run = _train(tmp_path).run_dir
    folder = latest_checkpoint(run / "checkpoints")
    state = json.loads((folder / "trainer.json").read_text())
    (folder / "trainer.json").write_text(json.dumps({**state, "episodes": 1}))
    with pytest.raises(ValueError, match="trainer.json' does not match the SHA-256"):
        _resume(run)


def test_resumes_keep_every_tensorboard_point_once(tmp_path: Path) -> None:
    trainer = _train(tmp_path)
    run = trainer.run_dir
    for total in (400, 500):
        _resume(run, total).train()
    points = [(t, s) for t, s, _, _ in read_scalars(event_files(run / "tensorboard"))]
    assert len(points) == len(set(points))  # one point per tag and step
    evals = sorted(s for t, s in points if t == "eval/success_rate")
    assert evals == sorted({s for t, s in points if t.startswith("eval/")}) and evals[-1] >= 500


def test_first_ctrl_c_checkpoints_where_it_stopped(tmp_path: Path) -> None:
    def interrupt(trainer: OffPolicyTrainer) -> None:
        if trainer.env_steps == 150:
            signal.raise_signal(signal.SIGINT)

    trainer = OffPolicyTrainer(counting_vec(2), sac, _config(tmp_path), eval_env=CountingEnv())
    before = signal.getsignal(signal.SIGINT)  # SIG_IGN under a shell's background job
    with pytest.raises(TrainingInterrupted) as stop:
        trainer.train(callback=interrupt)
    assert (stop.value.env_steps, stop.value.total_env_steps) == (150, 300)
    assert stop.value.checkpoint == latest_checkpoint(trainer.run_dir / "checkpoints")
    assert stop.value.checkpoint.name == "step_0000000150"
    assert signal.getsignal(signal.SIGINT) is before  # the handler is put back
    resumed = _resume(trainer.run_dir)
    assert resumed.env_steps == 150
    resumed.train()
    assert resumed.env_steps == 300
