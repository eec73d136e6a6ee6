"""safenav_core.lazy: exports read from the TYPE_CHECKING block, imported on first access."""

from __future__ import annotations

import sys
import textwrap
from pathlib import Path

import pytest
from safenav_core.lazy import type_checking_imports


def test_reads_only_the_type_checking_block() -> None:
    source = textwrap.dedent(
        """
        from typing import TYPE_CHECKING
        from os import sep
        if TYPE_CHECKING:
            from json import dumps, loads as parse
            import math
        else:
            from json import JSONDecoder
        """
    )
    assert type_checking_imports(source) == {
        "dumps": ("json", "dumps"),
        "parse": ("json", "loads"),
    }


@pytest.mark.parametrize(
    ("body", "message"),
    [
        ("from . import x", "absolute"),
        ("from json import *", "'\\*'"),
        ("from json import dumps\n    from pickle import dumps", "twice"),
    ],
)
def test_ambiguous_blocks_are_refused(body: str, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        type_checking_imports(f"import typing\nif typing.TYPE_CHECKING:\n    {body}\n")


def test_a_package_loads_its_names_on_first_access(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    pkg = tmp_path / "lazypkg"
    pkg.mkdir()
    (pkg / "heavy.py").write_text("LOADS = []\nLOADS.append(1)\nVALUE = 42\n")
    (pkg / "__init__.py").write_text(
        textwrap.dedent(
            """
            from typing import TYPE_CHECKING

            if TYPE_CHECKING:
                from lazypkg.heavy import VALUE as answer
            else:
                from safenav_core.lazy import lazy_exports

                __getattr__, __dir__ = lazy_exports(__name__, __file__)
            __all__ = ["answer"]
            """
        )
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    import lazypkg  # type: ignore[import-not-found]

    try:
        assert "lazypkg.heavy" not in sys.modules
        assert "answer" in dir(lazypkg)
        assert lazypkg.answer == 42
        assert sys.modules["lazypkg.heavy"].LOADS == [1]
        assert lazypkg.answer == 42  # cached: the module ran once
        assert sys.modules["lazypkg.heavy"].LOADS == [1]
        with pytest.raises(AttributeError, match="no attribute 'missing'"):
            _ = lazypkg.missing
    finally:
        for name in ("lazypkg", "lazypkg.heavy"):
            sys.modules.pop(name, None)
