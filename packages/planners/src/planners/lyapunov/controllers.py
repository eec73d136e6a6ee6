"""Load a trained Lyapunov-RRT controller (Lyapunov-SAC or Lyapunov-TD3) from its checkpoint
stem, whichever learner wrote it. Needs the ``planners[lyapunov]`` extra."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

__all__ = ["CONTROLLER_KINDS", "controller_kind", "load_lyapunov_controller"]

CONTROLLER_KINDS = ("learner/lyapunov_sac", "learner/lyapunov_td3")
"""The checkpoint kinds a controller file may have."""


def controller_kind(stem: str | Path) -> str:
    """The ``kind`` of the controller checkpoint at ``stem``, one of :data:`CONTROLLER_KINDS`,
    read from its JSON alone (no torch: a caller can check a file before any work).
    ``ValueError`` naming the file for a missing or unreadable JSON or another kind."""
    json_path = Path(str(stem) + ".json")
    try:
        kind = json.loads(json_path.read_text()).get("kind")
    except (OSError, json.JSONDecodeError, AttributeError) as err:
        raise ValueError(
            f"{str(json_path)!r} is not a readable controller checkpoint: {err}"
        ) from err
    if kind not in CONTROLLER_KINDS:
        raise ValueError(
            f"{str(json_path)!r}: field 'kind' is {kind!r}, not a Lyapunov-RRT controller "
            f"({', '.join(CONTROLLER_KINDS)})"
        )
    return str(kind)


def load_lyapunov_controller(stem: str | Path) -> Any:
    """The learner saved at ``stem`` (``<stem>.json`` + ``<stem>.safetensors``): its JSON's
    ``kind`` (:func:`controller_kind`) picks the class, whose ``load`` checks every field."""
    kind = controller_kind(stem)
    if kind == "learner/lyapunov_sac":
        from planners.lyapunov.sac_learner import LyapunovSAC

        return LyapunovSAC.load(stem)
    from planners.lyapunov.learner import LyapunovTD3

    return LyapunovTD3.load(stem)
