"""Checks of user-given options before any work starts or any folder is created. Every error
names the option and its value."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any


def check_int(flag: str, value: Any, *, minimum: int, maximum: int | None = None) -> int:
    """An integer option in [minimum, maximum]."""
    bad = isinstance(value, bool) or not isinstance(value, int)
    if bad or value < minimum or (maximum is not None and value > maximum):
        bound = f">= {minimum}" if maximum is None else f"in [{minimum}, {maximum}]"
        raise ValueError(f"{flag} must be an integer {bound}, got {value!r}")
    return int(value)


def check_optional_int(flag: str, value: Any, *, minimum: int) -> int | None:
    """An integer option >= minimum, or None (not given)."""
    return None if value is None else check_int(flag, value, minimum=minimum)


def check_number(flag: str, value: Any, *, minimum: float, strict: bool = False) -> float:
    """A finite number >= minimum (> minimum where ``strict``)."""
    ok = (
        not isinstance(value, bool)
        and isinstance(value, int | float)
        and math.isfinite(value)
        and (value > minimum if strict else value >= minimum)
    )
    if not ok:
        raise ValueError(
            f"{flag} must be a finite number {'>' if strict else '>='} {minimum}, got {value!r}"
        )
    return float(value)


def check_out_folder(flag: str, value: str) -> Path:
    """A folder that exists or can be created: neither it nor a parent is a regular file."""
    path = Path(value)
    for part in (path, *path.parents):
        if part.exists() and not part.is_dir():
            which = "is" if part == path else f"lies under {str(part)!r}, which is"
            raise ValueError(f"{flag} {value!r} {which} a regular file, not a folder")
    return path
