"""Cross-package checks of the workspace: layout, dependency direction, declared dependencies."""

from __future__ import annotations

import ast
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = sorted(p for p in (ROOT / "packages").iterdir() if (p / "pyproject.toml").is_file())
# Import name of every third-party distribution the packages may declare.
IMPORT_NAMES = {
    "numpy": "numpy",
    "gymnasium": "gymnasium",
    "shapely": "shapely",
    "mujoco": "mujoco",
    "matplotlib": "matplotlib",
    "torch": "torch",
    "safetensors": "safetensors",
    "tensorboard": "tensorboard",
    "tqdm": "tqdm",
    "rich": "rich",
    "tyro": "tyro",
    "ompl": "ompl",
    "safenav-core": "safenav_core",
    "goal-her": "goal_her",
    "safenav-envs": "safenav_envs",
    "safe-sac": "safe_sac",
    "subgoals": "subgoals",
    "speis": "speis",
    "planners": "planners",
}
STDLIB = set(sys.stdlib_module_names)


def _project(package: Path) -> dict:  # type: ignore[type-arg]
    with (package / "pyproject.toml").open("rb") as f:
        return tomllib.load(f)["project"]


def _module(package: Path) -> str:
    (module,) = [
        p.name
        for p in (package / "src").iterdir()
        if p.is_dir() and not p.name.startswith(("_", "."))
    ]
    return module


def _requirement_name(req: str) -> str:
    for sep in ";[<>=!~ ":
        req = req.split(sep)[0]
    return req.strip().lower()


@pytest.mark.parametrize("package", PACKAGES, ids=lambda p: p.name)
def test_package_layout(package: Path) -> None:
    module = _module(package)
    assert (package / "README.md").is_file()
    assert (package / "src" / module / "py.typed").is_file(), "typed package marker missing"
    assert any((package / "tests").glob("test_*.py")), "every package ships tests"
    assert _project(package)["name"] == package.name


@pytest.mark.parametrize("package", PACKAGES, ids=lambda p: p.name)
def test_package_imports_only_what_it_declares(package: Path) -> None:
    module = _module(package)
    # an optional extra's requirements count too (planners[lyapunov]: torch); that the package
    # imports without its extras is each package's own test (planners: test_lyapunov_imports)
    extras = _project(package).get("optional-dependencies", {}).values()
    declared = {
        IMPORT_NAMES.get(_requirement_name(r), _requirement_name(r))
        for r in [*_project(package)["dependencies"], *(r for extra in extras for r in extra)]
    }
    imported: dict[str, str] = {}
    for source in (package / "src").rglob("*.py"):
        tree = ast.parse(source.read_text(), filename=str(source))
        for node in ast.walk(tree):
            names: list[str] = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            for name in names:
                top = name.split(".")[0]
                if top not in STDLIB and top != module:
                    imported.setdefault(top, str(source.relative_to(ROOT)))
    undeclared = {top: where for top, where in imported.items() if top not in declared}
    assert not undeclared, f"{package.name} imports undeclared dependencies: {undeclared}"


@pytest.mark.parametrize("module", ["goal_her", "safenav_envs"])
def test_envs_and_buffer_never_import_torch_or_learners(module: str) -> None:
    code = (
        f"import sys, {module}\n"
        "bad = sorted(m for m in ('torch', 'safe_sac', 'subgoals', 'speis') if m in sys.modules)\n"
        "print(','.join(bad))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "", f"importing {module} pulled in {out.stdout.strip()}"


def test_workspace_sources_are_keyed_by_distribution_name() -> None:
    with (ROOT / "pyproject.toml").open("rb") as f:
        root = tomllib.load(f)
    members = {p.name for p in PACKAGES}
    sources = set(root["tool"]["uv"]["sources"])
    assert members <= sources, f"packages without a workspace source: {members - sources}"


LAZY_PACKAGES = ("safe_sac", "speis", "subgoals", "safenav_train")


@pytest.mark.parametrize("package", LAZY_PACKAGES)
def test_lazy_package_exports_resolve(package: str) -> None:
    """Every name a lazy ``__init__`` exports resolves, and ``__all__`` lists exactly them."""
    import importlib

    from safenav_core.lazy import type_checking_imports

    module = importlib.import_module(package)
    declared = type_checking_imports(Path(module.__file__).read_text(encoding="utf-8"))
    eager = {name for name in module.__all__ if name not in declared}
    assert set(module.__all__) == set(declared) | eager
    for name in module.__all__:
        assert getattr(module, name) is not None, name


def test_the_cli_parses_without_torch() -> None:
    """``apps/train.py`` builds its parser, answers --help and rejects a bad option before
    torch (or a learner module) is imported: torch loads only once a run starts."""
    code = (
        "import runpy, sys\n"
        "sys.argv = ['apps/train.py', *sys.argv[1:]]\n"
        "try:\n"
        "    runpy.run_path('apps/train.py', run_name='__main__')\n"
        "except SystemExit:\n"
        "    pass\n"
        "print('TORCH', 'torch' in sys.modules, file=sys.stderr)\n"
    )
    for args in (["--help"], ["--no-such-option"], ["sac-lag", "--help"]):
        out = subprocess.run(
            [sys.executable, "-c", code, *args], cwd=ROOT, capture_output=True, text=True
        )
        assert "TORCH False" in out.stderr, (args, out.stderr[-2000:])
