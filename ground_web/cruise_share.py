"""How much of the inspection lines is flown at cruise speed: planned and flown.

Images, spray and sensor samples are even along a line only where the vehicle flies it at one
speed. The *cruise fraction* is the share of inspection-line length flown within
:data:`CRUISE_TOLERANCE` of the cruise speed (the plan's ``v_max``). A rest-to-rest plan brakes
to zero at every turning point, so on short lines much of each line is flown slower.

Pure: lengths, limits and telemetry samples in, fractions out.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence

from shared.messages import SegmentKind
from shared.trajectory import Limits, LineSegment

__all__ = ["CRUISE_TOLERANCE", "flown_cruise_fraction", "planned_cruise_fraction"]

CRUISE_TOLERANCE = 0.05
"""A speed within 5 % of cruise counts as cruise."""

# A pause in the samples longer than this (a lost link) is not counted as flown either way.
_MAX_GAP_S = 3.0


def planned_cruise_fraction(line_lengths_m: Iterable[float], limits: Limits) -> float | None:
    """The share of the lines' length a rest-to-rest flight flies at cruise speed.

    None without any line length.

    Examples
    --------
    >>> round(planned_cruise_fraction([51.0] * 6, Limits(8.0, 3.0)), 3)
    0.515
    >>> planned_cruise_fraction([], Limits(8.0, 3.0)) is None
    True
    """
    total_m = 0.0
    at_cruise_m = 0.0
    threshold = (1.0 - CRUISE_TOLERANCE) * limits.v_max_m_s
    for length_m in line_lengths_m:
        if length_m <= 0.0:
            continue
        line = LineSegment.rest_to_rest((0.0, 0.0), (length_m, 0.0), limits)
        total_m += length_m
        at_cruise_m += line.distance_above_speed_m(threshold)
    return at_cruise_m / total_m if total_m > 0.0 else None


def flown_cruise_fraction(
    samples: Iterable[tuple[float, int, int, float, float]],
    kinds: Mapping[int, Sequence[str]],
    v_max_m_s: Mapping[int, float],
) -> float | None:
    """The share of the line length flown at cruise, from telemetry samples.

    ``samples`` are ``(t_s, version, segment_index, distance_along_m, speed_m_s)`` in order;
    ``kinds`` each mission version's segment kinds and ``v_max_m_s`` its cruise speed. The
    length between two consecutive samples on the same line (the daemon's progress along it)
    counts as cruise when both samples' speed is within :data:`CRUISE_TOLERANCE` of cruise
    (slower or faster: a gust that pushes the vehicle over it spaces samples unevenly too).
    None when no line was flown.

    Examples
    --------
    >>> s = [(0.0, 1, 0, 0.0, 2.0), (1.0, 1, 0, 3.0, 7.9), (2.0, 1, 0, 11.0, 8.0),
    ...      (3.0, 1, 1, 0.0, 4.0), (4.0, 1, 2, 1.0, 8.0), (5.0, 1, 2, 9.0, 8.0)]
    >>> round(flown_cruise_fraction(s, {1: ["line", "connection", "line"]}, {1: 8.0}), 3)
    0.842
    """
    total_m = 0.0
    at_cruise_m = 0.0
    previous: tuple[float, int, int, float, float] | None = None
    for sample in samples:
        t_s, version, index, along_m, speed_m_s = sample
        version_kinds = kinds.get(version)
        cruise = v_max_m_s.get(version)
        on_line = (
            version_kinds is not None
            and cruise is not None
            and 0 <= index < len(version_kinds)
            and version_kinds[index] == SegmentKind.LINE
        )
        if not on_line:
            previous = None
            continue
        assert cruise is not None
        if previous is not None and (previous[1], previous[2]) == (version, index):
            step_m = along_m - previous[3]
            if step_m > 0.0 and t_s - previous[0] <= _MAX_GAP_S and math.isfinite(step_m):
                total_m += step_m
                band_m_s = CRUISE_TOLERANCE * cruise
                if max(abs(speed_m_s - cruise), abs(previous[4] - cruise)) <= band_m_s:
                    at_cruise_m += step_m
        previous = sample
    return at_cruise_m / total_m if total_m > 0.0 else None
