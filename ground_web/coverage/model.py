"""Values in and out of the coverage planner (ENU metres, compass bearings in degrees)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum
from typing import Literal

from shapely.geometry.base import BaseGeometry

from shared.geo import bearing_deg_from_enu, enu_from_bearing_deg
from shared.messages import SegmentKind

from .errors import CoverageError

__all__ = [
    "COVERAGE_TARGET",
    "CoverageMode",
    "CoverageParams",
    "CoveragePlan",
    "Direction",
    "DirectionKind",
    "PathSegment",
    "PlanMetrics",
    "SegmentKind",
]

# The planning methods (:mod:`.methods`), by the name a request gives.
CoverageMode = Literal["default", "paper"]

# The square-footprint coverage a default-mode plan aims for (and ``auto`` ranks directions by).
COVERAGE_TARGET = 0.99

# Beyond this many parallel lines the request is almost certainly a unit slip (cm for m).
MAX_LINES = 20_000


def _finite(name: str, value: float) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise CoverageError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(number):
        raise CoverageError(f"{name} must be a finite number, got {value!r}")
    return number


def clean_bearing_deg(bearing_deg: float) -> float:
    """A bearing in [0, 360) without the last-digit noise of a trip through sin and cos.

    Examples
    --------
    >>> clean_bearing_deg(29.999999999999996), clean_bearing_deg(359.9999999999999)
    (30.0, 0.0)
    """
    return round(bearing_deg, 9) % 360.0 + 0.0


class DirectionKind(StrEnum):
    """How the flight direction was given."""

    BEARING = "bearing"
    VECTOR = "vector"
    AUTO = "auto"


@dataclass(frozen=True)
class Direction:
    """The direction of the parallel lines: a compass bearing, the paper's vector w, or auto.

    Use the constructors :meth:`bearing`, :meth:`vector` and :meth:`auto`. A vector is in ENU
    (east, north); its length matters in the paper's Eq. 3 only through ``|w|``, which cancels.

    Examples
    --------
    >>> Direction.bearing(90.0).unit_enu()
    (1.0, 0.0)
    >>> Direction.vector(-1.0, 1.0).bearing_deg()
    315.0
    >>> Direction.auto().kind.value
    'auto'
    """

    kind: DirectionKind
    x: float = 0.0
    y: float = 0.0

    @classmethod
    def bearing(cls, bearing_deg: float) -> Direction:
        """Lines along a compass bearing (degrees clockwise from north)."""
        b = _finite("bearing_deg", bearing_deg) % 360.0
        east, north = enu_from_bearing_deg(b)
        return cls(DirectionKind.BEARING, east, north)

    @classmethod
    def vector(cls, x: float, y: float) -> Direction:
        """Lines along the paper's w = (x_w, y_w) in ENU (east, north)."""
        xf, yf = _finite("direction x", x), _finite("direction y", y)
        if math.hypot(xf, yf) < 1e-12:
            raise CoverageError(f"direction vector ({x!r}, {y!r}) has zero length")
        return cls(DirectionKind.VECTOR, xf, yf)

    @classmethod
    def auto(cls) -> Direction:
        """Let the planner choose the direction with the least predicted flight time."""
        return cls(DirectionKind.AUTO)

    def unit_enu(self) -> tuple[float, float]:
        """Unit (east, north) vector; not defined for ``auto``."""
        if self.kind is DirectionKind.AUTO:
            raise CoverageError("an auto direction has no vector until the planner picks one")
        norm = math.hypot(self.x, self.y)
        return (round(self.x / norm, 15) + 0.0, round(self.y / norm, 15) + 0.0)

    def bearing_deg(self) -> float:
        """Compass bearing in [0, 360) of the direction."""
        return clean_bearing_deg(bearing_deg_from_enu(*self.unit_enu()))


