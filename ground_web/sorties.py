"""Battery sorties: split an ordered path where each part, flown from home and back, fits a pack.

Pure. A sortie takes off at home, flies to the first point of its segments, flies them in order,
flies home and lands; its energy (:class:`~ground_web.energy_plan.EnergyTable`) must be within
a budget (the pack less the reserve kept at every landing and a margin). Sorties break only
at turning points, never inside a segment, and the path is flown in its planned order.

The fewest sorties, exactly. Extending a sortie while it fits (greedy) is not always optimal
here: a sortie's cost includes the flight home from where it ends, so a longer sortie that ends
nearer home can fit where a shorter one does not. :func:`split_sorties` finds the minimum by
dynamic programming over the turning points (for each point, the fewest sorties that end
there), with the sums of segment energies as prefix sums, so a sortie's cost is O(1) and only
starts whose segments alone fit the budget are tried. Among splits with the fewest sorties it
takes the one with the fewest breaks that are not the end of a line (a sortie ends having
finished its line; the next one starts with the connection), then the one whose sorties end
latest (the earlier sorties as full as they can be, as a greedy split would make them).
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ground_web.energy_plan import EnergyTable, Spend
from shared.messages import SegmentKind

__all__ = ["Sortie", "SortieError", "sortie_between", "split_sorties"]

# Energies are compared with this slack, so that rounding never splits a plan that fits exactly.
_SLACK_WH = 1e-9


class SortieError(ValueError):
    """A segment cannot be flown on one pack, even as a sortie of its own."""


@dataclass(frozen=True, slots=True)
class Sortie:
    """One take-off to landing: segments ``first_segment`` to ``last_segment`` (inclusive).

    ``outbound`` is the take-off and the transit to the first segment, ``path`` the segments,
    ``inbound`` the flight home from the end of ``last_segment`` and the landing.
    """

    index: int
    first_segment: int
    last_segment: int
    outbound: Spend
    path: Spend
    inbound: Spend

    @property
    def total(self) -> Spend:
        """The whole sortie, take-off to landing."""
        return self.outbound + self.path + self.inbound


def sortie_between(table: EnergyTable, index: int, start: int, stop: int) -> Sortie:
    """Sortie ``index`` over segments ``start`` to ``stop - 1``, costed from ``table``.

    Examples
    --------
    >>> table = EnergyTable((Spend(4.0, 40.0), Spend(1.0, 5.0)), (Spend(1.0, 10.0),) * 3,
    ...                     (Spend(2.0, 20.0),) * 3, ("line", "connection"))
    >>> sortie_between(table, 0, 0, 2).total
    Spend(energy_wh=8.0, time_s=75.0)
    """
    path = Spend(0.0, 0.0)
    for spend in table.segments[start:stop]:
        path = path + spend
    return Sortie(index, start, stop - 1, table.outbound[start], path, table.inbound[stop])


def _stuck(table: EnergyTable, budget_wh: float, segment: int) -> SortieError:
    """The error for a path that no sortie can fly on from the start of ``segment``."""
    out, back = table.outbound[segment], table.inbound[segment + 1]
    energy_wh = table.segments[segment].energy_wh
    total_wh = out.energy_wh + energy_wh + back.energy_wh
    return SortieError(
        f"segment {segment} ({table.kinds[segment]}) cannot be flown on one battery: take-off"
        f" and transit {out.energy_wh:.1f} Wh + the segment {energy_wh:.1f} Wh + the flight"
        f" home and landing {back.energy_wh:.1f} Wh = {total_wh:.1f} Wh, more than the"
        f" {budget_wh:.1f} Wh a sortie may use (the pack less its reserve and margin); use a"
        " bigger battery, a lower reserve or a home nearer the field"
    )


def _preferred(kinds: Sequence[str]) -> np.ndarray:
    """Per turning point: whether a break there is the end of a line (the path's ends are)."""
    flags = np.ones(len(kinds) + 1, dtype=bool)
    flags[1:-1] = [kind == SegmentKind.LINE for kind in kinds[:-1]]
    return flags


def split_sorties(table: EnergyTable, budget_wh: float) -> tuple[Sortie, ...]:
    """The fewest sorties that fly the whole path in order, each within ``budget_wh``.

    One sortie when the path fits one pack; none for a path without segments. Raises
    :class:`SortieError` when no split flies the whole path, naming the segment it cannot get
    past (one that does not fit a pack even as a sortie of its own) and its energies.

    Examples
    --------
    >>> from ground_web.energy_plan import EnergyTable, Spend
    >>> table = EnergyTable(
    ...     segments=(Spend(4.0, 40.0), Spend(1.0, 5.0), Spend(4.0, 40.0)),
    ...     outbound=(Spend(1.0, 10.0),) * 4,
    ...     inbound=(Spend(1.0, 10.0),) * 4,
    ...     kinds=("line", "connection", "line"),
    ... )
    >>> [(s.first_segment, s.last_segment, s.total.energy_wh) for s in split_sorties(table, 11.0)]
    [(0, 2, 11.0)]
    >>> [(s.first_segment, s.last_segment, s.total.energy_wh) for s in split_sorties(table, 7.0)]
    [(0, 0, 6.0), (1, 2, 7.0)]
    >>> try:
    ...     split_sorties(table, 5.0)
    ... except SortieError as exc:
    ...     print(str(exc)[:69])
    segment 0 (line) cannot be flown on one battery: take-off and transit
    """
    n = len(table.segments)
    if n == 0:
        return ()
    out_wh = np.array([s.energy_wh for s in table.outbound])
    in_wh = np.array([s.energy_wh for s in table.inbound])
    prefix_wh = np.concatenate(([0.0], np.cumsum([s.energy_wh for s in table.segments])))
    limit_wh = budget_wh + _SLACK_WH
    if out_wh[0] + prefix_wh[n] + in_wh[n] <= limit_wh:
        return (sortie_between(table, 0, 0, n),)
    # key[k]: the best split of the segments before turning point k, as one integer: the
    # sorties count first, then the breaks that are not the end of a line.
    weight = n + 1
    penalty = np.where(_preferred(table.kinds), 0, 1)
    penalty[0] = 0
    unreachable = np.iinfo(np.int64).max // 2
    key = np.full(n + 1, unreachable, dtype=np.int64)
    key[0] = 0
    parent = np.zeros(n + 1, dtype=np.int64)
    for stop in range(1, n + 1):
        # Starts whose segments alone fit the budget; the prefix sums only grow.
        low = int(np.searchsorted(prefix_wh, prefix_wh[stop] - limit_wh, side="left"))
        starts = np.arange(low, stop)
        cost_wh = out_wh[starts] + (prefix_wh[stop] - prefix_wh[starts]) + in_wh[stop]
        fits = starts[(cost_wh <= limit_wh) & (key[starts] < unreachable)]
        if fits.size == 0:
            continue
        candidates = key[fits] + weight + penalty[fits]
        # Ties go to the latest start: the earlier sorties as full as they can be.
        best = len(fits) - 1 - int(np.argmin(candidates[::-1]))
        key[stop] = candidates[best]
        parent[stop] = fits[best]
    if key[n] >= unreachable:
        # No sortie from the furthest point sorties can end at gets past the next segment: that
        # segment does not fit a pack on its own either (else its sortie would).
        raise _stuck(table, budget_wh, int(np.flatnonzero(key < unreachable)[-1]))
    bounds = [n]
    while bounds[-1] > 0:
        bounds.append(int(parent[bounds[-1]]))
    bounds.reverse()
    return tuple(
        sortie_between(table, i, start, stop)
        for i, (start, stop) in enumerate(itertools.pairwise(bounds))
    )
