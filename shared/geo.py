"""Geodesy and frames: the only module that calls pyproj or converts between ENU and NED.

A :class:`LocalFrame` is an azimuthal equidistant projection on the WGS84 ellipsoid centred on an
origin point. It is the same kind of projection PX4 uses for its local position, so a plan made on
the ground in this frame and the vehicle's local NED frame agree when they share an origin. A
projection centred on the field has none of the troubles of a fixed grid: no UTM zone edges, no
antimeridian cut (longitudes are unwrapped around the origin), no hemisphere switch.

Conventions: ENU is (east, north, up) metres, used on the ground side; NED is (north, east, down)
metres, used on the vehicle side. Compass bearings are degrees clockwise from north.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
from pyproj import Geod, Transformer
from pyproj.enums import TransformDirection

FloatArray = npt.NDArray[np.float64]

__all__ = [
    "FloatArray",
    "GeoError",
    "GeoPoint",
    "LocalFrame",
    "bearing_deg_from_enu",
    "enu_from_bearing_deg",
    "enu_to_ned",
    "geodesic_area_m2",
    "geodesic_distance_m",
    "ned_to_enu",
    "unwrap_lon_deg",
]


class GeoError(ValueError):
    """A coordinate is out of range or not a finite number."""


@dataclass(frozen=True, slots=True)
class GeoPoint:
    """A WGS84 position.

    Examples
    --------
    >>> GeoPoint(52.0, 5.0).alt_m
    0.0
    """

    lat_deg: float
    lon_deg: float
    alt_m: float = 0.0

    def __post_init__(self) -> None:
        for name in ("lat_deg", "lon_deg", "alt_m"):
            value = getattr(self, name)
            if not math.isfinite(value):
                raise GeoError(f"{name} must be a finite number, got {value!r}")
        if not -90.0 <= self.lat_deg <= 90.0:
            raise GeoError(f"latitude {self.lat_deg} is outside [-90, 90]")
        if not -180.0 <= self.lon_deg <= 180.0:
            raise GeoError(f"longitude {self.lon_deg} is outside [-180, 180]")


def unwrap_lon_deg(lon_deg: npt.ArrayLike, reference_lon_deg: float) -> FloatArray:
    """Shift longitudes by multiples of 360 so that each lies within 180 of the reference.

    Examples
    --------
    >>> unwrap_lon_deg([-179.999], 179.999).round(3).tolist()
    [180.001]
    """
    lon = np.asarray(lon_deg, dtype=np.float64)
    return reference_lon_deg + (lon - reference_lon_deg + 180.0) % 360.0 - 180.0


def _wrap_lon_deg(lon_deg: FloatArray) -> FloatArray:
    return (lon_deg + 180.0) % 360.0 - 180.0


@dataclass(frozen=True)
class LocalFrame:
    """A metric frame tangent to the ellipsoid at ``origin``; build once per fence or vehicle.

    Examples
    --------
    >>> frame = LocalFrame(GeoPoint(52.0, 5.0))
    >>> east_m, north_m = frame.to_enu([52.0], [5.0])
    >>> float(abs(east_m[0])) < 1e-9 and float(abs(north_m[0])) < 1e-9
    True
    """

    origin: GeoPoint
    _transformer: Transformer = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        # A PROJ pipeline from geographic degrees (lon, lat order) to the projection is built in
        # microseconds; resolving the same thing through CRS objects costs tens of milliseconds
        # per frame, and a frame is built for every fence, plan and mission.
        pipeline = (
            "+proj=pipeline +step +proj=unitconvert +xy_in=deg +xy_out=rad "
            f"+step +proj=aeqd +lat_0={self.origin.lat_deg!r} +lon_0={self.origin.lon_deg!r} "
            "+x_0=0 +y_0=0 +ellps=WGS84"
        )
        object.__setattr__(self, "_transformer", Transformer.from_pipeline(pipeline))

    @classmethod
    def centred_on(cls, points: Iterable[GeoPoint]) -> LocalFrame:
        """A frame whose origin is the centre of the points' bounding box (antimeridian-safe).

        Examples
        --------
        >>> frame = LocalFrame.centred_on([GeoPoint(0.0, 179.999), GeoPoint(0.001, -179.999)])
        >>> abs(frame.origin.lon_deg) > 179.99
        True
        """
        pts = list(points)
        if not pts:
            raise GeoError("a local frame needs at least one point")
        ref = pts[0].lon_deg
        lons = unwrap_lon_deg([p.lon_deg for p in pts], ref)
        lats = np.array([p.lat_deg for p in pts])
        lon_c = float(_wrap_lon_deg(np.array([(lons.min() + lons.max()) / 2.0]))[0])
        lat_c = float((lats.min() + lats.max()) / 2.0)
        return cls(GeoPoint(lat_c, lon_c, 0.0))

    def to_enu(
        self, lat_deg: npt.ArrayLike, lon_deg: npt.ArrayLike
    ) -> tuple[FloatArray, FloatArray]:
        """Project WGS84 latitudes and longitudes to (east_m, north_m) arrays."""
        lat = np.asarray(lat_deg, dtype=np.float64)
        lon = unwrap_lon_deg(lon_deg, self.origin.lon_deg)
        if lat.size and (not np.all(np.isfinite(lat)) or not np.all(np.isfinite(lon))):
            raise GeoError("coordinates must be finite numbers")
        east, north = self._transformer.transform(lon, lat)
        return np.asarray(east, dtype=np.float64), np.asarray(north, dtype=np.float64)

    def to_geo(
        self, east_m: npt.ArrayLike, north_m: npt.ArrayLike
    ) -> tuple[FloatArray, FloatArray]:
        """Inverse of :meth:`to_enu`: (lat_deg, lon_deg) arrays, longitudes in [-180, 180)."""
        lon, lat = self._transformer.transform(
            np.asarray(east_m, dtype=np.float64),
            np.asarray(north_m, dtype=np.float64),
            direction=TransformDirection.INVERSE,
        )
        return np.asarray(lat, dtype=np.float64), _wrap_lon_deg(np.asarray(lon, dtype=np.float64))

    def point_to_enu(self, point: GeoPoint) -> tuple[float, float, float]:
        """One point to (east_m, north_m, up_m); up is relative to the origin's altitude."""
        east, north = self.to_enu([point.lat_deg], [point.lon_deg])
        return float(east[0]), float(north[0]), point.alt_m - self.origin.alt_m

    def point_from_enu(self, east_m: float, north_m: float, up_m: float = 0.0) -> GeoPoint:
        """One (east_m, north_m, up_m) to a :class:`GeoPoint`."""
        lat, lon = self.to_geo([east_m], [north_m])
        return GeoPoint(float(lat[0]), float(lon[0]), self.origin.alt_m + up_m)

    def point_to_ned(self, point: GeoPoint) -> tuple[float, float, float]:
        """One point to (north_m, east_m, down_m) in this frame."""
        return enu_to_ned(self.point_to_enu(point))

    def point_from_ned(self, north_m: float, east_m: float, down_m: float = 0.0) -> GeoPoint:
        """One (north_m, east_m, down_m) to a :class:`GeoPoint`."""
        return self.point_from_enu(east_m, north_m, -down_m)


