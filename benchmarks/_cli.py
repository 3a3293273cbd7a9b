"""The options and the entry point the two flight benchmarks share.

``flight.py`` flies the simulator and ``flight_px4.py`` (``flight.py --vehicle px4``) PX4 SITL
beside it: the same trackers, limits and field piece, so the same options, with each script's
own defaults.
"""

from __future__ import annotations

import argparse
import asyncio
import logging
from collections.abc import Callable, Coroutine, Sequence
from typing import Any

TRACKERS = ["paper", "improved"]


def add_flight_options(
    parser: argparse.ArgumentParser,
    *,
    v_max_m_s: float,
    a_max_m_s2: float,
    length_m: float,
    depth_m: float,
) -> None:
    """``--trackers``, ``--seed``, the limits and the size of the field piece flown."""
    parser.add_argument("--trackers", nargs="+", default=TRACKERS, choices=TRACKERS)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--v-max", type=float, default=v_max_m_s, help="m/s (default %(default)s)")
    parser.add_argument(
        "--a-max", type=float, default=a_max_m_s2, help="m/s^2 (default %(default)s)"
    )
    parser.add_argument("--width-m", type=float, default=5.0)
    parser.add_argument("--length-m", type=float, default=length_m)
    parser.add_argument("--depth-m", type=float, default=depth_m)


def add_vehicle_model_options(
    parser: argparse.ArgumentParser, *, drag_per_s: float, lag_s: float, defaults: str
) -> None:
    """``--drag-per-s`` and ``--lag-s``: the vehicle model the daemon is given.

    Parameters
    ----------
    parser
        The benchmark's parser.
    drag_per_s, lag_s
        The defaults of the daemon's ``vehicle_drag_per_s`` and ``vehicle_response_lag_s``.
    defaults
        Where those defaults come from, for the help.
    """
    parser.add_argument(
        "--drag-per-s",
        type=float,
        default=drag_per_s,
        help=f"the daemon's vehicle_drag_per_s (default %(default)s: {defaults})",
    )
    parser.add_argument(
        "--lag-s",
        type=float,
        default=lag_s,
        help=f"the daemon's vehicle_response_lag_s (default %(default)s: {defaults})",
    )


def run(
    parser: argparse.ArgumentParser,
    argv: Sequence[str] | None,
    main_async: Callable[[argparse.Namespace], Coroutine[Any, Any, int]],
) -> int:
    """Add ``-v``, parse ``argv`` and run ``main_async``: INFO logs with ``-v``, else errors only."""
    parser.add_argument("-v", "--verbose", action="store_true")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.ERROR)
    return asyncio.run(main_async(args))
