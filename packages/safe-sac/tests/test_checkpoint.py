"""Learner checkpoints: safetensors + JSON, exact round trip, clear errors on bad files."""

from __future__ import annotations

import json
from importlib import resources
from pathlib import Path

import numpy as np
import pytest
import torch
from safe_sac_strategies import random_batch

from safe_sac import SAC, EnvDims, SACConfig, SACLag, SACLagConfig


def trained(cls: type[SAC], cfg: SACConfig, steps: int = 5) -> SAC:
    learner = cls(EnvDims(3, 3, 2), cfg, seed=1)
    for i in range(steps):
        learner.on_env_steps(1000 * (i + 1))
        learner.update(random_batch(16, 3, 3, 2, seed=i))
    return learner


@pytest.mark.parametrize(
    ("cls", "cfg"),
    [
        (SAC, SACConfig(hidden_sizes=(8,), learn_alpha=True)),
        (SACLag, SACLagConfig(hidden_sizes=(8,), lambda_interval_steps=1)),
    ],
)
def test_round_trip_continues_identically(tmp_path: Path, cls: type[SAC], cfg: SACConfig) -> None:
    learner = trained(cls, cfg)
    learner.save(tmp_path / "ckpt")
    assert (tmp_path / "ckpt.safetensors").is_file() and (tmp_path / "ckpt.json").is_file()
    loaded = cls.load(tmp_path / "ckpt")
    obs, goal = np.zeros((4, 3)), np.ones((4, 3))
    np.testing.assert_array_equal(learner.act(obs, goal, True), loaded.act(obs, goal, True))
    batch = random_batch(16, 3, 3, 2, seed=99)
    for total in (10_000, 11_000):
        learner.on_env_steps(total)
        loaded.on_env_steps(total)
        assert learner.update(batch) == loaded.update(batch)  # optimizers, λ, noise stream restored
    np.testing.assert_array_equal(learner.act(obs, goal), loaded.act(obs, goal))


def test_wrong_shapes_fail_clearly(tmp_path: Path) -> None:
    trained(SAC, SACConfig(hidden_sizes=(8,))).save(tmp_path / "ckpt")
    tensors_meta = SAC(EnvDims(3, 3, 2), SACConfig(hidden_sizes=(8,)), seed=0).state_dict()
    other = SAC(EnvDims(3, 3, 2), SACConfig(hidden_sizes=(16,)), seed=0)
    with pytest.raises(ValueError, match="shape"):
        other.load_state_dict(*tensors_meta)
    wrong_env = SAC(EnvDims(4, 4, 2), SACConfig(hidden_sizes=(8,)), seed=0)
    with pytest.raises(ValueError, match="env dims"):
        wrong_env.load_state_dict(*tensors_meta)


def test_wrong_algo_fails(tmp_path: Path) -> None:
    trained(SAC, SACConfig(hidden_sizes=(8,))).save(tmp_path / "ckpt")
    with pytest.raises(ValueError, match="expected 'learner/sac_lag'"):
        SACLag.load(tmp_path / "ckpt")


def test_tampered_tensor_file_fails(tmp_path: Path) -> None:
    trained(SAC, SACConfig(hidden_sizes=(8,))).save(tmp_path / "ckpt")
    path = tmp_path / "ckpt.safetensors"
    data = bytearray(path.read_bytes())
    data[-3] ^= 0xFF
    path.write_bytes(bytes(data))
    with pytest.raises(ValueError, match="SHA-256"):
        SAC.load(tmp_path / "ckpt")


def test_foreign_files_fail(tmp_path: Path) -> None:
    # a pickle disguised as a checkpoint, with a JSON claiming its hash: rejected, never unpickled
    import hashlib

    torch.save({"x": torch.zeros(2)}, tmp_path / "evil.safetensors")
    digest = hashlib.sha256((tmp_path / "evil.safetensors").read_bytes()).hexdigest()
    doc = {
        "format": "safe-sac-checkpoint",
        "version": 1,
        "kind": "learner/sac",
        "sha256": digest,
        "shapes": {},
        "meta": {},
    }
    (tmp_path / "evil.json").write_text(json.dumps(doc))
    with pytest.raises(ValueError, match="not a readable safetensors"):
        SAC.load(tmp_path / "evil")
    (tmp_path / "junk.json").write_text("{not json")
    (tmp_path / "junk.safetensors").write_bytes(b"\x00" * 10)
    with pytest.raises(ValueError, match="not valid JSON"):
        SAC.load(tmp_path / "junk")
    (tmp_path / "other.json").write_text(json.dumps({"hello": 1}))
    (tmp_path / "other.safetensors").write_bytes(b"")
    with pytest.raises(ValueError, match="format tag"):
        SAC.load(tmp_path / "other")
    with pytest.raises(ValueError, match="does not exist"):
        SAC.load(tmp_path / "missing")


def test_no_pickle_in_the_package() -> None:
    for file in resources.files("safe_sac").iterdir():
        if file.name.endswith(".py"):
            source = file.read_text()
            assert "torch.load(" not in source and "import pickle" not in source, file.name
