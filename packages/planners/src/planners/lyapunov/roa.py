"""The region-of-attraction (ROA) table of a Lyapunov function: for each of ~10 levels c of V,
how far from its subgoal a robot can stray while V(s) ≤ c (Lyapunov-RRT, Xiong et al. 2022).

The table is built offline, once per robot, from two batched functions and no env:

* ``value(states) -> (N,)``: the learned V(s) of states *relative to the subgoal* (the first
  ``position_dims`` entries are the subgoal's position minus the robot's);
* ``converges(states) -> (N,) bool``: whether the controller started in each state reaches the
  subgoal (a rollout in the obstacle-free env; :func:`converges_by_rollout` builds one from a
  batched step function).

For each level c, the sampled states of the sublevel set {V ≤ c} are checked: if every one of
them converges, the level is *certified* and its radius is the largest ‖position‖ among them
(the farthest a state of the set lies from the subgoal); if one does not, the level and every
level above it get an infinite radius, so the monitor can never use them. The authors'
``LyapunovValueTable`` (``mfnlc/monitor/monitor.py``, ``_compute_radius``) instead maximises
‖position‖ on the level set by projected gradient steps from 10 random starts and keeps the mean
of the two smallest maxima, with no convergence check: a level whose set holds diverging states
still gets a finite radius there.

Tables are saved as ``<stem>.safetensors`` (levels and radii, float64) and ``<stem>.json``
(format tag, SHA-256 of the tensor file, dimensions, build time and the caller's metadata);
:func:`load_roa_table` refuses a missing, corrupt, tampered or foreign pair with a
``ValueError`` that names the file and the field (never pickle: the authors' tables are pickles).
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from safenav_core.tagged_files import check_recorded_sha256, file_sha256, read_tagged_json

__all__ = [
    "FORMAT",
    "ConvergencePredicate",
    "RoaTable",
    "ValueFunction",
    "build_roa_table",
    "converges_by_rollout",
    "load_roa_table",
    "roa_table_from_samples",
    "save_roa_table",
]

FORMAT = "planners-roa-table"
"""The format tag in a table's JSON file."""
VERSION = 1

ValueFunction = Callable[[NDArray[np.float64]], NDArray[np.float64]]
"""V of states ``(N, d)`` relative to the subgoal: ``(N,)``."""
ConvergencePredicate = Callable[[NDArray[np.float64]], NDArray[np.bool_]]
"""Whether the controller reaches the subgoal from each state ``(N, d)``: ``(N,)`` bool."""


@dataclass(frozen=True)
class RoaTable:
    """Levels of V and the ROA radius of each (∞ for a level that is not certified)."""

    levels: NDArray[np.float64]
    """``(L,)`` strictly increasing finite levels c₁ < … < c_L of V, all > 0."""
    radii: NDArray[np.float64]
    """``(L,)`` non-decreasing radii, m: the largest distance from the subgoal of a state with
    V ≤ c_k; ∞ where a state with V ≤ c_k failed to converge."""
    state_dim: int
    """Length of the states V takes."""
    position_dims: int
    """The first this many state entries are the position relative to the subgoal."""
    build_seconds: float = math.nan
    """Wall time of :func:`build_roa_table` (reported apart from planning time)."""
    samples: int = 0
    """States sampled by the build."""
    meta: Mapping[str, Any] = field(default_factory=dict)
    """The caller's JSON-able notes (robot, env id, the V checkpoint it was built from)."""

    def __post_init__(self) -> None:
        _check_table(
            np.asarray(self.levels),
            np.asarray(self.radii),
            self.state_dim,
            self.position_dims,
            "RoaTable",
        )

    def radius(self, values: ArrayLike) -> NDArray[np.float64]:
        """The ROA radius for each value of V: that of the smallest level ≥ the value (so a
        state at V = v lies in that level's sublevel set); ∞ above the top level or for NaN."""
        v = np.asarray(values, dtype=np.float64)
        index = np.searchsorted(self.levels, v, side="left")
        padded = np.append(self.radii, np.inf)
        out: NDArray[np.float64] = np.where(np.isnan(v), np.inf, padded[index])
        return out

    @property
    def certified_levels(self) -> int:
        """How many levels have a finite radius (the lowest ones)."""
        return int(np.isfinite(self.radii).sum())


