"""Cross-package tests: a fixed Hypothesis profile (CI is reproducible) and the counts of the
fault and bad-input suite (``tests/test_hardening.py``), printed at the end of the session."""

from __future__ import annotations

import os

import pytest
from safenav_core.testing import load_hypothesis_profile

os.environ.setdefault("MUJOCO_GL", "egl")

import hardening_tally

load_hypothesis_profile(max_examples=40)


def pytest_terminal_summary(terminalreporter: pytest.TerminalReporter) -> None:
    c = hardening_tally.COUNTS
    if c["cases"]:
        terminalreporter.write_line(
            f"hardening suite: {c['cases']} cases, {c['clear errors']} clear errors, "
            f"{c['accepted']} accepted"
        )
