"""The adapter's worker pool: results, errors, order, shutdown, and exit with a stuck call."""

from __future__ import annotations

import asyncio
import subprocess
import sys
import textwrap
import threading

import pytest

from onboard_daemon.adapters.daemon_pool import DaemonThreadPool


def test_results_errors_and_order() -> None:
    pool = DaemonThreadPool(1, "t")
    seen: list[int] = []
    futures = [pool.submit(seen.append, i) for i in range(20)]
    for f in futures:
        f.result(timeout=5)
    assert seen == list(range(20))  # one worker: first in, first run
    with pytest.raises(ZeroDivisionError):
        pool.submit(lambda: 1 / 0).result(timeout=5)
    pool.shutdown()
    assert all(not t.is_alive() for t in threading.enumerate() if t.name.startswith("t_"))


def test_shutdown_cancels_queued_work_and_refuses_new() -> None:
    pool = DaemonThreadPool(1, "c")
    gate, started = threading.Event(), threading.Event()

    def first() -> bool:
        started.set()
        return gate.wait(5)

    running = pool.submit(first)
    assert started.wait(5)
    queued = [pool.submit(int, "1") for _ in range(3)]
    pool.shutdown(wait=False, cancel_futures=True)
    assert all(f.cancelled() for f in queued)
    gate.set()
    assert running.result(timeout=5) is True  # what had started finishes
    with pytest.raises(RuntimeError, match="after shutdown"):
        pool.submit(int, "1")
    pool.shutdown()  # again: harmless


def test_serves_asyncio_run_in_executor() -> None:
    pool = DaemonThreadPool(2, "a")

    async def main() -> list[int]:
        loop = asyncio.get_running_loop()
        return list(await asyncio.gather(*(loop.run_in_executor(pool, abs, -i) for i in range(5))))

    assert asyncio.run(main()) == [0, 1, 2, 3, 4]
    pool.shutdown()


def test_a_call_that_never_returns_does_not_keep_the_process_alive() -> None:
    # A MAVSDK command stuck after the link went away: the daemon must still exit.
    code = textwrap.dedent(
        """
        import threading
        from onboard_daemon.adapters.daemon_pool import DaemonThreadPool
        pool = DaemonThreadPool(2, "stuck")
        pool.submit(threading.Event().wait)
        pool.shutdown(wait=False, cancel_futures=True)
        print("leaving")
        """
    )
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=False
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "leaving"


def test_needs_a_worker() -> None:
    with pytest.raises(ValueError, match="workers must be >= 1"):
        DaemonThreadPool(0, "none")
