"""The Hypothesis profile every SafeNav test suite loads (one source instead of a copy per
package). A package's ``tests/conftest.py`` calls::

    from safenav_core.testing import load_hypothesis_profile
    load_hypothesis_profile(max_examples=40)

The ``ci`` profile is derandomized (a CI run is reproducible) and has no deadline (the CI
machine is shared). ``HYPOTHESIS_PROFILE=dev`` (or any profile you register) overrides it; the
``thorough`` profile runs 1000 random examples per property.
"""

from __future__ import annotations

import os

from hypothesis import HealthCheck, settings

__all__ = ["load_hypothesis_profile"]


def load_hypothesis_profile(max_examples: int) -> str:
    """Register the ``ci`` (``max_examples`` derandomized examples) and ``thorough`` profiles and
    load ``$HYPOTHESIS_PROFILE`` (default ``ci``); returns the loaded profile's name."""
    if isinstance(max_examples, bool) or not isinstance(max_examples, int) or max_examples < 1:
        raise ValueError(f"max_examples must be an integer >= 1, got {max_examples!r}")
    settings.register_profile(
        "ci",
        derandomize=True,
        deadline=None,
        max_examples=max_examples,
        suppress_health_check=[HealthCheck.too_slow],
    )
    settings.register_profile(
        "thorough", deadline=None, max_examples=1000, suppress_health_check=[HealthCheck.too_slow]
    )
    name = os.environ.get("HYPOTHESIS_PROFILE", "ci")
    settings.load_profile(name)
    return name
