"""The one boundary for every JSON file SafeNav reads: the envs' map, task and level files and
tasks passed in as dicts, and a run folder's ``config.json``, ``latest.json``, ``trainer.json``,
checkpoint JSON and ``app.json``. Bounded size and nesting depth, numbers checked by type,
finiteness and range, and fields read with errors that name them.

Every failure is a ``ValueError`` that names the file (or the argument), the field and the
value, never a ``RecursionError``, ``OverflowError``, ``TypeError`` or ``KeyError``.
"""

from __future__ import annotations

import json
import math
import numbers
import os
from typing import Any

__all__ = ["MAX_BYTES", "MAX_DEPTH", "field", "integer", "load", "loads", "number", "obj", "short"]

MAX_BYTES = 64 * 1024 * 1024
"""Largest JSON file read (a checkpoint's JSON is a few kB, trainer.json and the shipped level
files under 1 MB)."""
MAX_DEPTH = 32
"""Deepest nesting of lists and objects accepted (the shipped and run-folder files nest at most
6 deep)."""
_FLOAT_MAX = 1.7976931348623157e308


def short(value: Any, limit: int = 60) -> str:
    """A bounded repr of a value for an error message."""
    if isinstance(value, int) and not isinstance(value, bool) and value.bit_length() > 64:
        return f"an integer of {value.bit_length()} bits"
    try:
        text = repr(value)
    except ValueError:  # an int inside with more digits than str() converts
        return f"a {type(value).__name__}"
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _depth(doc: Any) -> int:
    """Nesting depth of lists and objects (iterative: no recursion on hostile input)."""
    deepest = 0
    todo: list[tuple[Any, int]] = [(doc, 1)]
    while todo:
        item, depth = todo.pop()
        if isinstance(item, dict):
            children: Any = item.values()
        elif isinstance(item, list):
            children = item
        else:
            continue
        deepest = max(deepest, depth)
        if deepest > MAX_DEPTH:
            return deepest
        todo.extend((child, depth + 1) for child in children)
    return deepest


def loads(text: str | bytes, where: str) -> Any:
    """Parse JSON text from ``where`` (a file name or an argument) within the limits."""
    if len(text) > MAX_BYTES:
        raise ValueError(f"{where}: {len(text)} bytes of JSON exceed the limit of {MAX_BYTES}")
    try:
        doc = json.loads(text)
    except RecursionError as err:
        raise ValueError(f"{where}: JSON nested deeper than {MAX_DEPTH} levels") from err
    except ValueError as err:  # JSONDecodeError, UnicodeDecodeError, too many digits
        raise ValueError(f"{where} is not valid JSON: {err}") from err
    if _depth(doc) > MAX_DEPTH:
        raise ValueError(f"{where}: JSON nested deeper than {MAX_DEPTH} levels")
    return doc


def load(path: str | os.PathLike[str]) -> Any:
    """Read and parse a JSON file within the limits (size checked before reading)."""
    where = repr(os.fspath(path))
    try:
        size = os.stat(path).st_size
        if size > MAX_BYTES:
            raise ValueError(f"{where}: {size} bytes of JSON exceed the limit of {MAX_BYTES}")
        with open(path, "rb") as f:
            data = f.read(MAX_BYTES + 1)
    except OSError as err:
        raise ValueError(f"{where} cannot be read: {err}") from err
    return loads(data, where)


def number(
    value: Any,
    where: str,
    *,
    lo: float = -_FLOAT_MAX,
    hi: float = _FLOAT_MAX,
    allow_nan: bool = False,
) -> float:
    """``value`` as a finite float in [lo, hi] (NaN too where ``allow_nan``); ``where`` names
    the field."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"{where} must be a number, got {short(value)}")
    if isinstance(value, numbers.Integral):
        value = int(value)
    if isinstance(value, int) and not -_FLOAT_MAX <= value <= _FLOAT_MAX:
        raise ValueError(f"{where} must be a finite number, got {short(value)}")
    out = float(value)
    if math.isnan(out) and allow_nan:
        return out
    if not math.isfinite(out):
        raise ValueError(f"{where} must be finite, got {short(value)}")
    if not lo <= out <= hi:
        raise ValueError(f"{where} must be in [{lo:g}, {hi:g}], got {short(value)}")
    return out


def integer(value: Any, where: str, *, lo: int, hi: int) -> int:
    """``value`` as an int in [lo, hi] (a float with an integral value is accepted)."""
    integral_float = (
        isinstance(value, numbers.Real)
        and not isinstance(value, numbers.Integral)
        and math.isfinite(value)
        and float(value).is_integer()
    )
    if integral_float:
        value = int(value)
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ValueError(f"{where} must be an integer, got {short(value)}")
    out = int(value)
    if not lo <= out <= hi:
        raise ValueError(f"{where} must be an integer in [{lo}, {hi}], got {short(out)}")
    return out


def obj(value: Any, where: str) -> dict[str, Any]:
    """``value``, which must be a JSON object (``where`` names it)."""
    if not isinstance(value, dict):
        raise ValueError(f"{where} must be a JSON object, got {short(value)}")
    return value


def field(doc: Any, key: str, where: str) -> Any:
    """``doc[key]``; ``ValueError`` naming ``where`` and ``key`` when ``doc`` is not an object
    or lacks the key."""
    if key not in obj(doc, where):
        raise ValueError(f"{where} has no field {key!r}")
    return doc[key]
