"""Developer and CI sessions: ``uvx nox -s test`` (the README's test command), ``lint``,
``typecheck`` and ``isolated`` (every package built as a wheel and tested alone)."""

from __future__ import annotations

import sys
import tomllib
from pathlib import Path

import nox

nox.options.default_venv_backend = "uv"
nox.options.reuse_existing_virtualenvs = True
nox.options.sessions = ["test", "lint", "typecheck"]

ROOT = Path(__file__).parent
PACKAGES = sorted(p for p in (ROOT / "packages").iterdir() if (p / "pyproject.toml").is_file())
PYTEST_NO_TESTS = 5  # pytest's exit code when it collected nothing


def _sync(session: nox.Session, *groups: str) -> None:
    """Install the locked workspace (all packages) plus dependency groups into the session venv."""
    args = ["uv", "sync", "--locked", "--all-packages", "--no-default-groups"]
    for group in groups:
        args += ["--group", group]
    session.run_install(*args, env={"UV_PROJECT_ENVIRONMENT": session.virtualenv.location})


def _pytest(session: nox.Session, *args: str, python: str = "python") -> None:
    """Run pytest and fail loudly (not with a bare exit code) when it collected no tests."""
    code = session.run(python, "-m", "pytest", *args, success_codes=[0, PYTEST_NO_TESTS])
    if code == PYTEST_NO_TESTS:
        session.error(f"pytest collected no tests from {args}: every package must ship its tests")


@nox.session
def test(session: nox.Session) -> None:
    """The whole test suite: every package's tests and the cross-package tests/."""
    _sync(session, "test")
    paths = [str(p / "tests") for p in PACKAGES] + ["tests"]
    _pytest(session, *paths, *session.posargs)


@nox.session
def lint(session: nox.Session) -> None:
    """ruff at the locked version (the same one `uv run ruff` uses while developing)."""
    session.run_install(
        "uv",
        "sync",
        "--locked",
        "--only-group",
        "lint",
        env={"UV_PROJECT_ENVIRONMENT": session.virtualenv.location},
    )
    session.run("ruff", "check", ".")
    session.run("ruff", "format", "--check", ".")


@nox.session
def typecheck(session: nox.Session) -> None:
    _sync(session, "typecheck")
    session.run("mypy")


def _project(package: Path) -> dict:  # type: ignore[type-arg]
    with (package / "pyproject.toml").open("rb") as f:
        return tomllib.load(f)


def _workspace_deps(package: Path, by_name: dict[str, Path]) -> list[str]:
    """Names of the workspace packages ``package`` depends on, transitively."""
    seen: list[str] = []
    todo = [package]
    while todo:
        deps = _project(todo.pop()).get("project", {}).get("dependencies", [])
        for dep in deps:
            name = dep.split(";")[0].split("[")[0].split(">")[0].split("=")[0].split("<")[0].strip()
            if name in by_name and name not in seen:
                seen.append(name)
                todo.append(by_name[name])
    return seen


@nox.session(venv_backend="none")
def isolated(session: nox.Session) -> None:
    """Build each package's wheel and test it in a fresh venv holding only its declared
    dependencies (plus the wheels of the workspace packages it needs, pytest and hypothesis).
    This proves that each package installs alone and catches undeclared imports."""
    by_name = {_project(p)["project"]["name"]: p for p in PACKAGES}
    selected = session.posargs or sorted(by_name)
    unknown = sorted(set(selected) - set(by_name))
    if unknown:
        session.error(f"unknown package(s) {unknown}; valid: {sorted(by_name)}")
    work = ROOT / ".nox" / "isolated"
    dist = work / "dist"
    session.run("rm", "-rf", str(work))
    session.run("uv", "build", "--all-packages", "--wheel", "--out-dir", str(dist))
    wheels = {w.name.split("-")[0].replace("_", "-"): w for w in dist.glob("*.whl")}
    for name in selected:
        package = by_name[name]
        venv = work / f"venv-{name}"
        python = str(venv / "bin" / "python")
        session.run(
            "uv",
            "venv",
            "--quiet",
            "-p",
            f"{sys.version_info.major}.{sys.version_info.minor}",
            str(venv),
        )
        own_wheels = [str(wheels[n]) for n in [name, *_workspace_deps(package, by_name)]]
        test_deps = _project(package).get("dependency-groups", {}).get("test", [])
        session.run(
            "uv",
            "pip",
            "install",
            "--quiet",
            "--python",
            python,
            *own_wheels,
            "pytest>=8.3",
            "hypothesis>=6.100",
            *test_deps,
        )
        session.log(f"[isolated] {name}: testing the installed wheel")
        # Run from inside the tests folder so that the source tree is not importable.
        with session.chdir(package / "tests"):
            _pytest(
                session,
                ".",
                "-p",
                "no:cacheprovider",
                "--rootdir",
                ".",
                "-c",
                str(ROOT / "pyproject.toml"),
                python=python,
            )
