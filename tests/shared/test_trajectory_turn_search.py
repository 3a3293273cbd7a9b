"""The turn search's cubic solver: every real root, for any finite coefficients."""

from __future__ import annotations

import math
import sys

import numpy as np
from hypothesis import example, given
from hypothesis import strategies as st

from shared.trajectory.turn_search import cubic_roots

# Physical sizes (speeds, accelerations and jerks in SI units), or none. Far smaller
# coefficients are the regression example's business: numpy's own roots lose them.
_COEFFICIENT = st.just(0.0) | st.floats(1e-9, 1e6) | st.floats(-1e6, -1e-9)


def test_the_roots_of_a_cubic_with_three_known_roots() -> None:
    # (t - 1)(t - 2)(t + 3) = t^3 - 7 t + 6
    assert sorted(round(r, 12) for r in cubic_roots(1.0, 0.0, -7.0, 6.0)) == [-3.0, 1.0, 2.0]


@given(
    c3=st.floats(1e-3, 1e6) | st.floats(-1e6, -1e-3),
    c2=_COEFFICIENT,
    c1=_COEFFICIENT,
    c0=_COEFFICIENT,
)
# A linear coefficient so small that p r underflows to zero (a turn with almost no jerk
# across): once a ZeroDivisionError.
@example(c3=87.78125, c2=0.0, c1=-1.2327e-237, c0=0.0)
def test_every_real_root_is_found(c3: float, c2: float, c1: float, c0: float) -> None:
    roots = cubic_roots(c3, c2, c1, c0)
    assert roots and all(math.isfinite(r) for r in roots)
    b, c, d = c2 / c3, c1 / c3, c0 / c3
    size = max(abs(b), math.sqrt(abs(c)), abs(d) ** (1.0 / 3.0))  # of the largest root
    # A simple root is found to 1e-6; where roots (nearly) coincide no solver can place them
    # closer than about sqrt(eps) times the roots' size.
    near_double = math.sqrt(sys.float_info.epsilon) * size
    for exact in np.roots([c3, c2, c1, c0]):
        if exact.imag != 0.0:
            continue  # a complex pair (or a double root split into one): nothing to find
        miss = min(abs(r - exact.real) for r in roots)
        assert miss <= max(1e-6 * max(1.0, abs(exact.real)), 4.0 * near_double), (roots, exact)
