"""Evaluation rounds in a forked child process, next to training.

A 2-core machine trains on one core (one torch thread is fastest for these small networks), so
the other core is idle while the learner is evaluated. :class:`ForkedEvaluation` forks the
process at the moment of the evaluation: the child is a copy-on-write snapshot holding exactly
the learner and eval env of that moment, runs :func:`safe_sac.evaluation.evaluate` there and
sends the metrics back through a pipe as JSON, while the parent goes on training. The result is
the same as an evaluation inline at that moment (the evaluation is deterministic and reads no
state that training changes afterwards).

Only where it is safe: Linux (``os.fork``) with one torch thread. With more threads the child
could block in an OpenMP pool it inherited but whose threads it does not have; the trainer then
evaluates inline. The child does nothing but the evaluation and leaves with ``os._exit``, so it
never runs the parent's exit handlers or touches its loggers or their threads.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import select
import signal
import sys
import warnings
from collections.abc import Callable
from typing import Any

import torch

from safe_sac.evaluation import EvalResult


def can_fork() -> bool:
    """Whether :class:`ForkedEvaluation` may be used here (Linux, one torch thread)."""
    return sys.platform == "linux" and hasattr(os, "fork") and torch.get_num_threads() == 1


class ForkedEvaluation:
    """``evaluate()`` running in a forked child; :meth:`result` collects its :class:`EvalResult`."""

    def __init__(self, evaluate: Callable[[], EvalResult]) -> None:
        if not can_fork():
            raise RuntimeError("ForkedEvaluation needs Linux and torch.get_num_threads() == 1")
        read_fd, write_fd = os.pipe()
        with warnings.catch_warnings():
            # Python >= 3.12 warns on fork() in a process with threads (e.g. TensorBoard's
            # writer); the child uses none of them, see the module docstring.
            warnings.simplefilter("ignore", DeprecationWarning)
            pid = os.fork()
        if pid == 0:  # the child: evaluate, send, leave
            code = 0
            try:
                # Ctrl-C reaches the whole process group: the parent stops and kills this child
                signal.signal(signal.SIGINT, signal.SIG_IGN)
                os.close(read_fd)
                try:
                    message: dict[str, Any] = {"result": dataclasses.asdict(evaluate())}
                except BaseException as exc:
                    message = {"error": f"{type(exc).__name__}: {exc}"}
                    code = 1
                data = json.dumps(message).encode()
                view = memoryview(data)
                while view:
                    view = view[os.write(write_fd, view) :]
                os.close(write_fd)
            finally:
                os._exit(code)
        os.close(write_fd)
        self._pid = pid
        self._fd: int | None = read_fd
        self._data = bytearray()
        self._result: EvalResult | None = None

    def _read(self, block: bool) -> bool:
        """Read what the child has sent; True once it closed the pipe."""
        while self._fd is not None:
            if not block and not select.select([self._fd], [], [], 0.0)[0]:
                return False
            chunk = os.read(self._fd, 1 << 16)
            if not chunk:
                os.close(self._fd)
                self._fd = None
                break
            self._data += chunk
        return True

    def ready(self) -> bool:
        """Whether :meth:`result` would return without waiting."""
        return self._result is not None or self._read(block=False)

    def result(self) -> EvalResult:
        """Wait for the child and return its metrics; ``RuntimeError`` if it failed or died."""
        if self._result is not None:
            return self._result
        self._read(block=True)
        _, status = os.waitpid(self._pid, 0)
        try:
            message = json.loads(self._data.decode()) if self._data else {}
        except ValueError:
            message = {}
        if "result" not in message:
            why = message.get("error") or (
                f"it died with signal {os.WTERMSIG(status)}"
                if os.WIFSIGNALED(status)
                else f"it exited with status {os.waitstatus_to_exitcode(status)} and no result"
            )
            raise RuntimeError(f"the background evaluation (process {self._pid}) failed: {why}")
        # NaN metrics (MTSC/TTR with no success) travel as json's NaN literal and come back
        self._result = EvalResult(**message["result"])
        return self._result

    def cancel(self) -> None:
        """Kill the child if it still runs (training stopped by an error or an interrupt)."""
        if self._result is not None:
            return
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None
        with contextlib.suppress(ProcessLookupError):
            os.kill(self._pid, signal.SIGKILL)
        with contextlib.suppress(ChildProcessError):
            os.waitpid(self._pid, 0)
