"""Coverage planning in worker processes: a CPU-time limit per plan, and cancellation.

Planning a jagged field can take minutes of pure-Python CPU; in the server process that would
slow the event loop (the GIL) and could not be stopped. Here each plan runs in one of a few
long-lived worker processes (started with ``spawn``: the server process has threads). A plan that
uses more than ``cpu_limit_s`` seconds of CPU is stopped in the worker (``RLIMIT_CPU``, so the
limit is whole seconds) and reported as :class:`PlanCpuLimitError`; a plan whose caller is
cancelled (the browser went away) is stopped by killing its worker, which is replaced.

A worker whose parent dies sees the pipe close and exits: no orphans.
"""

from __future__ import annotations

import asyncio
import contextlib
import importlib
import math
import multiprocessing
import resource
import signal
from collections.abc import Callable
from dataclasses import dataclass
from multiprocessing.connection import Connection
from multiprocessing.process import BaseProcess
from types import FrameType
from typing import Any, TypeVar

__all__ = ["PlanCpuLimitError", "PlanPool", "PlanWorkerError"]

T = TypeVar("T")

_JOIN_TIMEOUT_S = 5.0


class PlanWorkerError(RuntimeError):
    """A planning worker stopped without answering (killed from outside, out of memory)."""


class PlanCpuLimitError(PlanWorkerError):
    """A plan used more CPU time than the pool allows; its worker was stopped."""

    def __init__(self, cpu_limit_s: int) -> None:
        super().__init__(f"planning used more than the CPU-time limit of {cpu_limit_s} s")
        self.cpu_limit_s = cpu_limit_s


class _CpuLimit(BaseException):
    """Raised in a worker by SIGXCPU; a BaseException so that no ``except Exception`` eats it."""


def _on_xcpu(signum: int, frame: FrameType | None) -> None:
    raise _CpuLimit


def _cpu_used_s() -> float:
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def _set_soft_cpu_limit(seconds: float | None) -> None:
    _, hard = resource.getrlimit(resource.RLIMIT_CPU)
    soft = resource.RLIM_INFINITY if seconds is None else math.ceil(seconds)
    if hard != resource.RLIM_INFINITY and (soft == resource.RLIM_INFINITY or soft > hard):
        soft = hard
    resource.setrlimit(resource.RLIMIT_CPU, (soft, hard))


def _worker_main(conn: Connection, cpu_limit_s: int, preload: tuple[str, ...]) -> None:
    """Serve jobs ``(function, args)`` from ``conn`` until it closes; answer ``(status, value)``."""
    # Ctrl-C in a terminal reaches the whole process group: the parent decides when we stop.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGXCPU, _on_xcpu)
    for name in preload:
        importlib.import_module(name)
    conn.send(("ready", None))
    while True:
        try:
            fn, args = conn.recv()
        except (EOFError, OSError):
            return
        reply: tuple[str, Any]
        try:
            _set_soft_cpu_limit(_cpu_used_s() + cpu_limit_s)
            try:
                reply = ("ok", fn(*args))
            finally:
                _set_soft_cpu_limit(None)
        except _CpuLimit:
            reply = ("cpu", None)
        except Exception as exc:  # the caller's error, re-raised in the parent
            reply = ("error", exc)
        try:
            conn.send(reply)
        except (EOFError, OSError):
            return


@dataclass(eq=False)  # identity: each worker is one process
class _Worker:
    process: BaseProcess
    conn: Connection
    ready: bool = False


class PlanPool:
    """Up to ``workers`` plans at once, each in its own process, each within ``cpu_limit_s``.

    ``preload`` names modules the workers import when they start, so that the first plan does
    not pay for them. Call :meth:`close` when done (it ends every worker).

    Examples
    --------
    >>> async def square(pool: PlanPool) -> int:
    ...     return await pool.run(pow, 7, 2)
    >>> pool = PlanPool(workers=1, cpu_limit_s=5)
    >>> asyncio.run(square(pool))
    49
    >>> pool.close()
    """

    def __init__(self, workers: int, cpu_limit_s: int, preload: tuple[str, ...] = ()) -> None:
        if workers < 1 or cpu_limit_s < 1:
            raise ValueError(
                f"need workers >= 1 and cpu_limit_s >= 1, got {workers}, {cpu_limit_s}"
            )
        self.workers = workers
        self.cpu_limit_s = cpu_limit_s
        self._preload = preload
        self._context = multiprocessing.get_context("spawn")
        self._idle: list[_Worker] = []
        self._all: set[_Worker] = set()
        self._slots: asyncio.Semaphore | None = None
        self._closed = False
        self.killed = 0
        """How many workers were stopped because their plan was abandoned or over its limit."""

    def _spawn(self) -> _Worker:
        parent, child = self._context.Pipe()
        process = self._context.Process(
            target=_worker_main,
            args=(child, self.cpu_limit_s, self._preload),
            name="field-plan-worker",
            daemon=True,
        )
        process.start()
        child.close()
        worker = _Worker(process, parent)
        self._all.add(worker)
        return worker

    def start(self) -> None:
        """Start the workers now (else they start at the first plan)."""
        while len(self._all) < self.workers:
            self._idle.append(self._spawn())

    def pids(self) -> list[int]:
        """Process ids of the live workers."""
        return [w.process.pid for w in self._all if w.process.pid is not None]

    @staticmethod
    def _exchange(worker: _Worker, job: tuple[Callable[..., Any], tuple[Any, ...]]) -> Any:
        # In a thread: the worker may still be importing, and a large answer takes a while
        # to unpickle.
        if not worker.ready:
            worker.conn.recv()
            worker.ready = True
        worker.conn.send(job)
        return worker.conn.recv()

    def _stop(self, worker: _Worker) -> None:
        self._all.discard(worker)
        worker.process.kill()
        worker.process.join(_JOIN_TIMEOUT_S)
        worker.conn.close()
        self.killed += 1

    async def run(self, fn: Callable[..., T], *args: Any) -> T:
        """``fn(*args)`` in a worker; ``fn`` and its arguments and result must pickle.

        Raises what ``fn`` raised, :class:`PlanCpuLimitError` past the CPU-time limit,
        :class:`PlanWorkerError` if the worker died. Cancelling the caller stops the worker.
        """
        if self._closed:
            raise PlanWorkerError("the planning pool is closed")
        if self._slots is None:
            self._slots = asyncio.Semaphore(self.workers)
        async with self._slots:
            worker = self._idle.pop() if self._idle else self._spawn()
            try:
                status, value = await asyncio.to_thread(self._exchange, worker, (fn, args))
            except (EOFError, OSError):
                code = worker.process.exitcode
                self._stop(worker)
                raise PlanWorkerError(f"the planning worker stopped (exit code {code})") from None
            except BaseException:
                # Abandoned (cancelled): the plan may have minutes to go, so end it now.
                self._stop(worker)
                raise
            if status == "cpu":
                # Its limit is spent; a fresh worker starts clean.
                self._stop(worker)
                if not self._closed:
                    self._idle.append(self._spawn())
                raise PlanCpuLimitError(self.cpu_limit_s)
            self._idle.append(worker)
            if status == "error":
                raise value
            result: T = value
            return result

    def close(self) -> None:
        """End every worker (idle ones see their pipe close; busy ones are killed)."""
        self._closed = True
        for worker in list(self._all):
            with contextlib.suppress(OSError):
                worker.conn.close()
        for worker in list(self._all):
            worker.process.join(1.0)
            if worker.process.is_alive():
                worker.process.kill()
                worker.process.join(_JOIN_TIMEOUT_S)
        self._all.clear()
        self._idle.clear()
