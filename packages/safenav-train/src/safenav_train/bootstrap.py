"""The mean over seeds and its percentile-bootstrap confidence interval.

Resamples come from an injected ``numpy.random.Generator``; :func:`keyed_rng` derives one per
(seed, key), so a table's bytes depend only on its run folders and the seed. With three seeds
the 95% interval is the seeds' range: each extreme resample has probability 1/27 > 2.5%.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

RESAMPLES = 10_000


@dataclass(frozen=True)
class Estimate:
    """Mean over seeds with a bootstrap confidence interval (NaN: no seed has the value)."""

    mean: float
    low: float
    high: float
    n: int


def bootstrap_band(
    values: np.ndarray, rng: np.random.Generator, resamples: int = RESAMPLES, level: float = 0.95
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(mean, low, high) per column of ``values`` (seeds × points): the percentile bootstrap
    of the mean over the rows, every column resampled with the same row draws."""
    values = np.asarray(values, dtype=float)
    if values.ndim != 2 or values.shape[0] == 0:
        raise ValueError(
            f"bootstrap needs a (seeds, points) array with seeds >= 1, got {values.shape}"
        )
    if not 0.0 < level < 1.0:
        raise ValueError(f"level must be in (0, 1), got {level}")
    n = values.shape[0]
    draws = rng.integers(0, n, size=(resamples, n))
    means = values[draws].mean(axis=1)  # (resamples, points)
    tail = (1.0 - level) / 2.0
    low, high = np.quantile(means, [tail, 1.0 - tail], axis=0)
    return values.mean(axis=0), low, high


def bootstrap_ci(
    values: Sequence[float], rng: np.random.Generator, resamples: int = RESAMPLES
) -> Estimate:
    """The mean of the finite ``values`` and its 95% percentile-bootstrap interval."""
    finite = np.array([v for v in values if v is not None and math.isfinite(v)], dtype=float)
    if finite.size == 0:
        return Estimate(math.nan, math.nan, math.nan, 0)
    mean, low, high = bootstrap_band(finite[:, None], rng, resamples)
    return Estimate(float(mean[0]), float(low[0]), float(high[0]), int(finite.size))


def keyed_rng(seed: int, key: str) -> np.random.Generator:
    """A generator of its own for each ``key`` (a cell and metric): adding a cell to a grid
    leaves the other cells' intervals as they were."""
    return np.random.default_rng([seed, zlib.crc32(key.encode())])
