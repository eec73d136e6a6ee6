"""Flip the sign of each term of each loss, one at a time, and check that some test fails.

Each mutation replaces one exact snippet of a source file (it must occur once) in a temporary
copy of the packages' sources, and runs the tests that guard that loss against the copy (it goes
first on ``PYTHONPATH``); the working tree is never written. A mutation that leaves every test
passing is a sign the tests cannot see; the script prints one line per mutation and exits 1 if any
survived.

    uv run python benchmarks/mutation_check.py            # all mutations
    uv run python benchmarks/mutation_check.py --list     # print them only
    uv run python benchmarks/mutation_check.py --only safe_sac/ # those of one package's files

The list is the one named in the docstrings of ``packages/safe-sac/tests/test_losses.py`` and
``packages/speis/tests/test_losses.py``, plus GAE and CPO's surrogates and steps
(``packages/safe-sac/tests/test_cpo_math.py``, ``test_rollout.py``, ``test_cpo.py``).
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SAC_LOSSES = "packages/safe-sac/src/safe_sac/sac_losses.py"
LAGRANGE = "packages/safe-sac/src/safe_sac/lagrange.py"
SPEIS_LOSSES = "packages/speis/src/speis/losses.py"
SAC_TESTS = ("packages/safe-sac/tests/test_losses.py", "packages/safe-sac/tests/test_lagrange.py")
SPEIS_TESTS = ("packages/speis/tests/test_losses.py",)
ROLLOUT = "packages/safe-sac/src/safe_sac/rollout.py"
CPO = "packages/safe-sac/src/safe_sac/cpo.py"
CPO_MATH = "packages/safe-sac/src/safe_sac/cpo_math.py"
CPO_TESTS = (
    "packages/safe-sac/tests/test_cpo_math.py",
    "packages/safe-sac/tests/test_rollout.py",
    "packages/safe-sac/tests/test_cpo.py::test_update_ascends_the_reward_when_feasible_and_descends_the_cost_when_not",
)


@dataclass(frozen=True)
class Mutation:
    name: str
    path: str
    original: str
    mutated: str
    tests: tuple[str, ...]


MUTATIONS = (
    Mutation(
        "SAC target: entropy bonus −α log π(a'|s') → +α log π",
        SAC_LOSSES,
        "q_next[:R].amin(dim=0) - alpha * next_log_pi",
        "q_next[:R].amin(dim=0) + alpha * next_log_pi",
        SAC_TESTS,
    ),
    Mutation(
        "SAC target: γ Q_r(s', a') → −γ Q_r",
        SAC_LOSSES,
        "y_reward = batch.reward + discount * not_done",
        "y_reward = batch.reward - discount * not_done",
        SAC_TESTS,
    ),
    Mutation(
        "SAC cost target: c + γ Q_c(s', a') → c − γ Q_c",
        SAC_LOSSES,
        "batch.cost + discount * not_done * aggregate",
        "batch.cost - discount * not_done * aggregate",
        SAC_TESTS,
    ),
    Mutation(
        "SAC actor: α log π → −α log π",
        SAC_LOSSES,
        "actor_objective = alpha * log_pi - q_reward_pi",
        "actor_objective = -alpha * log_pi - q_reward_pi",
        SAC_TESTS,
    ),
    Mutation(
        "SAC actor: −min Q_r → +min Q_r",
        SAC_LOSSES,
        "actor_objective = alpha * log_pi - q_reward_pi",
        "actor_objective = alpha * log_pi + q_reward_pi",
        SAC_TESTS,
    ),
    Mutation(
        "SAC-Lag actor: +λ Q_c → −λ Q_c",
        SAC_LOSSES,
        "actor_objective = actor_objective + lagrange_lambda.detach() * q_cost_pi",
        "actor_objective = actor_objective - lagrange_lambda.detach() * q_cost_pi",
        SAC_TESTS,
    ),
    Mutation(
        "SAC temperature loss: −log α (log π + H̄) → +log α (...)",
        SAC_LOSSES,
        "alpha_loss = -(log_alpha * (log_pi.detach() + target_entropy)).mean()",
        "alpha_loss = (log_alpha * (log_pi.detach() + target_entropy)).mean()",
        SAC_TESTS,
    ),
    Mutation(
        "λ loss: λ (d − C) → λ (C − d)",
        LAGRANGE,
        "return nn.functional.softplus(self.raw) * (self.limit - measured)",
        "return nn.functional.softplus(self.raw) * (measured - self.limit)",
        SAC_TESTS,
    ),
    Mutation(
        "SPEIS actor: +α KL → −α KL",
        SPEIS_LOSSES,
        "objective = torch.as_tensor(alpha, dtype=kl.dtype).detach() * kl - q_reward",
        "objective = -torch.as_tensor(alpha, dtype=kl.dtype).detach() * kl - q_reward",
        SPEIS_TESTS,
    ),
    Mutation(
        "SPEIS actor: −min Q_r → +min Q_r",
        SPEIS_LOSSES,
        "objective = torch.as_tensor(alpha, dtype=kl.dtype).detach() * kl - q_reward",
        "objective = torch.as_tensor(alpha, dtype=kl.dtype).detach() * kl + q_reward",
        SPEIS_TESTS,
    ),
    Mutation(
        "SPEIS actor: +λ Q_c → −λ Q_c",
        SPEIS_LOSSES,
        "objective = objective + lagrange_lambda.detach() * q_cost",
        "objective = objective - lagrange_lambda.detach() * q_cost",
        SPEIS_TESTS,
    ),
    Mutation(
        "SPEIS actor: +β log π (entropy floor) → −β log π",
        SPEIS_LOSSES,
        "objective = objective + entropy_coef.detach() * log_pi",
        "objective = objective - entropy_coef.detach() * log_pi",
        SPEIS_TESTS,
    ),
    Mutation(
        "SPEIS KL estimate: log π − log π_prior → log π_prior − log π",
        SPEIS_LOSSES,
        "kl = log_pi - prior",
        "kl = prior - log_pi",
        SPEIS_TESTS,
    ),
    Mutation(
        "GAE: δ = r + γ V(s') − V(s) → r − γ V(s') − V(s)",
        ROLLOUT,
        "delta = r + gamma * (1.0 - np.asarray(terminated, np.float64)) * next_values - values",
        "delta = r - gamma * (1.0 - np.asarray(terminated, np.float64)) * next_values - values",
        CPO_TESTS,
    ),
    Mutation(
        "GAE: δ = r + γ V(s') − V(s) → r + γ V(s') + V(s)",
        ROLLOUT,
        "delta = r + gamma * (1.0 - np.asarray(terminated, np.float64)) * next_values - values",
        "delta = r + gamma * (1.0 - np.asarray(terminated, np.float64)) * next_values + values",
        CPO_TESTS,
    ),
    Mutation(
        "advantage standardisation: (x − mean) → (mean − x)",
        ROLLOUT,
        "return (x - x.mean()) / (x.std(unbiased=False) + 1e-8)",
        "return (x.mean() - x) / (x.std(unbiased=False) + 1e-8)",
        CPO_TESTS,
    ),
    Mutation(
        "CPO reward surrogate: mean(ρ Â_r) → −mean(ρ Â_r)",
        CPO,
        "return (ratio * batch.reward_advantage).mean(), (ratio * batch.cost_advantage).mean()",
        "return -(ratio * batch.reward_advantage).mean(), (ratio * batch.cost_advantage).mean()",
        CPO_TESTS,
    ),
    Mutation(
        "CPO cost surrogate: mean(ρ Â_c) → −mean(ρ Â_c)",
        CPO,
        "return (ratio * batch.reward_advantage).mean(), (ratio * batch.cost_advantage).mean()",
        "return (ratio * batch.reward_advantage).mean(), -(ratio * batch.cost_advantage).mean()",
        CPO_TESTS,
    ),
    Mutation(
        "CPO recovery step: −sqrt(2δ/s) H⁻¹b → +sqrt(2δ/s) H⁻¹b",
        CPO_MATH,
        "return CPOStep(case, -nu * w, 0.0, nu, q, r, s, A, B)",
        "return CPOStep(case, nu * w, 0.0, nu, q, r, s, A, B)",
        CPO_TESTS,
    ),
    Mutation(
        "CPO dual step: (H⁻¹g − ν H⁻¹b)/λ → (H⁻¹g + ν H⁻¹b)/λ",
        CPO_MATH,
        "return CPOStep(case, (v - nu * w) / lam, lam, nu, q, r, s, A, B)",
        "return CPOStep(case, (v + nu * w) / lam, lam, nu, q, r, s, A, B)",
        CPO_TESTS,
    ),
    Mutation(
        "CPO ν*: (λc + r)₊/s → (λc − r)₊/s",
        CPO_MATH,
        "nu_star = max(lam_star * c + r, 0.0) / s",
        "nu_star = max(lam_star * c - r, 0.0) / s",
        CPO_TESTS,
    ),
    Mutation(
        "CPO f_a: + rc/s → − rc/s",
        CPO_MATH,
        "return -0.5 * (A / lam + B * lam) + r * c / s",
        "return -0.5 * (A / lam + B * lam) - r * c / s",
        CPO_TESTS,
    ),
)


def run(mutation: Mutation) -> tuple[bool, float]:
    """(some test failed, seconds) with ``mutation`` applied to a copy of the sources."""
    source = (ROOT / mutation.path).read_text()
    count = source.count(mutation.original)
    if count != 1:
        raise SystemExit(
            f"{mutation.path}: the snippet of {mutation.name!r} occurs {count} times, not once "
            f"(the code changed: update the mutation list): {mutation.original!r}"
        )
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        src_dirs = []
        for src in sorted(ROOT.glob("packages/*/src")):
            copy = Path(tmp) / src.parent.name
            shutil.copytree(src, copy, ignore=shutil.ignore_patterns("__pycache__"))
            src_dirs.append(str(copy))
        package = Path(mutation.path).parts[1]
        target = Path(tmp) / package / Path(mutation.path).relative_to(f"packages/{package}/src")
        target.write_text(source.replace(mutation.original, mutation.mutated))
        env = {
            **os.environ,
            "PYTHONPATH": os.pathsep.join(src_dirs),
            "PYTHONDONTWRITEBYTECODE": "1",
        }
        probe = f"import {target.parent.name} as m; print(m.__file__)"
        where = subprocess.run(
            [sys.executable, "-c", probe], env=env, capture_output=True, text=True, check=True
        ).stdout.strip()
        if not where.startswith(tmp):  # the tests would run against the working tree
            raise SystemExit(f"the mutated copy is not what Python imports ({where})")
        cmd = [sys.executable, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider"]
        proc = subprocess.run(
            [*cmd, *mutation.tests], cwd=ROOT, env=env, capture_output=True, check=False
        )
    return proc.returncode != 0, time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--list", action="store_true", help="print the mutations, run nothing")
    parser.add_argument(
        "--only", default="", help="run the mutations whose name or file has this text"
    )
    args = parser.parse_args()
    survived = 0
    chosen = [m for m in MUTATIONS if args.only in m.name or args.only in m.path]
    for k, m in enumerate(chosen, 1):
        if args.list:
            print(f"{k:2d}. {m.name} ({m.path})")
            continue
        caught, seconds = run(m)
        survived += not caught
        verdict = "caught (a test fails)" if caught else "SURVIVED (every test passes)"
        print(f"{k:2d}. {m.name}: {verdict}, {seconds:.0f} s", flush=True)
    if not args.list:
        print(f"{len(chosen) - survived} of {len(chosen)} mutations caught")
        raise SystemExit(1 if survived else 0)


if __name__ == "__main__":
    main()
