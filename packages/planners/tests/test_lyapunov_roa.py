"""The ROA table: the search on a system whose ROA is known, the lookup, and its files."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray

from planners.lyapunov.roa import (
    RoaTable,
    build_roa_table,
    converges_by_rollout,
    load_roa_table,
    save_roa_table,
)

# x' = a x + b u with the saturated feedback u = clip(−k x, −1, 1): a − b k = 0.5 inside
# |x| ≤ 1/k, and x' = a x − b sign(x) outside it, which shrinks |x| exactly when
# |x| < b / (a − 1) = 2.5. So the ROA is (−2.5, 2.5), and with V(x) = x² the sublevel set
# {V ≤ c} is |x| ≤ √c: the radius of level c is √c for c < 6.25 and not certified above.
A, B, K = 1.2, 0.5, 1.4
ROA = B / (A - 1.0)


def step(x: NDArray[np.float64]) -> NDArray[np.float64]:
    return A * x + B * np.clip(-K * x, -1.0, 1.0)


def quadratic(x: NDArray[np.float64]) -> NDArray[np.float64]:
    out: NDArray[np.float64] = x[:, 0] ** 2
    return out


CONVERGES = converges_by_rollout(step, steps=200, tolerance=1e-3, position_dims=1)


def build(n_levels: int, samples: int = 8000, seed: int = 0) -> RoaTable:
    return build_roa_table(
        quadratic,
        CONVERGES,
        low=[-4.0],
        high=[4.0],
        rng=np.random.default_rng(seed),
        n_levels=n_levels,
        samples=samples,
        position_dims=1,
    )


def test_the_search_finds_the_known_radius_of_each_level() -> None:
    table = build(10)
    assert table.levels[-1] == pytest.approx(16.0, abs=0.02)  # the top: max V on [−4, 4]
    certified = table.levels < ROA**2
    assert certified.tolist() == [True] * 3 + [False] * 7  # 1.6, 3.2, 4.8 < 6.25 < 6.4
    assert table.radii[certified] == pytest.approx(np.sqrt(table.levels[certified]), abs=0.01)
    assert np.isinf(table.radii[~certified]).all()
    assert table.certified_levels == 3 and table.samples == 8000 and table.build_seconds >= 0


def test_fine_levels_find_the_roa_itself() -> None:
    table = build(200)
    largest = table.radii[np.isfinite(table.radii)].max()
    assert largest == pytest.approx(ROA, abs=0.03)
    assert largest < ROA  # never beyond it


def test_a_controller_that_never_converges_certifies_nothing() -> None:
    def diverges(x: NDArray[np.float64]) -> NDArray[np.bool_]:
        return np.zeros(len(x), dtype=bool)

    table = build_roa_table(
        quadratic, diverges, [-1.0], [1.0], np.random.default_rng(0), position_dims=1
    )
    assert np.isinf(table.radii).all()


def test_the_radius_of_a_value_is_that_of_the_next_level_up() -> None:
    table = RoaTable(np.array([1.0, 2.0, 3.0]), np.array([0.5, 1.0, np.inf]), 2, 2)
    got = table.radius([0.0, 1.0, 1.5, 2.0, 2.5, 3.5, math.nan])
    assert got.tolist() == [0.5, 0.5, 1.0, 1.0, math.inf, math.inf, math.inf]


@pytest.mark.parametrize(
    ("levels", "radii", "field"),
    [
        ([1.0, 1.0], [0.1, 0.2], "levels"),
        ([0.0, 1.0], [0.1, 0.2], "levels"),
        ([1.0, 2.0], [0.3, 0.2], "radii"),
        ([1.0, 2.0], [math.nan, 0.2], "radii"),
        ([1.0, 2.0], [0.1], "radii"),
    ],
)
def test_an_invalid_table_is_refused_by_field(
    levels: list[float], radii: list[float], field: str
) -> None:
    with pytest.raises(ValueError, match=f"'{field}'"):
        RoaTable(np.array(levels), np.array(radii), 2, 2)


# ----------------------------------------------------------------- files (the lyapunov extra)
@pytest.fixture
def safetensors_numpy() -> Any:
    return pytest.importorskip("safetensors.numpy")


def saved(tmp_path: Path) -> tuple[RoaTable, Path]:
    table = build(10, samples=2000)
    table = RoaTable(
        table.levels, table.radii, 1, 1, table.build_seconds, table.samples, {"robot": "toy"}
    )
    stem = tmp_path / "toy_roa"
    save_roa_table(table, stem)
    return table, stem


def test_a_saved_table_loads_equal(tmp_path: Path, safetensors_numpy: Any) -> None:
    table, stem = saved(tmp_path)
    back = load_roa_table(stem, state_dim=1)
    assert np.array_equal(back.levels, table.levels)
    assert np.array_equal(back.radii, table.radii)  # ∞ survives the round trip
    assert (back.state_dim, back.position_dims, back.samples) == (1, 1, 2000)
    assert back.build_seconds == table.build_seconds and dict(back.meta) == {"robot": "toy"}


def rewrite(stem: Path, tensors: dict[str, NDArray[Any]], safetensors_numpy: Any) -> None:
    """Replace the tensor file and record its new hash: a well-formed pair with bad content."""
    import hashlib

    path = stem.with_name(stem.name + ".safetensors")
    safetensors_numpy.save_file(tensors, str(path))
    json_path = stem.with_name(stem.name + ".json")
    doc = json.loads(json_path.read_text())
    doc["sha256"] = hashlib.sha256(path.read_bytes()).hexdigest()
    json_path.write_text(json.dumps(doc))


def test_corrupt_or_foreign_files_are_refused_by_file_and_field(
    tmp_path: Path, safetensors_numpy: Any
) -> None:
    table, stem = saved(tmp_path)
    js, st = stem.with_name("toy_roa.json"), stem.with_name("toy_roa.safetensors")

    def refused(match: str, file: Path) -> None:
        with pytest.raises(ValueError, match=match) as err:
            load_roa_table(stem, state_dim=1)
        assert str(file) in str(err.value)

    good_json, good_tensors = js.read_text(), st.read_bytes()
    st.write_bytes(good_tensors[:-8])  # truncated
    refused("'sha256'", st)
    st.write_bytes(good_tensors)
    js.write_text(good_json[:40])  # truncated JSON
    refused("not valid JSON", js)
    js.write_text(json.dumps({"format": "safe-sac-checkpoint", "version": 1}))  # foreign
    refused("'format'", js)
    js.write_text(good_json)
    rewrite(
        stem,
        {"levels": table.levels, "radii": table.radii, "extra": table.radii},
        safetensors_numpy,
    )
    refused("exactly 'levels' and 'radii'", st)
    rewrite(stem, {"levels": table.levels[::-1].copy(), "radii": table.radii}, safetensors_numpy)
    refused("'levels'", js)
    rewrite(
        stem, {"levels": table.levels.astype(np.float32), "radii": table.radii}, safetensors_numpy
    )
    refused("float64", st)
    rewrite(stem, {"levels": table.levels, "radii": table.radii}, safetensors_numpy)
    assert load_roa_table(stem, state_dim=1).certified_levels == table.certified_levels
    with pytest.raises(ValueError, match="'state_dim' is 1, expected 14") as err:
        load_roa_table(stem, state_dim=14)  # another robot's table
    assert str(js) in str(err.value)
    js.unlink()
    refused("does not exist", js)


def test_a_table_from_rollouts_takes_the_farthest_point_on_the_way() -> None:
    from planners.lyapunov.roa import roa_table_from_samples

    values = np.array([0.1, 0.2, 0.3, 0.4])
    start = np.array([0.1, 0.2, 0.3, 0.4])
    on_the_way = start + np.array([0.0, 0.5, 0.0, 0.0])  # the second overshoots first
    table = roa_table_from_samples(
        values, [True, True, True, False], on_the_way, n_levels=4, state_dim=3, position_dims=2
    )
    assert table.levels.tolist() == pytest.approx([0.1, 0.2, 0.3, 0.4])
    assert table.radii[:3].tolist() == pytest.approx([0.1, 0.7, 0.7])
    assert math.isinf(table.radii[3])  # its set holds the state that did not converge
    with pytest.raises(ValueError, match="reach"):
        roa_table_from_samples(values, [True] * 4, -start, n_levels=4, state_dim=3)
