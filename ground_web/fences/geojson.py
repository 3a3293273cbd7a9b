"""GeoJSON (RFC 7946, and the 2008 draft's ``crs`` member): Polygon, MultiPolygon, Feature,
FeatureCollection and GeometryCollection, with holes. Positions are [lon, lat, (alt)].
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from .model import FenceError, RawPolygon, RawRing
from .parsed import Parsed, feature_name, parse_ring
from .text import quoted

__all__ = ["parse_geojson"]

_MAX_NESTING = 8  # RFC 7946 discourages nested GeometryCollections; bound the recursion
_NON_POLYGONS = {"Point", "MultiPoint", "LineString", "MultiLineString"}
# Names the 2008 draft used for plain WGS84 longitude/latitude.
_WGS84_CRS_NAMES = {
    "urn:ogc:def:crs:ogc:1.3:crs84",
    "urn:ogc:def:crs:epsg::4326",
    "epsg:4326",
    "crs84",
}


def _ring(value: object, where: str) -> RawRing:
    return parse_ring(value, where, lon_first=True)


def _polygon(
    coords: object, name: str | None, where: str, properties: Mapping[str, Any]
) -> RawPolygon:
    if not isinstance(coords, list) or not coords:
        raise FenceError(f"{where}: the Polygon has no rings (empty coordinates)")
    exterior = _ring(coords[0], f"{where}, exterior")
    holes = [_ring(h, f"{where}, hole {k}") for k, h in enumerate(coords[1:], start=1)]
    return RawPolygon(name=name, exterior=exterior, holes=holes, where=where, properties=properties)


def _check_crs(obj: Mapping[str, Any], where: str) -> None:
    crs = obj.get("crs")
    if not isinstance(crs, Mapping):
        return
    props = crs.get("properties")
    name = props.get("name") if isinstance(props, Mapping) else None
    if isinstance(name, str) and name.strip().lower() not in _WGS84_CRS_NAMES:
        raise FenceError(
            f"{where}: coordinates are in CRS {name!r}; export the fence in WGS84 "
            "longitude/latitude (EPSG:4326), as RFC 7946 requires"
        )


def _geometry(
    geometry: object,
    name: str | None,
    where: str,
    properties: Mapping[str, Any],
    out: Parsed,
    *,
    depth: int = 0,
) -> None:
    if geometry is None:
        out.not_polygons.append(f"no geometry ({where})")
        return
    if not isinstance(geometry, Mapping):
        raise FenceError(f"{where}: geometry must be an object, got {geometry!r:.60}")
    kind = geometry.get("type")
    if kind == "Polygon":
        out.polygons.append(_polygon(geometry.get("coordinates"), name, where, properties))
    elif kind == "MultiPolygon":
        parts = geometry.get("coordinates")
        if not isinstance(parts, list):
            raise FenceError(f"{where}: MultiPolygon coordinates must be a list")
        if not parts:
            out.not_polygons.append(f"empty MultiPolygon ({where})")
        for k, part in enumerate(parts, start=1):
            if len(parts) == 1:
                out.polygons.append(_polygon(part, name, where, properties))
                continue
            part_name = f"{name} part {k}" if name else None
            out.polygons.append(
                _polygon(part, part_name, f"{where}, MultiPolygon part {k}", properties)
            )
    elif kind == "GeometryCollection":
        members = geometry.get("geometries")
        if not isinstance(members, list):
            raise FenceError(f"{where}: GeometryCollection needs a 'geometries' list")
        if depth >= _MAX_NESTING:
            raise FenceError(f"{where}: GeometryCollections nested deeper than {_MAX_NESTING}")
        for k, member in enumerate(members, start=1):
            member_name = f"{name} member {k}" if name and len(members) > 1 else name
            _geometry(member, member_name, f"{where}, member {k}", properties, out, depth=depth + 1)
    elif kind in _NON_POLYGONS:
        out.not_polygons.append(f"{kind} ({where})")
    else:
        raise FenceError(f"{where}: unknown GeoJSON geometry type {kind!r}")


def _feature(feature: object, index: int | None, out: Parsed) -> None:
    label = "GeoJSON feature" if index is None else f"GeoJSON feature #{index}"
    if not isinstance(feature, Mapping) or feature.get("type") != "Feature":
        raise FenceError(f"{label}: expected an object with type 'Feature', got {feature!r:.60}")
    raw_props = feature.get("properties")
    properties: Mapping[str, Any] = raw_props if isinstance(raw_props, Mapping) else {}
    name = feature_name(properties, feature.get("id"))
    where = f"{label} {quoted(name)}" if name else label
    _geometry(feature.get("geometry"), name, where, dict(properties), out)


def parse_geojson(obj: object) -> Parsed:
    """Every polygon of a GeoJSON object, in file order.

    Examples
    --------
    >>> square = [[5.0, 52.0], [5.001, 52.0], [5.001, 52.001], [5.0, 52.001], [5.0, 52.0]]
    >>> parsed = parse_geojson({"type": "Polygon", "coordinates": [square]})
    >>> parsed.polygons[0].exterior[1]
    (52.0, 5.001)
    >>> parse_geojson({"type": "FeatureCollection", "features": []}).polygons
    []
    """
    out = Parsed("geojson")
    if not isinstance(obj, Mapping):
        raise FenceError(f"GeoJSON: expected a JSON object, got {type(obj).__name__}")
    kind = obj.get("type")
    _check_crs(obj, "GeoJSON")
    if kind == "FeatureCollection":
        features = obj.get("features")
        if not isinstance(features, list):
            raise FenceError("GeoJSON FeatureCollection: 'features' must be a list")
        for index, feature in enumerate(features):
            _feature(feature, index, out)
    elif kind == "Feature":
        _feature(obj, None, out)
    elif isinstance(kind, str):
        _geometry(obj, None, "GeoJSON geometry", {}, out)
    else:
        raise FenceError("GeoJSON: the object has no 'type' member")
    return out