def _check_table(
    levels: NDArray[Any], radii: NDArray[Any], state_dim: object, position_dims: object, where: str
) -> None:
    """Raise ``ValueError`` naming ``where`` and the field for anything a table must not be."""
    for name, dim in (("state_dim", state_dim), ("position_dims", position_dims)):
        if isinstance(dim, bool) or not isinstance(dim, int) or dim < 1:
            raise ValueError(f"{where}: field {name!r} must be an int >= 1, got {dim!r}")
    assert isinstance(state_dim, int) and isinstance(position_dims, int)
    if position_dims > state_dim:
        raise ValueError(
            f"{where}: field 'position_dims' ({position_dims}) exceeds 'state_dim' ({state_dim})"
        )
    for name, arr in (("levels", levels), ("radii", radii)):
        if arr.ndim != 1 or arr.size == 0:
            raise ValueError(
                f"{where}: field {name!r} must be a non-empty 1-D array, got shape {arr.shape}"
            )
        if not np.issubdtype(arr.dtype, np.floating):
            raise ValueError(f"{where}: field {name!r} must be floating point, got {arr.dtype}")
    if levels.shape != radii.shape:
        raise ValueError(
            f"{where}: fields 'levels' {levels.shape} and 'radii' {radii.shape} differ in length"
        )
    if not (np.isfinite(levels).all() and (levels > 0).all() and (np.diff(levels) > 0).all()):
        raise ValueError(f"{where}: field 'levels' must be finite, > 0 and strictly increasing")
    if np.isnan(radii).any() or (radii < 0).any() or (radii[1:] < radii[:-1]).any():
        raise ValueError(f"{where}: field 'radii' must be >= 0 (∞ allowed) and non-decreasing")


def converges_by_rollout(
    step: Callable[[NDArray[np.float64]], NDArray[np.float64]],
    steps: int,
    tolerance: float,
    position_dims: int,
) -> ConvergencePredicate:
    """A convergence predicate from a batched closed-loop step ``states (N, d) -> next (N, d)``:
    a state converges when, after ``steps`` steps, ‖position‖ ≤ ``tolerance`` and every state
    on the way stayed finite."""
    if steps < 1 or not tolerance > 0:
        raise ValueError(f"steps must be >= 1 and tolerance > 0, got {steps!r}, {tolerance!r}")

    def converges(states: NDArray[np.float64]) -> NDArray[np.bool_]:
        s = np.array(states, dtype=np.float64)
        for _ in range(steps):
            s = np.asarray(step(s), dtype=np.float64)
        distance = np.linalg.norm(s[:, :position_dims], axis=1)
        out: NDArray[np.bool_] = np.isfinite(s).all(axis=1) & (distance <= tolerance)
        return out

    return converges


def build_roa_table(
    value: ValueFunction,
    converges: ConvergencePredicate,
    low: ArrayLike,
    high: ArrayLike,
    rng: np.random.Generator,
    *,
    n_levels: int = 10,
    samples: int = 4096,
    position_dims: int = 2,
    top: float | None = None,
    meta: Mapping[str, Any] | None = None,
) -> RoaTable:
    """Search the state box [``low``, ``high``] for the ROA radius of ``n_levels`` levels of V.

    The levels are c_k = (k / n_levels) · ``top``, k = 1 … n_levels, with ``top`` the largest V
    among the samples unless given (the authors take the largest V found by gradient ascent, and
    level 0 too, whose radius is 0 and of no use). ``samples`` states are drawn uniformly from
    the box with ``rng``; V and the predicate are called once each, on all of them. A level
    whose sublevel set holds no sample takes the radius of the next level that holds one (its
    set is a subset)."""
    if isinstance(n_levels, bool) or not isinstance(n_levels, int) or n_levels < 1:
        raise ValueError(f"n_levels must be an int >= 1, got {n_levels!r}")
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
        raise ValueError(f"samples must be an int >= 1, got {samples!r}")
    lo, hi = np.asarray(low, dtype=np.float64).ravel(), np.asarray(high, dtype=np.float64).ravel()
    if lo.shape != hi.shape or not (
        np.isfinite(lo).all() and np.isfinite(hi).all() and (lo <= hi).all()
    ):
        raise ValueError(
            f"low and high must be finite boxes of one shape with low <= high, got {lo}, {hi}"
        )
    if not 1 <= position_dims <= lo.size:
        raise ValueError(f"position_dims must be in [1, {lo.size}], got {position_dims!r}")
    t0 = time.perf_counter()
    states = rng.uniform(lo, hi, size=(samples, lo.size))
    v = np.asarray(value(states), dtype=np.float64).reshape(-1)
    ok = np.asarray(converges(states), dtype=np.bool_).reshape(-1)
    if v.shape != (samples,) or ok.shape != (samples,):
        raise ValueError(
            f"value and converges must return one entry per state ({samples}), got {v.shape}, {ok.shape}"
        )
    distance = np.linalg.norm(states[:, :position_dims], axis=1)
    return roa_table_from_samples(
        v,
        ok,
        distance,
        n_levels=n_levels,
        state_dim=int(lo.size),
        position_dims=int(position_dims),
        top=top,
        meta=meta,
        started=t0,
    )