@dataclass(frozen=True)
class CoverageParams:
    """Planner inputs besides the field.

    Parameters
    ----------
    width_m
        Working width d_r: the sensor footprint's width across the line. Line spacing never
        exceeds it.
    direction
        Line direction (see :class:`Direction`).
    margin_m
        Inward clearance from the fence and around holes: no turning point or path comes closer.
    mode
        ``"paper"``: the paper's Section 3 exactly (Eq. 1-5 with the corrections, straight
        connections); ``"default"``: every line piece, no zig-zag, connections inside the field.
    start_enu_m
        The UAV's position; the plan starts at the line end nearest to it.
    v_max_m_s, a_max_m_s2
        Limits for the predicted flight time (both or neither).
    headland_passes
        Laps along the fence and around holes, at the working width, flown before the lines;
        the lines then cover the area inside them (default mode only).
    covered_enu
        Ground covered already (a change in flight): only what is left is planned
        (:mod:`.remainder`), and the coverage fractions count both.
    sliver_fraction
        With ``covered_enu``: uncovered strips thinner than this share of the width are not
        chased.
    stop_free
        Rank the directions of ``auto`` by a stop-free flight's time (lines at cruise, a
        velocity reversal per turn) instead of the rest-to-rest profile's.

    Examples
    --------
    >>> CoverageParams(4.0, Direction.bearing(0.0)).mode
    'default'
    """

    width_m: float
    direction: Direction
    margin_m: float = 0.0
    mode: CoverageMode = "default"
    start_enu_m: tuple[float, float] | None = None
    v_max_m_s: float | None = None
    a_max_m_s2: float | None = None
    headland_passes: int = 0
    covered_enu: BaseGeometry | None = None
    sliver_fraction: float = 0.25
    stop_free: bool = False

    def __post_init__(self) -> None:
        if _finite("width_m", self.width_m) <= 0.0:
            raise CoverageError(f"width_m must be positive, got {self.width_m!r}")
        if _finite("margin_m", self.margin_m) < 0.0:
            raise CoverageError(f"margin_m must be zero or positive, got {self.margin_m!r}")
        if not isinstance(self.direction, Direction):
            raise CoverageError(f"direction must be a Direction, got {self.direction!r}")
        if self.mode not in ("default", "paper"):
            raise CoverageError(f"mode must be 'default' or 'paper', got {self.mode!r}")
        if self.mode == "paper" and self.margin_m > 0.0:
            raise CoverageError(
                f"margin_m={self.margin_m!r}: the paper's method has no margin; use mode 'default'"
            )
        if self.start_enu_m is not None:
            if len(self.start_enu_m) != 2:
                raise CoverageError(f"start_enu_m must be (east, north), got {self.start_enu_m!r}")
            _finite("start east_m", self.start_enu_m[0])
            _finite("start north_m", self.start_enu_m[1])
        passes = self.headland_passes
        if isinstance(passes, bool) or not isinstance(passes, int) or not 0 <= passes <= 20:
            raise CoverageError(
                f"headland_passes must be a whole number from 0 to 20, got {passes!r}"
            )
        if self.mode == "paper" and passes:
            raise CoverageError(
                f"headland_passes={passes!r}: the paper's method has no headland; use mode "
                "'default'"
            )
        if (self.v_max_m_s is None) != (self.a_max_m_s2 is None):
            raise CoverageError(
                "give both v_max_m_s and a_max_m_s2 or neither, got "
                f"v_max_m_s={self.v_max_m_s!r}, a_max_m_s2={self.a_max_m_s2!r}"
            )
        for name in ("v_max_m_s", "a_max_m_s2"):
            value = getattr(self, name)
            if value is not None and _finite(name, value) <= 0.0:
                raise CoverageError(f"{name} must be positive, got {value!r}")
        if self.covered_enu is not None and not isinstance(self.covered_enu, BaseGeometry):
            raise CoverageError(f"covered_enu must be a shapely geometry, got {self.covered_enu!r}")
        if not 0.0 <= _finite("sliver_fraction", self.sliver_fraction) < 1.0:
            raise CoverageError(
                f"sliver_fraction must be from 0 to less than 1, got {self.sliver_fraction!r}"
            )

    @property
    def has_limits(self) -> bool:
        """Whether a flight time can be predicted."""
        return self.v_max_m_s is not None and self.a_max_m_s2 is not None


@dataclass(frozen=True)
class PathSegment:
    """One straight piece of the flight path between consecutive turning points.

    Examples
    --------
    >>> PathSegment("line", (0.0, 0.0), (3.0, 4.0), 5.0, None).length_m
    5.0
    """

    kind: SegmentKind
    start_enu_m: tuple[float, float]
    end_enu_m: tuple[float, float]
    length_m: float
    duration_s: float | None


@dataclass(frozen=True)
class PlanMetrics:
    """Figures of a plan.

    ``lines`` counts the line segments flown (one per clipped piece of a parallel line).
    ``coverage_fraction`` models the sensor footprint as a ``d x d`` square centred on the UAV,
    aligned with the line, swept along each line segment: a ``d``-wide swath extended by ``d/2``
    beyond both line ends (what the paper's half-spacing shortening assumes).
    ``coverage_fraction_swath`` uses a flat-ended ``d``-wide swath over the line segment only.
    Both are areas of the union of footprints intersected with the field (holes excluded),
    divided by the field's area; connections are not counted. ``flight_time_s`` sums rest-to-rest
    durations of all segments (the UAV stops at every turning point); ``rate_ha_h`` is the field
    area over that time.
    """

    lines: int
    segments: int
    line_length_m: float
    connection_length_m: float
    area_ha: float
    coverage_fraction: float
    coverage_fraction_swath: float
    flight_time_s: float | None
    rate_ha_h: float | None


@dataclass(frozen=True)
class CoveragePlan:
    """Ordered turning points (ENU metres) and the segments between them.

    ``segments[i]`` runs from ``turning_points_enu_m[i]`` to ``turning_points_enu_m[i + 1]``.
    ``direction_bearing_deg`` is the bearing of the line direction in [0, 360);
    ``spacing_m`` the distance between neighbouring parallel lines (<= the working width).
    ``warnings`` says where the plan could not do all that was asked (e.g. keep the margin
    on a connection across a neck of the field narrower than twice the margin).
    """

    turning_points_enu_m: tuple[tuple[float, float], ...]
    segments: tuple[PathSegment, ...]
    metrics: PlanMetrics
    direction_bearing_deg: float
    spacing_m: float
    warnings: tuple[str, ...] = ()
