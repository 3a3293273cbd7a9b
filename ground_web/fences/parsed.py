"""What every importer returns, and the small functions the importers share."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from .model import FenceError, RawPolygon, RawRing

__all__ = ["Parsed", "feature_name", "to_float"]

# Property keys that carry a feature's name, in the order they are tried.
_NAME_KEYS = ("name", "Name", "NAME", "title", "Title", "label", "designator", "id", "ID")


@dataclass
class Parsed:
    """Polygons found in one file, plus what was seen but is not a polygon."""

    source_format: str
    polygons: list[RawPolygon] = field(default_factory=list)
    # Human descriptions of non-polygon geometries, e.g. "LineString (feature #2 'track')".
    not_polygons: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)


def feature_name(properties: Mapping[str, Any] | None, fallback: object = None) -> str | None:
    """The first non-empty name-like property, else ``fallback`` as text, else None.

    Examples
    --------
    >>> feature_name({"Name": "North", "id": 7})
    'North'
    >>> feature_name({}, 12)
    '12'
    """
    for key in _NAME_KEYS:
        value = (properties or {}).get(key)
        if isinstance(value, str | int) and not isinstance(value, bool) and str(value).strip():
            return str(value).strip()
    if fallback is not None and str(fallback).strip():
        return str(fallback).strip()
    return None


def to_float(value: object, where: str) -> float:
    """A coordinate as float; text is accepted, booleans and other types are refused.

    Examples
    --------
    >>> to_float("52.5", "here")
    52.5
    >>> to_float(True, "vertex 1")
    Traceback (most recent call last):
    ...
    ground_web.fences.model.FenceError: vertex 1: expected a number, got True
    """
    if isinstance(value, bool) or not isinstance(value, int | float | str):
        raise FenceError(f"{where}: expected a number, got {value!r}")
    try:
        return float(value)  # NaN and inf pass here; validation reports them with their ring
    except ValueError:
        raise FenceError(f"{where}: expected a number, got {value!r}") from None


def parse_ring(value: object, where: str, *, lon_first: bool) -> RawRing:
    """A list of vertices as (lat, lon) pairs; ``lon_first`` for ``[lon, lat]`` (GeoJSON) order.

    Extra members of a vertex (an altitude) are ignored.

    Examples
    --------
    >>> parse_ring([[5.0, 52.0, 3.0], [5.1, 52.0]], "ring", lon_first=True)
    [(52.0, 5.0), (52.0, 5.1)]
    >>> parse_ring([[52]], "plan", lon_first=False)
    Traceback (most recent call last):
    ...
    ground_web.fences.model.FenceError: plan, vertex 1 of 1: expected a [lat, lon] vertex, got [52]
    """
    order = "[lon, lat]" if lon_first else "[lat, lon]"
    if not isinstance(value, list):
        raise FenceError(f"{where}: expected a list of {order} vertices, got {value!r:.60}")
    lat_index, lon_index = (1, 0) if lon_first else (0, 1)
    ring: RawRing = []
    for i, vertex in enumerate(value, start=1):
        at = f"{where}, vertex {i} of {len(value)}"
        if not isinstance(vertex, list) or len(vertex) < 2:
            raise FenceError(f"{at}: expected a {order} vertex, got {vertex!r:.60}")
        ring.append((to_float(vertex[lat_index], at), to_float(vertex[lon_index], at)))
    return ring
