"""Predicted segment durations: rest to rest, as the vehicle flies every segment.

Exact durations come from :mod:`shared.trajectory` (the profile the vehicle flies). The
vectorised :func:`estimate_durations_s` is the paper's piecewise profile (Eq. 15-23) in closed
form, cheap enough to rank many candidate directions.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from shared.trajectory import Limits, rest_to_rest_duration_s, threshold_length_m
from shared.trajectory.minjerk import ACCEL_PEAK_FACTOR

__all__ = ["durations_s", "estimate_durations_s", "estimate_stop_free_s"]

FloatArray = npt.NDArray[np.float64]


def durations_s(lengths_m: Sequence[float], v_max_m_s: float, a_max_m_s2: float) -> list[float]:
    """Rest-to-rest durations of segments, from the profile the vehicle flies.

    Examples
    --------
    >>> [round(t, 2) for t in durations_s([51.57, 24 / 7], 8.0, 3.0)]
    [10.28, 2.57]
    """
    limits = Limits(v_max_m_s, a_max_m_s2)
    return [rest_to_rest_duration_s(length, limits) for length in lengths_m]


def estimate_durations_s(lengths_m: FloatArray, v_max_m_s: float, a_max_m_s2: float) -> FloatArray:
    """Durations of the paper's piecewise rest-to-rest profile for many lengths at once.

    Examples
    --------
    >>> estimate_durations_s(np.array([50.0]), 10.0, 5.0).round(3).tolist()
    [7.874]
    """
    lengths = np.maximum(np.asarray(lengths_m, dtype=np.float64), 0.0)
    s_th = threshold_length_m(Limits(v_max_m_s, a_max_m_s2))
    short = np.sqrt(ACCEL_PEAK_FACTOR * np.minimum(lengths, s_th) / a_max_m_s2)
    return short + np.maximum(lengths - s_th, 0.0) / v_max_m_s


def estimate_stop_free_s(
    lengths_m: FloatArray, is_line: npt.NDArray[np.bool_], v_max_m_s: float, a_max_m_s2: float
) -> float:
    """A stop-free flight's time, for ranking directions: lines at cruise, and a connection as a
    velocity reversal (``2 v / a``) or, when longer than a turn, flown at cruise after one.

    Examples
    --------
    Six 51 m lines and five 4 m connections at 8 m/s and 3 m/s^2 (the paper's field): the
    velocity-reversal bound.

    >>> lengths = np.array([51.0, 4.0] * 5 + [51.0])
    >>> round(estimate_stop_free_s(lengths, lengths > 10.0, 8.0, 3.0), 1)
    64.9
    """
    lengths = np.maximum(np.asarray(lengths_m, dtype=np.float64), 0.0)
    line = np.asarray(is_line, dtype=bool)
    v, a = v_max_m_s, a_max_m_s2
    reversal_s = 2.0 * v / a
    links = lengths[~line]
    link_s = np.maximum(reversal_s, links / v + v / a)
    return float(lengths[line].sum() / v + link_s.sum())
