"""A fixed-rate asyncio ticker for the daemon's periodic tasks (telemetry, and its test fakes).

The ticks lie on absolute deadlines ``start + k * period_s``: the time a tick's work takes never
drifts the rate, as summed ``sleep(period_s)`` steps would. (The control loop keeps its own grid,
:class:`onboard_daemon.loop_timing.Deadlines`, which also skips the slots a stall missed.)
"""

from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator

__all__ = ["every"]


async def every(period_s: float) -> AsyncIterator[None]:
    """Yield once per ``period_s``, the first a period from now; runs until cancelled.

    A tick that ends late shortens the wait for the next one, so the average rate holds.

    Examples
    --------
    >>> async def three_ticks() -> int:
    ...     ticks = 0
    ...     async for _ in every(0.001):
    ...         ticks += 1
    ...         if ticks == 3:
    ...             return ticks
    ...     return ticks
    >>> asyncio.run(three_ticks())
    3
    """
    loop = asyncio.get_running_loop()
    next_t = loop.time()
    while True:
        next_t += period_s
        await asyncio.sleep(max(next_t - loop.time(), 0.0))
        yield
