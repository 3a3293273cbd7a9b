"""The fastest a camera plan can be flown with every photo taken: the camera's shortest trigger
interval against the time the vehicle really takes from one photo to the next.

The survey's cap (:func:`shared.camera.survey`) allows one trigger distance per interval, exactly
at the interval. The daemon triggers each photo when the vehicle's estimate reaches it, at its
control rate, so a photo can come a tick early: at the cap, the camera (still storing the last
image) refuses it. What counts is the time between two photos as the line is flown: each line
from rest to rest with the paper's profile (:mod:`shared.trajectory`), slow near its ends and
at ``v_max`` in between. This module finds the largest ``v_max`` at which every two consecutive
photos of a line are at least the interval plus a margin apart.

Pure: segments, trigger points and limits in, numbers out.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from ground_web.coverage.model import PathSegment
from ground_web.coverage.triggers import TriggerPlan
from shared.trajectory import Limits, ProfileKind, rest_to_rest_profile

__all__ = ["INTERVAL_MARGIN", "photo_gaps_s", "photo_speed_m_s"]

INTERVAL_MARGIN = 0.1
"""Photos are planned at least ``(1 + margin) x`` the camera's interval apart: the daemon triggers
on the vehicle's estimate at its control rate, so a trigger comes up to a tick late or early."""

_BISECTIONS = 40  # normalised minimum-jerk time to 2^-40, the speed to 1e-12 of v_max


def _inverse_min_jerk(y: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """u in [0, 1] with ``10 u^3 - 15 u^4 + 6 u^5 = y`` (monotone: bisection, vectorised)."""
    lo, hi = np.zeros_like(y), np.ones_like(y)
    for _ in range(_BISECTIONS):
        mid = 0.5 * (lo + hi)
        below = mid**3 * (10.0 + mid * (-15.0 + 6.0 * mid)) < y
        lo, hi = np.where(below, mid, lo), np.where(below, hi, mid)
    return 0.5 * (lo + hi)


def _line_photos(
    segments: Sequence[PathSegment], triggers: TriggerPlan
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.float64], list[float]]:
    """Each photo's line (0..n-1 over the lines with photos), its distance along the line, and
    each such line's length."""
    lines = np.unique(triggers.segment_index)
    which = np.searchsorted(lines, triggers.segment_index)
    starts = np.array([segments[int(i)].start_enu_m for i in lines], dtype=np.float64)
    starts = starts.reshape(-1, 2)
    along_m = np.hypot(*(triggers.points_enu_m - starts[which]).T)
    return which, along_m, [segments[int(i)].length_m for i in lines]


def _times_s(
    which: npt.NDArray[np.int64],
    along_m: npt.NDArray[np.float64],
    lengths_m: Sequence[float],
    limits: Limits,
) -> npt.NDArray[np.float64]:
    """When the rest-to-rest flight of each photo's line passes the photo."""
    profiles = [rest_to_rest_profile(length, limits) for length in lengths_m]
    T = np.array([p.t_s_s for p in profiles])[which]
    s_th = np.array([p.s_th_m for p in profiles])[which]
    cruise_s = np.array([p.cruise_s for p in profiles])[which]
    length = np.array(lengths_m, dtype=np.float64)[which]
    whole = np.array([p.kind is ProfileKind.MIN_JERK for p in profiles])[which]
    v = limits.v_max_m_s
    s = np.clip(along_m, 0.0, length)
    # One minimum-jerk move over the whole line, or its halves over s_th around a cruise.
    d = np.where(whole, length, s_th)
    half_m = np.where(whole, length, s_th / 2.0)
    cruise_end_m = half_m + v * cruise_s
    with np.errstate(divide="ignore", invalid="ignore"):
        accelerating = T * _inverse_min_jerk(np.minimum(s, half_m) / d)
        cruising = T / 2.0 + (s - half_m) / v
        braking = cruise_s + T * _inverse_min_jerk(np.maximum(s - v * cruise_s, half_m) / d)
    times = np.where(s <= half_m, accelerating, np.where(s <= cruise_end_m, cruising, braking))
    return np.where(T > 0.0, times, 0.0)


def photo_gaps_s(
    segments: Sequence[PathSegment], triggers: TriggerPlan, limits: Limits
) -> npt.NDArray[np.float64]:
    """The time between each two consecutive photos of a line, every line flown rest to rest.

    Examples
    --------
    A 20 m line at a 10 m trigger distance has photos at 5 m and 15 m; flown at up to 5 m/s
    (3 m/s^2) they are 2.01 s apart, not 2 s: the vehicle is still accelerating at the first.

    >>> from ground_web.coverage.triggers import trigger_points
    >>> line = PathSegment("line", (0.0, 0.0), (20.0, 0.0), 20.0, None)
    >>> photo_gaps_s([line], trigger_points([line], 10.0), Limits(5.0, 3.0)).round(3).tolist()
    [2.011]
    """
    if triggers.count < 2:
        return np.zeros(0)
    which, along_m, lengths_m = _line_photos(segments, triggers)
    times = _times_s(which, along_m, lengths_m, limits)
    same_line = which[1:] == which[:-1]
    gaps: npt.NDArray[np.float64] = np.diff(times)[same_line]
    return gaps


def photo_speed_m_s(
    segments: Sequence[PathSegment],
    triggers: TriggerPlan,
    limits: Limits,
    min_interval_s: float | None,
) -> float:
    """The largest ``v_max`` (at most ``limits.v_max_m_s``) at which every two consecutive photos
    of a line are at least ``(1 + INTERVAL_MARGIN) * min_interval_s`` apart in time.

    A camera with no shortest interval (None) never lowers the speed. A slower ``v_max`` never
    brings two photos closer in time, so the answer is found by bisection.

    Examples
    --------
    A camera with a 1 s interval at a 9 m trigger distance: the survey allows 9 m/s, a photo
    a second; with the margin the line is flown at 8.18 m/s (9 m in 1.1 s). A camera with no
    shortest interval keeps the speed.

    >>> from ground_web.coverage.triggers import trigger_points
    >>> line = PathSegment("line", (0.0, 0.0), (100.0, 0.0), 100.0, None)
    >>> round(photo_speed_m_s([line], trigger_points([line], 9.0), Limits(9.0, 3.0), 1.0), 2)
    8.18
    >>> photo_speed_m_s([line], trigger_points([line], 9.0), Limits(9.0, 3.0), None)
    9.0
    """
    if min_interval_s is None:
        return limits.v_max_m_s
    if not min_interval_s > 0.0:
        raise ValueError(f"the camera's shortest interval must be > 0 s, got {min_interval_s!r}")
    needed_s = (1.0 + INTERVAL_MARGIN) * min_interval_s

    if triggers.count < 2:
        return limits.v_max_m_s
    which, along_m, lengths_m = _line_photos(segments, triggers)
    same_line = which[1:] == which[:-1]

    def fits(v_m_s: float) -> bool:
        times = _times_s(which, along_m, lengths_m, Limits(v_m_s, limits.a_max_m_s2))
        gaps = np.diff(times)[same_line]
        return gaps.size == 0 or float(gaps.min()) >= needed_s

    if fits(limits.v_max_m_s):
        return limits.v_max_m_s
    lo, hi = 0.0, limits.v_max_m_s
    for _ in range(_BISECTIONS):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if fits(mid) else (lo, mid)
    if lo <= 0.0:
        raise ValueError(
            f"no speed lets the camera take photos {needed_s:.2f} s apart on these lines"
        )
    return lo
