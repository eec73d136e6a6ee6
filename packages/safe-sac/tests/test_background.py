"""ForkedEvaluation: the same metrics as inline, failures reported, children cleaned up."""

from __future__ import annotations

import math
import os
import signal
import time

import numpy as np
import pytest
import torch
from test_evaluation import ScriptedEnv

from safe_sac.background import ForkedEvaluation, can_fork
from safe_sac.evaluation import EvalResult, evaluate

pytestmark = pytest.mark.skipif(not can_fork(), reason="needs Linux and one torch thread")


def _inline() -> EvalResult:
    return evaluate(lambda s, g: np.zeros((1, 1), np.float32), ScriptedEnv())


def test_the_child_returns_what_an_inline_evaluation_returns() -> None:
    child = ForkedEvaluation(_inline)
    result = child.result()
    inline = _inline()  # NaN != NaN: compare field by field
    for name in EvalResult.__dataclass_fields__:
        a, b = getattr(result, name), getattr(inline, name)
        assert a == b or (math.isnan(a) and math.isnan(b)), name
    assert child.ready() and child.result() is result  # collected once, then kept


def test_nan_metrics_survive_the_pipe() -> None:
    def no_success() -> EvalResult:
        return EvalResult(0.0, 1.0, math.nan, math.nan, -3.0, 2.0, 5.0, 4)

    result = ForkedEvaluation(no_success).result()
    assert math.isnan(result.mtsc) and math.isnan(result.ttr) and result.episodes == 4


def test_a_failing_evaluation_is_reported_with_its_error() -> None:
    def broken() -> EvalResult:
        raise ValueError("the eval env has no task 7")

    child = ForkedEvaluation(broken)
    with pytest.raises(RuntimeError, match=r"ValueError: the eval env has no task 7"):
        child.result()


def test_a_child_that_dies_is_reported() -> None:
    def dies() -> EvalResult:
        os.kill(os.getpid(), 9)
        raise AssertionError("unreachable")

    with pytest.raises(RuntimeError, match="died with signal 9"):
        ForkedEvaluation(dies).result()


def test_the_parent_goes_on_while_the_child_works_and_cancel_kills_it() -> None:
    def slow() -> EvalResult:
        time.sleep(30)
        return _inline()

    t0 = time.perf_counter()
    child = ForkedEvaluation(slow)
    assert not child.ready()
    child.cancel()
    assert time.perf_counter() - t0 < 10
    with pytest.raises(ChildProcessError):
        os.waitpid(child._pid, os.WNOHANG)  # reaped: no zombie left


def test_more_than_one_torch_thread_means_inline() -> None:
    threads = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        assert not can_fork()
        with pytest.raises(RuntimeError, match="one torch thread|get_num_threads"):
            ForkedEvaluation(_inline)
    finally:
        torch.set_num_threads(threads)


def test_the_child_leaves_ctrl_c_to_the_parent() -> None:
    """Ctrl-C reaches the whole process group; the child goes on and the parent decides."""

    def slowish() -> EvalResult:
        time.sleep(1.0)
        return _inline()

    child = ForkedEvaluation(slowish)
    time.sleep(0.3)
    os.kill(child._pid, signal.SIGINT)
    assert child.result().episodes == _inline().episodes