def roa_table_from_samples(
    values: ArrayLike,
    converged: ArrayLike,
    reach: ArrayLike,
    *,
    n_levels: int = 10,
    state_dim: int,
    position_dims: int = 2,
    top: float | None = None,
    meta: Mapping[str, Any] | None = None,
    started: float | None = None,
) -> RoaTable:
    """The table from sampled states already judged: their V (``values``), whether the
    controller reached the subgoal from each (``converged``), and how far from the subgoal each
    one is or gets (``reach``, m: its initial distance, or, from a rollout, the largest distance
    on the way, which makes the radius a bound on where the robot goes, not only where it
    starts). Levels, certification and radii as :func:`build_roa_table` says; ``started``
    (``time.perf_counter()`` at the start of the sampling) makes ``build_seconds`` cover it."""
    t0 = time.perf_counter() if started is None else float(started)
    if isinstance(n_levels, bool) or not isinstance(n_levels, int) or n_levels < 1:
        raise ValueError(f"n_levels must be an int >= 1, got {n_levels!r}")
    v = np.asarray(values, dtype=np.float64).reshape(-1)
    ok = np.asarray(converged, dtype=np.bool_).reshape(-1)
    distance = np.asarray(reach, dtype=np.float64).reshape(-1)
    samples = int(v.size)
    if samples < 1 or ok.shape != (samples,) or distance.shape != (samples,):
        raise ValueError(
            "values, converged and reach must be non-empty with one entry per state, got "
            f"{v.shape}, {ok.shape}, {distance.shape}"
        )
    if not np.isfinite(v).all():
        raise ValueError("value returned a non-finite V for a sampled state")
    if not (np.isfinite(distance).all() and (distance >= 0).all()):
        raise ValueError("reach must be finite and >= 0 for every state")
    peak = float(v.max()) if top is None else float(top)
    if not (math.isfinite(peak) and peak > 0):
        raise ValueError(f"the top level must be finite and > 0, got {peak!r}")
    levels = peak * np.arange(1, n_levels + 1, dtype=np.float64) / n_levels

    # sort by V once: the sublevel set of c is a prefix of the sorted samples
    order = np.argsort(v, kind="stable")
    v_sorted, ok_sorted, d_sorted = v[order], ok[order], distance[order]
    counts = np.searchsorted(v_sorted, levels, side="right")  # samples with V <= c_k
    first_failure = int(np.argmin(ok_sorted)) if not ok_sorted.all() else samples
    reach = np.maximum.accumulate(d_sorted)  # largest distance within each prefix
    radii = np.full(n_levels, np.inf)
    for k in range(n_levels - 1, -1, -1):  # from the top, so an empty set takes the one above
        n = int(counts[k])
        if n > first_failure:
            continue  # a diverging state lies in this sublevel set: not certified
        if n == 0:
            radii[k] = radii[k + 1] if k + 1 < n_levels else np.inf
        else:
            radii[k] = reach[n - 1]
    return RoaTable(
        levels=levels,
        radii=radii,
        state_dim=int(state_dim),
        position_dims=int(position_dims),
        build_seconds=time.perf_counter() - t0,
        samples=samples,
        meta=dict(meta or {}),
    )


