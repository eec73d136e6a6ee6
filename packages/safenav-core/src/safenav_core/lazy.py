"""Lazy package exports: ``import safe_sac`` costs milliseconds, and torch loads on first use.

A package's ``__init__`` lists its public names once, as imports under ``if TYPE_CHECKING:``
(type checkers and editors read them as usual), and hands the rest to :func:`lazy_exports`::

    from typing import TYPE_CHECKING

    if TYPE_CHECKING:
        from safe_sac.sac import SAC
        from safe_sac.sac_config import SACConfig
    else:
        from safenav_core.lazy import lazy_exports

        __getattr__, __dir__ = lazy_exports(__name__, __file__)

``safe_sac.SACConfig`` then imports ``safe_sac.sac_config`` the first time it is read (PEP 562),
and ``safe_sac.SAC`` imports torch only then. The CLI parses its arguments and answers ``--help``
before any learner module is loaded.
"""

from __future__ import annotations

import ast
import importlib
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

__all__ = ["lazy_exports", "type_checking_imports"]


def _is_type_checking(test: ast.expr) -> bool:
    if isinstance(test, ast.Name):
        return test.id == "TYPE_CHECKING"
    return isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"


def type_checking_imports(source: str, *, filename: str = "<init>") -> dict[str, tuple[str, str]]:
    """``{public name: (module, name in module)}`` of the ``from M import a as b`` statements
    under the top-level ``if TYPE_CHECKING:`` blocks of ``source``.

    Raises ``ValueError`` for relative or star imports there, and for a name bound twice, which
    the lazy lookup could not resolve unambiguously.
    """
    found: dict[str, tuple[str, str]] = {}
    for node in ast.parse(source, filename=filename).body:
        if not (isinstance(node, ast.If) and _is_type_checking(node.test)):
            continue
        for stmt in node.body:
            if not isinstance(stmt, ast.ImportFrom):
                continue
            if stmt.level or stmt.module is None:
                raise ValueError(f"{filename}:{stmt.lineno}: lazy exports need absolute imports")
            for alias in stmt.names:
                if alias.name == "*":
                    raise ValueError(f"{filename}:{stmt.lineno}: lazy exports cannot be '*'")
                public = alias.asname or alias.name
                if public in found:
                    raise ValueError(f"{filename}:{stmt.lineno}: {public!r} is imported twice")
                found[public] = (stmt.module, alias.name)
    return found


def lazy_exports(
    package: str, init_file: str
) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """The module ``__getattr__`` and ``__dir__`` of ``package``, resolving the names that its
    ``__init__`` (``init_file``) imports under ``if TYPE_CHECKING:``; each is imported on first
    access and then cached in the package's namespace."""
    exports = type_checking_imports(Path(init_file).read_text(encoding="utf-8"), filename=init_file)

    def __getattr__(name: str) -> Any:  # noqa: N807
        target = exports.get(name)
        if target is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        module, attr = target
        value = getattr(importlib.import_module(module), attr)
        setattr(sys.modules[package], name, value)
        return value

    def __dir__() -> list[str]:  # noqa: N807
        return sorted(set(vars(sys.modules[package])) | set(exports))

    return __getattr__, __dir__
