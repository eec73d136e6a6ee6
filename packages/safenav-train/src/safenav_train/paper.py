"""The SPEIS paper's table figures (``safenav_core.paper``, their one copy) and the tables a
benchmark grid can fill."""

from __future__ import annotations

from safenav_core.paper import PLANNERS, POLAMP, SAFETY_GYM, paper_row

__all__ = ["PLANNERS", "POLAMP", "SAFETY_GYM", "TABLES", "paper_row"]

TABLES: dict[str, str] = {
    "safety-gym": "Table 'Results of the experiments for Safety Gym environments'",
    "polamp": "Tables 'Results of the experiments for POLAMP environments' and '... with "
    "classic planners' (TTR, PT)",
}
"""The paper's tables a grid can fill, by key (``Grid.paper_table``)."""
