"""Cross-package tests: a fixed Hypothesis profile (CI is reproducible) and the counts of the
fault and bad-input suite (``tests/test_hardening.py``), printed at the end of the session."""

from __future__ import annotations

import os
import sys

import pytest
from hypothesis import HealthCheck, settings

os.environ.setdefault("MUJOCO_GL", "egl")
sys.path.insert(0, os.path.dirname(__file__))

import hardening_tally

settings.register_profile(
    "ci",
    derandomize=True,
    deadline=None,
    max_examples=40,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


def pytest_terminal_summary(terminalreporter: pytest.TerminalReporter) -> None:
    c = hardening_tally.COUNTS
    if c["cases"]:
        terminalreporter.write_line(
            f"hardening suite: {c['cases']} cases, {c['clear errors']} clear errors, "
            f"{c['accepted']} accepted"
        )