# ----------------------------------------------------------------- files
def _paths(stem: str | Path) -> tuple[Path, Path]:
    stem = Path(stem)
    return stem.with_name(stem.name + ".safetensors"), stem.with_name(stem.name + ".json")


def save_roa_table(table: RoaTable, stem: str | Path) -> None:
    """Write ``stem.safetensors`` (levels, radii) and ``stem.json`` (the JSON last: its presence
    means the pair is complete). Needs the ``planners[lyapunov]`` extra (safetensors)."""
    from safetensors.numpy import save_file

    tensor_path, json_path = _paths(stem)
    tensor_path.parent.mkdir(parents=True, exist_ok=True)
    tensors = {
        "levels": np.ascontiguousarray(table.levels, dtype=np.float64),
        "radii": np.ascontiguousarray(table.radii, dtype=np.float64),
    }
    save_file(tensors, str(tensor_path))
    doc = {
        "format": FORMAT,
        "version": VERSION,
        "sha256": file_sha256(tensor_path),
        "state_dim": table.state_dim,
        "position_dims": table.position_dims,
        "build_seconds": table.build_seconds if math.isfinite(table.build_seconds) else None,
        "samples": table.samples,
        "meta": dict(table.meta),
    }
    tmp = json_path.with_name(json_path.name + ".tmp")
    tmp.write_text(json.dumps(doc, indent=1, sort_keys=True))
    os.replace(tmp, json_path)


def load_roa_table(stem: str | Path, *, state_dim: int | None = None) -> RoaTable:
    """Read a table written by :func:`save_roa_table`, checking everything: both files exist,
    the JSON is a ROA table's (format tag, version), the tensor file matches its SHA-256 and
    holds exactly float64 ``levels`` and ``radii`` that make a valid table, and (when given) the
    table is for states of ``state_dim`` entries. ``ValueError`` names the file and field."""
    from safetensors import SafetensorError
    from safetensors.numpy import load_file

    doc, json_path, tensor_path = read_tagged_json(
        stem, what="ROA table", fmt=FORMAT, version=VERSION
    )
    check_recorded_sha256(doc, json_path, tensor_path, what="table")
    try:
        tensors = load_file(str(tensor_path))
    except (SafetensorError, OSError, ValueError) as err:
        raise ValueError(f"{str(tensor_path)!r} is not a readable safetensors file: {err}") from err
    if set(tensors) != {"levels", "radii"}:
        raise ValueError(
            f"{str(tensor_path)!r} must hold exactly 'levels' and 'radii', got {sorted(tensors)}"
        )
    for name, arr in tensors.items():
        if arr.dtype != np.float64:
            raise ValueError(
                f"{str(tensor_path)!r}: field {name!r} must be float64, got {arr.dtype}"
            )
    where = f"{str(json_path)!r}"
    _check_table(
        tensors["levels"], tensors["radii"], doc.get("state_dim"), doc.get("position_dims"), where
    )
    if state_dim is not None and doc["state_dim"] != state_dim:
        raise ValueError(
            f"{where}: field 'state_dim' is {doc['state_dim']}, expected {state_dim} "
            "(a table of another robot?)"
        )
    meta = doc.get("meta", {})
    if not isinstance(meta, dict):
        raise ValueError(f"{where}: field 'meta' must be a JSON object")
    samples, seconds = doc.get("samples", 0), doc.get("build_seconds")
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 0:
        raise ValueError(f"{where}: field 'samples' must be an int >= 0, got {samples!r}")
    if seconds is not None and not isinstance(seconds, int | float):
        raise ValueError(
            f"{where}: field 'build_seconds' must be a number or null, got {seconds!r}"
        )
    return RoaTable(
        levels=tensors["levels"],
        radii=tensors["radii"],
        state_dim=int(doc["state_dim"]),
        position_dims=int(doc["position_dims"]),
        build_seconds=math.nan if seconds is None else float(seconds),
        samples=samples,
        meta=meta,
    )
