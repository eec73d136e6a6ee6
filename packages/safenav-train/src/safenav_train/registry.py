"""Algorithm names of the CLI and the learners behind them, and the registered env ids.

Each CLI name (``speis``, ``speis-nosafety``, ``sac``, ``sac-lag``, ``sac-ncmp``, ``cpo``) is one
:class:`Algo`: the learner class and its frozen config class (whose field docstrings are the CLI
help).
SPEIS-noSAFETY (= RIS) is the SPEIS learner with ``safety=False``. CPO is on-policy: it trains
with safe-sac's ``OnPolicyTrainer`` instead of the off-policy trainer.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from safenav_core import safe_json

from safe_sac import SAC, SACNCMP, SACConfig, SACLag, SACLagConfig, SACNCMPConfig
from safe_sac.checkpoint import LOAD_ERRORS, load_checkpoint
from safe_sac.cpo import CPO
from safe_sac.cpo_config import CPOConfig
from safenav_envs.registration import deprecated_ids, registered_ids
from speis import SPEIS, SPEISConfig

AnyLearner = SAC | SPEIS | SACNCMP | CPO
"""A learner the apps train and evaluate (SAC and SAC-Lag, SPEIS and SPEIS-noSAFETY, SAC-NCMP,
or CPO)."""
AnyConfig = SACConfig | CPOConfig
"""A learner config of the apps."""


@dataclass(frozen=True)
class Algo:
    """One CLI algorithm: its name, learner class and config class."""

    name: str
    learner: type[AnyLearner]
    config_class: type[SACConfig] | type[CPOConfig]
    uses_presets: bool
    """Whether ``--preset`` picks its defaults (the SPEIS family)."""
    on_policy: bool = False
    """Trained by ``safe_sac.onpolicy_trainer.OnPolicyTrainer`` (CPO) instead of the
    off-policy trainer."""


ALGOS: dict[str, Algo] = {
    a.name: a
    for a in (
        Algo("speis", SPEIS, SPEISConfig, uses_presets=True),
        Algo("speis-nosafety", SPEIS, SPEISConfig, uses_presets=True),
        Algo("sac", SAC, SACConfig, uses_presets=False),
        Algo("sac-lag", SACLag, SACLagConfig, uses_presets=False),
        Algo("sac-ncmp", SACNCMP, SACNCMPConfig, uses_presets=False),
        Algo("cpo", CPO, CPOConfig, uses_presets=False, on_policy=True),
    )
}
"""Every CLI algorithm by name."""
LEARNERS: dict[str, type[AnyLearner]] = {
    "speis": SPEIS,
    "sac": SAC,
    "sac_lag": SACLag,
    "sac_ncmp": SACNCMP,
    "cpo": CPO,
}
"""Learner class by its ``algo`` tag (the checkpoint kind is ``learner/<algo>``)."""


def check_algo(name: str) -> Algo:
    """The algorithm called ``name``; ``ValueError`` listing the valid names otherwise."""
    if name not in ALGOS:
        raise ValueError(f"unknown algo {name!r}; valid: {', '.join(ALGOS)}")
    return ALGOS[name]


def algo_of(config: AnyConfig) -> str:
    """The CLI algorithm name a learner config belongs to."""
    if isinstance(config, CPOConfig):
        return "cpo"
    if isinstance(config, SPEISConfig):
        return "speis" if config.safety else "speis-nosafety"
    if isinstance(config, SACNCMPConfig):
        return "sac-ncmp"
    return "sac-lag" if isinstance(config, SACLagConfig) else "sac"


def valid_env_ids() -> list[str]:
    """Every registered SafeNav env id, then the previous release's ids (they still work, with a
    ``DeprecationWarning`` naming the id and variant that replace them)."""
    return [*registered_ids(), *deprecated_ids()]


def check_env(env_id: str, flag: str = "--env") -> str:
    """``env_id`` if it is a registered SafeNav id; ``ValueError`` listing them otherwise."""
    if env_id not in valid_env_ids():
        raise ValueError(
            f"unknown env {env_id!r} ({flag}); valid: {', '.join(registered_ids())} (research "
            "set-ups are --variant options of these; the previous release's ids still work)"
        )
    return env_id


def learner_from_json(tag: Any, config: Any, where: str) -> tuple[type[AnyLearner], AnyConfig]:
    """(learner class, config) from a learner tag and its config's JSON (``where``: the file)."""
    if not isinstance(tag, str) or tag not in LEARNERS:
        raise ValueError(f"{where}: learner {safe_json.short(tag)}; known: {sorted(LEARNERS)}")
    cls = LEARNERS[tag]
    try:
        return cls, cls.config_class.from_json(safe_json.obj(config, f"{where} learner config"))
    except LOAD_ERRORS as err:
        raise ValueError(
            f"{where}: the learner config is malformed ({type(err).__name__}: {err})"
        ) from err
    except ValueError as err:
        raise ValueError(f"{where}: the learner config: {err}") from err


def load_learner(stem: Path) -> AnyLearner:
    """Load a learner of whichever class its checkpoint names (``ValueError`` if foreign)."""
    json_path = stem.with_name(stem.name + ".json")
    try:
        doc = safe_json.load(json_path)
    except ValueError as err:
        raise ValueError(f"{str(json_path)!r} is not a learner checkpoint: {err}") from err
    kind = doc.get("kind", "") if isinstance(doc, dict) else ""
    tag = str(kind).removeprefix("learner/")
    if not str(kind).startswith("learner/") or tag not in LEARNERS:
        raise ValueError(
            f"{str(json_path)!r} is not a learner checkpoint of {sorted(LEARNERS)} (kind {kind!r})"
        )
    load_checkpoint(stem, kind=str(kind))  # checks format, digest and shapes with clear errors
    return LEARNERS[tag].load(stem)
