"""Golden-section search: the bracket around the minimum of a function of one variable."""

from __future__ import annotations

import math
import operator
from collections.abc import Callable

__all__ = ["golden_section"]

_RATIO = (math.sqrt(5.0) - 1.0) / 2.0


def golden_section(
    f: Callable[[float], float],
    lo: float,
    hi: float,
    steps: int,
    left_better: Callable[[float, float], bool] = operator.lt,
) -> tuple[float, float]:
    """Narrow ``[lo, hi]`` around the minimum of a unimodal ``f`` in ``steps`` evaluations.

    Each step keeps the side of the better inner probe; ``left_better(f_left, f_right)`` says
    when the left probe wins (by default: its value is smaller). ``f`` is evaluated twice
    before the first step and once per step, so a caller can keep the best probe it has seen.

    Examples
    --------
    >>> lo, hi = golden_section(lambda x: (x - 1.0) ** 2, 0.0, 3.0, 40)
    >>> round(lo, 6), round(hi, 6)
    (1.0, 1.0)
    """
    left, right = hi - _RATIO * (hi - lo), lo + _RATIO * (hi - lo)
    f_left, f_right = f(left), f(right)
    for _ in range(steps):
        if left_better(f_left, f_right):
            hi, right, f_right = right, left, f_left
            left = hi - _RATIO * (hi - lo)
            f_left = f(left)
        else:
            lo, left, f_left = left, right, f_right
            right = lo + _RATIO * (hi - lo)
            f_right = f(right)
    return lo, hi
