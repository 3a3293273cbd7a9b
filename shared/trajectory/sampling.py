"""Sampling a segment's positions at many times at once, as arrays.

The turn fitting checks every piece of a path against the turn area, and the transit onto a
stop-free path checks its turn against a corridor in the daemon's control loop; both sample
hundreds of times per piece, which :meth:`Segment.sample` does one Python call at a time.
"""

from __future__ import annotations

import itertools

import numpy as np
import numpy.typing as npt

from shared.trajectory.base import Segment
from shared.trajectory.composite import ChainedSegment
from shared.trajectory.cruise import CruiseSegment
from shared.trajectory.turn import TurnSegment

__all__ = ["positions_xy_m"]

FloatArray = npt.NDArray[np.float64]


def positions_xy_m(segment: Segment, times_s: FloatArray) -> FloatArray:
    """``segment.sample(t).position_xy_m`` at each time, as an ``(n, 2)`` array, to the bit:
    the same arithmetic in the same order, on arrays (turns, cruises and chains of them; any
    other segment is sampled one time at a time).

    Examples
    --------
    >>> from shared.trajectory.base import Limits
    >>> cruise = CruiseSegment((0.0, 0.0), (40.0, 0.0), 8.0, Limits(8.0, 3.0))
    >>> positions_xy_m(cruise, np.array([0.0, 2.5, 9.0])).tolist()
    [[0.0, 0.0], [20.0, 0.0], [40.0, 0.0]]
    """
    if isinstance(segment, TurnSegment):
        out = np.empty((times_s.size, 2))
        starts = np.asarray(segment.section_times_s)
        k = np.maximum(np.searchsorted(starts, times_s, side="right") - 1, 0)
        s = np.asarray(segment.sections)[k]
        dt = times_s - starts[k]
        out[:, 0] = s[:, 0] + dt * (s[:, 2] + dt * (s[:, 4] / 2.0 + dt * s[:, 6] / 6.0))
        out[:, 1] = s[:, 1] + dt * (s[:, 3] + dt * (s[:, 5] / 2.0 + dt * s[:, 7] / 6.0))
        out[times_s <= 0.0] = segment.start_xy_m
        out[times_s >= segment.duration_s] = segment.end_xy_m
        return out
    if isinstance(segment, CruiseSegment):
        along = segment.speed_m_s * np.maximum(times_s, 0.0)
        (x0, y0), (ux, uy) = segment.start_xy_m, segment.direction_xy
        out = np.column_stack((x0 + ux * along, y0 + uy * along))
        out[times_s >= segment.duration_s] = segment.end_xy_m
        return out
    if isinstance(segment, ChainedSegment):
        pieces = segment.pieces
        starts = np.asarray(
            list(itertools.accumulate((p.duration_s for p in pieces[:-1]), initial=0.0))
        )
        local = np.maximum(times_s, 0.0)
        k = np.searchsorted(starts, local, side="right") - 1
        local = local - starts[k]
        at_end = times_s >= segment.duration_s
        k[at_end] = len(pieces) - 1
        local[at_end] = pieces[-1].duration_s
        out = np.empty((times_s.size, 2))
        for i, piece in enumerate(pieces):
            mine = k == i
            if mine.any():
                out[mine] = positions_xy_m(piece, local[mine])
        return out
    return np.asarray([segment.sample(float(t)).position_xy_m for t in times_s], dtype=np.float64)
