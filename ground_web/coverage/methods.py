"""The two planning methods, chosen once per plan: the paper's Section 3 and the default.

A method says how many lines a field gets, where their pieces lie, in what order they are
flown and whether connections are routed inside the field; the planner and the direction
search ask the method instead of branching on the mode (as Fields2Cover passes its objective
and route planner in).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np

from .lines import FloatArray, LineFamily
from .model import CoverageParams
from .order import Visit, blocks_of, order_blocks, paper_order
from .paper import paper_pieces
from .pieces import END_REACH, Pieces, min_line_m
from .placement import Placement
from .swaths import FieldGeometry

__all__ = ["DEFAULT", "PAPER", "Method", "method_of"]

Start = tuple[float, float] | None


def _default_order(pieces: Pieces, start_tq: Start) -> list[Visit]:
    return order_blocks(pieces, blocks_of(pieces, pieces.family.spacing_m), start_tq)


def _paper_lengths(raw_m: FloatArray, family: LineFamily, width_m: float) -> FloatArray:
    lengths = raw_m - family.spacing_m
    result: FloatArray = lengths[lengths > 0.0]
    return result


def _default_lengths(raw_m: FloatArray, family: LineFamily, width_m: float) -> FloatArray:
    # As the default planner ends lines: about half a width short of a square fence at each
    # end, and pieces too short to keep clear of the fence dropped.
    keep = raw_m >= (2 * END_REACH + 0.1) * family.spacing_m
    result: FloatArray = np.maximum(raw_m[keep] - width_m, min_line_m(family.spacing_m))
    return result


@dataclass(frozen=True)
class Method:
    """How one planning method lays out and flies the lines.

    ``line_rule`` counts the lines across the field (:func:`.lines.line_family`);
    ``place(geom, width_m, placement)`` places them (the paper's method has its own
    placement and ignores ``placement``); ``order(pieces, start_tq)`` sequences them;
    ``routed`` says whether connections stay inside the field; ``line_lengths(raw, family,
    width_m)`` estimates flown line lengths from the fence's chord lengths, for ranking
    directions without planning each; ``aims_for_coverage`` says whether a plan short of
    :data:`.model.COVERAGE_TARGET` is warned about (the paper's method makes no such promise).

    Examples
    --------
    >>> from .model import Direction
    >>> method_of(CoverageParams(4.0, Direction.auto(), mode="paper")).routed
    False
    >>> method_of(CoverageParams(4.0, Direction.auto())).line_rule
    'ceil'
    """

    line_rule: Literal["paper", "ceil"]
    routed: bool
    place: Callable[[FieldGeometry, float, Placement], Pieces]
    order: Callable[[Pieces, Start], list[Visit]]
    line_lengths: Callable[[FloatArray, LineFamily, float], FloatArray]
    aims_for_coverage: bool


PAPER = Method(
    line_rule="paper",
    routed=False,
    place=lambda geom, width_m, _placement: paper_pieces(geom, width_m),
    order=paper_order,
    line_lengths=_paper_lengths,
    aims_for_coverage=False,
)
"""The paper's Section 3 as written: its line count, pieces and order, straight hops."""

DEFAULT = Method(
    line_rule="ceil",
    routed=True,
    place=lambda geom, width_m, placement: placement(geom, width_m),
    order=_default_order,
    line_lengths=_default_lengths,
    aims_for_coverage=True,
)
"""The default: placement strategies, block order, connections routed inside the field."""


def method_of(params: CoverageParams) -> Method:
    """The method ``params.mode`` names (checked by :class:`.model.CoverageParams`)."""
    return PAPER if params.mode == "paper" else DEFAULT
