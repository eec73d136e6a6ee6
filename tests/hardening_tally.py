"""The counts of the fault and bad-input suite (``tests/test_hardening.py``), shared with
``tests/conftest.py``, which prints them at the end of the session."""

from __future__ import annotations

import re
from collections import Counter
from collections.abc import Callable
from typing import Any

COUNTS: Counter[str] = Counter()
"""``cases``; ``clear errors`` (a ValueError naming what is wrong); ``accepted`` (valid input,
or a hostile input that is harmless by construction)."""


def refused(call: Callable[[], Any], *needles: str) -> str:
    """Run ``call`` on a hostile input: it must raise ``ValueError`` whose message holds every
    ``needle`` (case-insensitive regex), nothing else. Returns the message."""
    COUNTS["cases"] += 1
    try:
        call()
    except ValueError as err:
        return _clear_error(err, needles)
    raise AssertionError(f"silently accepted (needles {needles})")


def _clear_error(err: ValueError, needles: tuple[str, ...]) -> str:
    """The message of ``err``, checked to hold every ``needle``; counts a clear error."""
    message = str(err)
    for needle in needles:
        assert re.search(needle, message, re.IGNORECASE), f"{needle!r} not in {message!r}"
    COUNTS["clear errors"] += 1
    return message


def accepted(call: Callable[[], Any]) -> Any:
    """Run ``call`` on an input that must be accepted; count it."""
    COUNTS["cases"] += 1
    out = call()
    COUNTS["accepted"] += 1
    return out


def refused_or_accepted(call: Callable[[], Any], *needles: str) -> bool:
    """A generated input: either accepted, or refused with a ``ValueError`` naming ``needles``
    (never another exception). True when accepted."""
    COUNTS["cases"] += 1
    try:
        call()
    except ValueError as err:
        _clear_error(err, needles)
        return False
    COUNTS["accepted"] += 1
    return True
