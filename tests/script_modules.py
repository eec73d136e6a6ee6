"""The scripts of ``apps/`` and ``benchmarks/`` loaded as modules, for the tests that call them
in-process."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

ROOT = Path(__file__).resolve().parents[1]
APPS = ROOT / "apps"
BENCHMARKS = ROOT / "benchmarks"


def load_script(path: Path, name: str) -> ModuleType:
    """The script at ``path`` as the module ``name``, executed once: a second call with the same
    name returns the module the first one registered in ``sys.modules``."""
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # dataclasses look their module up while building classes
    spec.loader.exec_module(module)
    return module


def load_app(name: str) -> ModuleType:
    """``apps/<name>.py`` as the module ``safenav_app_<name>``."""
    return load_script(APPS / f"{name}.py", f"safenav_app_{name}")