def enu_to_ned(vector_enu: Sequence[float]) -> tuple[float, float, float]:
    """Swap a 3-vector from (east, north, up) to (north, east, down).

    Examples
    --------
    >>> enu_to_ned((1.0, 2.0, 3.0))
    (2.0, 1.0, -3.0)
    """
    east, north, up = vector_enu
    return float(north), float(east), float(-up)


def ned_to_enu(vector_ned: Sequence[float]) -> tuple[float, float, float]:
    """Swap a 3-vector from (north, east, down) to (east, north, up).

    Examples
    --------
    >>> ned_to_enu((2.0, 1.0, -3.0))
    (1.0, 2.0, 3.0)
    """
    north, east, down = vector_ned
    return float(east), float(north), float(-down)


def enu_from_bearing_deg(bearing_deg: float) -> tuple[float, float]:
    """Unit (east, north) vector of a compass bearing (degrees clockwise from north).

    Examples
    --------
    >>> [round(c, 12) for c in enu_from_bearing_deg(90.0)]
    [1.0, 0.0]
    """
    rad = math.radians(bearing_deg)
    return math.sin(rad), math.cos(rad)


def bearing_deg_from_enu(east: float, north: float) -> float:
    """Compass bearing in [0, 360) of an (east, north) vector.

    Examples
    --------
    >>> bearing_deg_from_enu(-1.0, 1.0)
    315.0
    """
    if east == 0.0 and north == 0.0:
        raise GeoError("a zero vector has no bearing")
    bearing = math.degrees(math.atan2(east, north)) % 360.0
    return 0.0 if bearing >= 360.0 else bearing  # a tiny negative angle rounds up to 360.0


_WGS84_GEOD = Geod(ellps="WGS84")


def geodesic_area_m2(lat_deg: npt.ArrayLike, lon_deg: npt.ArrayLike) -> float:
    """Area in square metres enclosed by a ring of WGS84 points, on the ellipsoid (unsigned).

    The ring may be open or closed; longitudes are unwrapped around the first point so a ring that
    crosses the antimeridian keeps its small area.

    Examples
    --------
    >>> # one arc-minute square at the equator: about 1855 m x 1843 m
    >>> round(geodesic_area_m2([0.0, 0.0, 1 / 60, 1 / 60], [0.0, 1 / 60, 1 / 60, 0.0]) / 1e6, 3)
    3.419
    """
    lat = np.asarray(lat_deg, dtype=np.float64)
    if lat.size < 3:
        return 0.0
    lon = unwrap_lon_deg(lon_deg, float(np.asarray(lon_deg, dtype=np.float64).flat[0]))
    if not np.all(np.isfinite(lat)) or not np.all(np.isfinite(lon)):
        raise GeoError("coordinates must be finite numbers")
    area_m2, _perimeter_m = _WGS84_GEOD.polygon_area_perimeter(lon, lat)
    return abs(float(area_m2))


def geodesic_distance_m(a: GeoPoint, b: GeoPoint) -> float:
    """Distance in metres between two WGS84 points along the ellipsoid.

    Examples
    --------
    >>> round(geodesic_distance_m(GeoPoint(0.0, 0.0), GeoPoint(0.0, 1.0)) / 1000, 3)
    111.319
    """
    _fwd, _back, distance_m = _WGS84_GEOD.inv(a.lon_deg, a.lat_deg, b.lon_deg, b.lat_deg)
    return float(distance_m)
