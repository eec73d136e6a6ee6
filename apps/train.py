"""Train SPEIS, SPEIS-noSAFETY (= RIS), SAC-Lag, SAC, SAC-NCMP or CPO on a SafeNav env.

    uv run apps/train.py                                   # the embedded default: speis on SweepGoal
    uv run apps/train.py sac-lag --env SafeNav/PolampLevel1-v0 --total-env-steps 500000
    uv run apps/train.py speis --preset safety-gym/paper --learner.alpha 0.1
    uv run apps/train.py --preset polamp-level1/demos --seed 1   # a recipe of docs/RESULTS.md
    uv run apps/train.py sac-ncmp --env SafeNav/PolampLevel1-v0   # risk critic on the N-sample check
    uv run apps/train.py resume runs/<run-folder> [--total-env-steps 800000]
    uv run apps/train.py speis --env SafeNav/PointGoal-v0 --help   # every option, its preset value

One subcommand per algorithm, over the learner's own config (``--learner.*``), safe-sac's
TrainerConfig and the run options; their defaults are the preset the env family
picks (see ``--preset`` and safenav_train.presets). Writes the run
folder ``<runs-dir>/<env>__<learner>__seed<seed>__<time>/`` with ``config.json`` (trainer,
learner, and the env, algorithm and preset), ``progress.csv``, ``eval.csv``, TensorBoard
scalars, ``checkpoints/``, ``learning_curve.png``, ``trajectory.png`` and ``results.md``.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from typing import Annotated, Any, Union

import tyro

from safe_sac import GoalFrameSpec
from safenav_train.commands import DEFAULT_ENV, Resume, Train
from safenav_train.envs import goal_frame_spec
from safenav_train.presets import recipe_command, train_defaults
from safenav_train.registry import ALGOS


def _flag(argv: Sequence[str], flag: str) -> str | None:
    """The value of ``flag`` in ``argv`` (``--flag v`` or ``--flag=v``), None if absent."""
    for i, arg in enumerate(argv):
        if arg == flag and i + 1 < len(argv):
            return argv[i + 1]
        if arg.startswith(flag + "="):
            return arg.split("=", 1)[1]
    return None


def _goal_frame_rule(env_id: str, variant: str | None) -> tyro.constructors.ConstructorRegistry:
    """``--learner.goal-frame {None,env}``: no goal-frame features, or those of the env's layout."""
    registry = tyro.constructors.ConstructorRegistry()

    @registry.primitive_rule
    def _rule(info: tyro.constructors.PrimitiveTypeInfo) -> Any:
        if info.type != (GoalFrameSpec | None):
            return None
        return tyro.constructors.PrimitiveConstructorSpec(
            nargs=1,
            metavar="{None,env}",
            instance_from_str=lambda args: (
                None if args[0] == "None" else goal_frame_spec(env_id, variant)
            ),
            is_instance=lambda x: x is None or isinstance(x, GoalFrameSpec),
            str_from_instance=lambda x: ["None" if x is None else "env"],
            choices=("None", "env"),
        )

    return registry


def parse(argv: Sequence[str]) -> Train[Any] | Resume:
    """The command ``argv`` asks for; the defaults of an algorithm are its preset on the env
    that ``argv`` names (the embedded default with no arguments; options without a subcommand
    are speis')."""
    argv = list(argv)
    preset = _flag(argv, "--preset")
    recipe = recipe_command(preset)
    if argv and argv[0] not in (*ALGOS, "resume", "-h", "--help"):
        # options without a subcommand are those of the recipe's or the default algorithm
        argv.insert(0, "speis" if recipe is None else recipe[0])
    env_id = _flag(argv, "--env") or (DEFAULT_ENV if recipe is None else recipe[1])
    variant = _flag(argv, "--variant")
    chosen = argv[0] if argv and argv[0] in ALGOS else "speis"
    options: list[Any] = []
    for name, algo in ALGOS.items():
        default = train_defaults(name, env_id, preset if name == chosen else None, variant)
        about = f"Train {algo.learner_name} ({algo.config_class.__name__}) on one env."
        marker = tyro.conf.subcommand(name, default=default, description=about)
        options.append(Annotated[Train[algo.config_class], marker])  # type: ignore[name-defined]
    options.append(Annotated[Resume, tyro.conf.subcommand("resume")])
    embedded = train_defaults("speis", env_id, preset if chosen == "speis" else None, variant)
    with _goal_frame_rule(env_id, variant):
        return tyro.cli(
            Union[tuple(options)],  # type: ignore[arg-type]  # noqa: UP007
            args=list(argv),
            default=embedded,
            description=__doc__,
        )


def main(argv: Sequence[str] | None = None) -> None:
    argv = sys.argv[1:] if argv is None else argv
    try:
        command = parse(argv)
    except ValueError as err:  # a bad --env or --preset
        print(f"error: {err}", file=sys.stderr)
        raise SystemExit(2) from err
    from safenav_train.session import resume, run_cli, train  # torch loads here, after parsing

    run_cli(resume if isinstance(command, Resume) else train, command)


if __name__ == "__main__":
    main()
