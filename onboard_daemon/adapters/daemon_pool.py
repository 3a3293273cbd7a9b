"""A fixed pool of daemon worker threads, for blocking vendor calls.

``concurrent.futures.ThreadPoolExecutor`` joins its workers when the interpreter exits. A MAVSDK
command whose answer never comes (the link or the autopilot went away mid-call) then keeps the
daemon from ever exiting, which under systemd means a stop that hangs until SIGKILL. These workers
are daemon threads: the process exits whatever they are stuck in. Callers bound their own waits.
"""

from __future__ import annotations

import queue
import threading
from collections.abc import Callable
from concurrent.futures import Executor, Future
from typing import Any, ParamSpec, TypeVar

__all__ = ["DaemonThreadPool"]

P = ParamSpec("P")
T = TypeVar("T")
_Work = tuple[Future[Any], Callable[[], Any]]


class DaemonThreadPool(Executor):
    """``workers`` daemon threads taking calls in order; an :class:`~concurrent.futures.Executor`.

    Examples
    --------
    >>> pool = DaemonThreadPool(2, "example")
    >>> pool.submit(pow, 2, 10).result(timeout=5)
    1024
    >>> pool.shutdown()
    >>> pool.submit(pow, 2, 10)
    Traceback (most recent call last):
    ...
    RuntimeError: example: cannot take work after shutdown
    """

    def __init__(self, workers: int, name: str) -> None:
        if workers < 1:
            raise ValueError(f"workers must be >= 1, got {workers}")
        self.name = name
        self._queue: queue.SimpleQueue[_Work | None] = queue.SimpleQueue()
        self._lock = threading.Lock()
        self._closed = False
        self._threads = [
            threading.Thread(target=self._work, name=f"{name}_{i}", daemon=True)
            for i in range(workers)
        ]
        for thread in self._threads:
            thread.start()

    def submit(self, fn: Callable[P, T], /, *args: P.args, **kwargs: P.kwargs) -> Future[T]:
        future: Future[T] = Future()
        with self._lock:
            if self._closed:
                raise RuntimeError(f"{self.name}: cannot take work after shutdown")
            self._queue.put((future, lambda: fn(*args, **kwargs)))
        return future

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        with self._lock:
            if not self._closed:
                self._closed = True
                if cancel_futures:
                    self._cancel_queued()
                for _ in self._threads:
                    self._queue.put(None)  # one stop mark per worker, after the queued work
        if wait:
            for thread in self._threads:
                thread.join()

    def _cancel_queued(self) -> None:
        while True:
            try:
                item = self._queue.get_nowait()
            except queue.Empty:
                return
            if item is not None:
                item[0].cancel()

    def _work(self) -> None:
        while True:
            item = self._queue.get()
            if item is None:
                return
            future, call = item
            if not future.set_running_or_notify_cancel():
                continue
            try:
                result = call()
            except BaseException as exc:  # handed to the waiting caller, whatever it is
                future.set_exception(exc)
            else:
                future.set_result(result)
