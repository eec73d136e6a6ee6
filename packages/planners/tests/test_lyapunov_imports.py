"""``import planners`` needs no torch, and neither do the table, the monitor, the tree and the
drive loop (the plan app imports them without the ``[lyapunov]`` extra)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import planners


def test_the_package_does_not_import_the_lyapunov_subpackage() -> None:
    source = Path(planners.__file__).read_text()
    assert "lyapunov" not in source


def test_planners_and_its_table_and_monitor_load_without_torch() -> None:
    code = (
        "import sys; import planners; import planners.lyapunov; "
        "from planners.lyapunov import Monitor, RoaTable; "
        "from planners.lyapunov.evaluation import LyapunovRRTConfig, drive_task; "
        "from planners.planning import plan_r2; from planners.footprint import CircleChecker; "
        "assert 'torch' not in sys.modules, 'torch was imported'; "
        "assert 'safetensors' not in sys.modules, 'safetensors was imported'"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)
