"""Algorithm names of the CLI and the learners behind them, and the registered env ids.

Each CLI name (``speis``, ``speis-nosafety``, ``sac``, ``sac-lag``, ``sac-ncmp``, ``cpo``) is one
:class:`Algo`: the learner class and its frozen config class (whose field docstrings are the CLI
help).
SPEIS-noSAFETY (= RIS) is the SPEIS learner with ``safety=False``. CPO is on-policy: it trains
with safe-sac's ``OnPolicyTrainer`` instead of the off-policy trainer.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeAlias

from safenav_core import safe_json
from safenav_core.config_json import LOAD_ERRORS

from safe_sac.cpo_config import CPOConfig
from safe_sac.sac_config import SACConfig, SACLagConfig
from safe_sac.sac_ncmp_config import SACNCMPConfig
from safenav_envs.registration import deprecated_ids, registered_ids
from speis.config import SPEISConfig

if TYPE_CHECKING:
    from safe_sac.cpo import CPO
    from safe_sac.sac import SAC
    from safe_sac.sac_ncmp import SACNCMP
    from speis.learner import SPEIS

AnyLearner: TypeAlias = "SAC | SPEIS | SACNCMP | CPO"
"""A learner the apps train and evaluate (SAC and SAC-Lag, SPEIS and SPEIS-noSAFETY, SAC-NCMP,
or CPO)."""
AnyConfig = SACConfig | CPOConfig
"""A learner config of the apps."""

LEARNER_CLASSES: dict[str, str] = {
    "speis": "speis.learner:SPEIS",
    "sac": "safe_sac.sac:SAC",
    "sac_lag": "safe_sac.sac_lag:SACLag",
    "sac_ncmp": "safe_sac.sac_ncmp:SACNCMP",
    "cpo": "safe_sac.cpo:CPO",
}
"""Where the learner class of each ``algo`` tag lives (the checkpoint kind is
``learner/<algo>``). The classes, and torch with them, are imported only when a run needs one,
so that the CLI parses its arguments and answers ``--help`` without torch."""


def learner_class(tag: str) -> type[AnyLearner]:
    """The learner class of the ``algo`` tag ``tag`` (``ValueError`` listing the known tags)."""
    if tag not in LEARNER_CLASSES:
        raise ValueError(f"unknown learner {tag!r}; known: {sorted(LEARNER_CLASSES)}")
    module, name = LEARNER_CLASSES[tag].split(":")
    cls: type[AnyLearner] = getattr(importlib.import_module(module), name)
    return cls


@dataclass(frozen=True)
class Algo:
    """One CLI algorithm: its name, learner (by ``algo`` tag) and config class."""

    name: str
    tag: str
    """The learner's ``algo`` tag, a key of :data:`LEARNER_CLASSES`."""
    config_class: type[SACConfig] | type[CPOConfig]
    uses_presets: bool
    """Whether ``--preset`` picks its defaults (the SPEIS family)."""
    on_policy: bool = False
    """Trained by ``safe_sac.onpolicy_trainer.OnPolicyTrainer`` (CPO) instead of the
    off-policy trainer."""

    @property
    def learner(self) -> type[AnyLearner]:
        """The learner class (imported on first use, with torch)."""
        return learner_class(self.tag)

    @property
    def learner_name(self) -> str:
        """The learner class's name, without importing it."""
        return LEARNER_CLASSES[self.tag].split(":")[1]


ALGOS: dict[str, Algo] = {
    a.name: a
    for a in (
        Algo("speis", "speis", SPEISConfig, uses_presets=True),
        Algo("speis-nosafety", "speis", SPEISConfig, uses_presets=True),
        Algo("sac", "sac", SACConfig, uses_presets=False),
        Algo("sac-lag", "sac_lag", SACLagConfig, uses_presets=False),
        Algo("sac-ncmp", "sac_ncmp", SACNCMPConfig, uses_presets=False),
        Algo("cpo", "cpo", CPOConfig, uses_presets=False, on_policy=True),
    )
}
"""Every CLI algorithm by name."""

SEED_BATCHED = ("sac", "sac-lag", "sac-ncmp", "speis", "speis-nosafety")
"""The CLI algorithms whose seeds train together in one process (``apps/train.py --seeds``,
``apps/benchmark.py --seeds-per-trial``): their learners have a ``seed_batch`` hook."""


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
    if not isinstance(tag, str) or tag not in LEARNER_CLASSES:
        raise ValueError(
            f"{where}: learner {safe_json.short(tag)}; known: {sorted(LEARNER_CLASSES)}"
        )
    cls = learner_class(tag)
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
    if not str(kind).startswith("learner/") or tag not in LEARNER_CLASSES:
        raise ValueError(
            f"{str(json_path)!r} is not a learner checkpoint of {sorted(LEARNER_CLASSES)} "
            f"(kind {kind!r})"
        )
    from safe_sac.checkpoint import load_checkpoint  # torch, only when a checkpoint is read

    load_checkpoint(stem, kind=str(kind))  # checks format, digest and shapes with clear errors
    return learner_class(tag).load(stem)
