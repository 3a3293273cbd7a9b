"""Every class of bad input is refused with a message that says what and where."""

from __future__ import annotations

import json
import re
from typing import Any

import pytest

from ground_web.fences import FenceError, FenceLimits, fence_from_geojson, load_fence
from shared.geo import GeoPoint, LocalFrame

from .conftest import REAL_FIELDS

ORIGIN = GeoPoint(52.0, 5.0)
FRAME = LocalFrame(ORIGIN)


def lonlat(east_m: float, north_m: float) -> list[float]:
    point = FRAME.point_from_enu(east_m, north_m)
    return [point.lon_deg, point.lat_deg]


def ring_m(*corners: tuple[float, float], close: bool = True) -> list[list[float]]:
    ring = [lonlat(e, n) for e, n in corners]
    return [*ring, ring[0]] if close else ring


def polygon(*rings: list[list[float]]) -> dict[str, Any]:
    return {"type": "Polygon", "coordinates": list(rings)}


def feature(geometry: dict[str, Any] | None, name: str = "plot") -> dict[str, Any]:
    return {"type": "Feature", "properties": {"name": name}, "geometry": geometry}


def collection(*features: dict[str, Any]) -> bytes:
    return json.dumps({"type": "FeatureCollection", "features": list(features)}).encode()


SQUARE = ring_m((0, 0), (100, 0), (100, 100), (0, 100))


def refused(data: bytes, filename: str = "field.geojson", **kwargs: Any) -> str:
    with pytest.raises(FenceError) as error:
        load_fence(data, filename, **kwargs)
    message = str(error.value)
    assert message.startswith(f"{filename}: ")
    assert "\n" not in message
    return message


def _latlon_in(message: str) -> tuple[float, float]:
    match = re.search(r"lat (-?[0-9.]+), lon (-?[0-9.]+)", message)
    assert match, message
    return float(match[1]), float(match[2])


# -- geometry ---------------------------------------------------------------------------------


def test_fewer_than_three_distinct_points() -> None:
    ring = ring_m((0, 0), (100, 0), (0, 0), (100, 0))
    message = refused(collection(feature(polygon(ring))))
    assert "GeoJSON feature #0 'plot', exterior: only 2 distinct vertices" in message


def test_self_intersection_gives_the_crossing_as_lat_lon_and_the_edges() -> None:
    bow_tie = ring_m((0, 0), (100, 100), (100, 0), (0, 100))
    message = refused(collection(feature(polygon(bow_tie), "bow")))
    assert "GeoJSON feature #0 'bow', exterior crosses or touches itself at" in message
    lat, lon = _latlon_in(message)
    centre = FRAME.point_from_enu(50, 50)
    assert lat == pytest.approx(centre.lat_deg, abs=2e-7)
    assert lon == pytest.approx(centre.lon_deg, abs=2e-7)
    assert (
        "the edge from vertex 1 of 5 to vertex 2 of 5 meets the edge from vertex 3 of 5" in message
    )


def test_self_intersection_in_a_hole_names_the_hole() -> None:
    hole = ring_m((20, 20), (60, 60), (60, 20), (20, 60))
    message = refused(collection(feature(polygon(SQUARE, hole))))
    assert "hole 1 crosses or touches itself at lat" in message


def test_spike_back_along_an_edge_is_a_self_intersection() -> None:
    ring = ring_m((0, 0), (100, 0), (50, 0), (50, 80))
    assert "crosses or touches itself" in refused(collection(feature(polygon(ring))))


def test_all_points_on_one_line() -> None:
    ring = ring_m((0, 0), (50, 50), (100, 100))
    assert "all 3 vertices lie on one line" in refused(collection(feature(polygon(ring))))


def test_hole_outside_the_exterior_names_the_vertex() -> None:
    hole = ring_m((200, 200), (220, 200), (220, 220))
    message = refused(collection(feature(polygon(SQUARE, hole))))
    assert "hole 1 is not inside the exterior ring: vertex 1 of 4" in message
    assert "lies outside it" in message


def test_hole_crossing_the_exterior() -> None:
    # All vertices inside, yet an edge leaves through a notch of the exterior.
    notched = ring_m((0, 0), (100, 0), (100, 100), (50, 100), (50, 40), (40, 100), (0, 100))
    hole = ring_m((30, 80), (70, 80), (70, 90), (30, 90))
    message = refused(collection(feature(polygon(notched, hole))))
    assert "hole 1 crosses the exterior ring near lat" in message


def test_overlapping_holes() -> None:
    a = ring_m((10, 10), (50, 10), (50, 50), (10, 50))
    b = ring_m((40, 40), (80, 40), (80, 80), (40, 80))
    message = refused(collection(feature(polygon(SQUARE, a, b))))
    assert "hole 1 and hole 2 overlap near lat" in message
    lat, lon = _latlon_in(message)
    east, north, _ = FRAME.point_to_enu(GeoPoint(lat, lon))
    assert 40 <= east <= 50 and 40 <= north <= 50


def test_nested_holes_overlap() -> None:
    a = ring_m((10, 10), (90, 10), (90, 90), (10, 90))
    b = ring_m((30, 30), (60, 30), (60, 60), (30, 60))
    assert "hole 1 and hole 2 overlap" in refused(collection(feature(polygon(SQUARE, a, b))))


def test_holes_sharing_a_border() -> None:
    a = ring_m((10, 10), (50, 10), (50, 50), (10, 50))
    b = ring_m((50, 10), (90, 10), (90, 50), (50, 50))
    assert "hole 1 and hole 2 share a border" in refused(collection(feature(polygon(SQUARE, a, b))))


def test_holes_touching_at_one_point_are_fine() -> None:
    a = ring_m((10, 10), (50, 10), (50, 50), (10, 50))
    b = ring_m((50, 50), (90, 50), (90, 90), (50, 90))
    fence = load_fence(collection(feature(polygon(SQUARE, a, b))), "f.geojson")
    assert len(fence.holes) == 2 and fence.polygon_enu().is_valid


def test_field_wider_than_10_km() -> None:
    ring = ring_m((0, 0), (12_000, 0), (12_000, 300), (0, 300))
    message = refused(collection(feature(polygon(ring))))
    assert "spans 12.0 km east-west by 0.3 km north-south" in message
    assert "10 km" in message


# -- coordinates ------------------------------------------------------------------------------


def test_latitude_out_of_range() -> None:
    ring = [[5.0, 52.0], [5.001, 95.0], [5.001, 52.001], [5.0, 52.0]]
    message = refused(collection(feature(polygon(ring))))
    assert "exterior, vertex 2 of 4: latitude 95.0 is outside [-90, 90]" in message


def test_longitude_out_of_range() -> None:
    ring = [[5.0, 52.0], [185.0, 52.0], [5.001, 52.001], [5.0, 52.0]]
    assert "vertex 2 of 4: longitude 185.0 is outside [-180, 180]" in refused(
        collection(feature(polygon(ring)))
    )


def test_lat_lon_evidently_swapped() -> None:
    japan = next(f for f in REAL_FIELDS if f.name == "fiboa_jp_91")
    swapped = [[[lat, lon] for lon, lat in ring] for ring in japan.rings_lonlat]
    message = refused(collection(feature(polygon(*swapped), "jp")))
    assert "'jp', exterior, vertex 1 of" in message
    assert "latitude and longitude look swapped (read in lon, lat order)" in message


def test_nan_and_infinity() -> None:
    ring = [[5.0, 52.0], [5.001, 52.0], [float("nan"), 52.001], [5.0, 52.0]]
    data = json.dumps({"type": "Polygon", "coordinates": [ring]}).encode()  # writes NaN
    assert "exterior, vertex 3 of 4: coordinate (lat 52.001, lon nan) is not a finite number" in (
        refused(data)
    )
    wkt = b"POLYGON ((5 52, 5.001 52, 5.001 inf, 5 52))"
    assert "vertex 3 of 4: coordinate (lat inf, lon 5.001) is not a finite number" in refused(
        wkt, "f.wkt"
    )
    csv = b"lat,lon\n52,5\n52,5.001\nnan,5.001\n"
    assert "not a finite number" in refused(csv, "f.csv")


def test_bad_vertex_in_a_real_field_is_located_by_feature_ring_and_vertex() -> None:
    field = next(f for f in REAL_FIELDS if f.name == "fiboa_at_48")
    data = json.loads(field.data())
    hole = data["features"][field.index]["geometry"]["coordinates"][1]
    hole[4] = [hole[4][0], "north"]
    message = refused(json.dumps(data).encode(), "fiboa_cli.geojson", feature="fiboa_at_48")
    assert (
        f"GeoJSON feature #{field.index} 'fiboa_at_48', hole 1, vertex 5 of {len(hole)}" in message
    )
    assert "expected a number, got 'north'" in message


# -- collections and geometry types ---------------------------------------------------------------


def test_empty_feature_collection() -> None:
    assert "GeoJSON: the file holds no geometry (empty collection)" in refused(collection())


def test_empty_multipolygon_and_empty_wkt() -> None:
    multi = collection(feature({"type": "MultiPolygon", "coordinates": []}))
    assert "no polygon found, only empty MultiPolygon" in refused(multi)
    assert "no polygon found, only GEOMETRYCOLLECTION EMPTY" in refused(
        b"GEOMETRYCOLLECTION EMPTY", "e.wkt"
    )


def test_polygon_without_rings() -> None:
    assert "the Polygon has no rings" in refused(collection(feature(polygon())))


def test_points_and_lines_are_not_fences() -> None:
    data = collection(
        feature({"type": "LineString", "coordinates": [[5, 52], [5.001, 52]]}, "track"),
        feature({"type": "Point", "coordinates": [5, 52]}, "gate"),
        feature(None, "nothing"),
    )
    message = refused(data)
    assert "no polygon found, only LineString (GeoJSON feature #0 'track')" in message
    assert "Point (GeoJSON feature #1 'gate')" in message
    assert "not points or lines" in message
    kml = (
        b'<kml xmlns="http://www.opengis.net/kml/2.2"><Placemark><name>row</name><LineString>'
        b"<coordinates>5,52 5.001,52</coordinates></LineString></Placemark></kml>"
    )
    assert "only LineString (KML Placemark #0 'row')" in refused(kml, "f.kml")
    assert "only LINESTRING" in refused(b"LINESTRING (5 52, 5.001 52)", "f.wkt")


def test_unknown_geojson_type_and_projected_crs() -> None:
    assert "unknown GeoJSON geometry type 'Polygone'" in refused(
        json.dumps({"type": "Polygone", "coordinates": []}).encode()
    )
    crs = {"type": "name", "properties": {"name": "urn:ogc:def:crs:EPSG::3857"}}
    data = json.dumps({"type": "Polygon", "crs": crs, "coordinates": [SQUARE]}).encode()
    assert "CRS 'urn:ogc:def:crs:EPSG::3857'; export the fence in WGS84" in refused(data)


# -- limits -------------------------------------------------------------------------------------


def test_file_over_the_byte_limit() -> None:
    data = collection(feature(polygon(SQUARE)))
    message = refused(data, limits=FenceLimits(max_bytes=100))
    assert f"the file is {len(data)} bytes, more than the limit of 100 bytes" in message


def test_more_vertices_than_the_limit() -> None:
    field = next(f for f in REAL_FIELDS if f.name == "fiboa_nl_67")
    message = refused(
        field.data(), field.file, feature=field.name, limits=FenceLimits(max_vertices=100)
    )
    n_vertices = field.feature["properties"]["n_vertices"]
    assert f"'fiboa_nl_67': {n_vertices} vertices, more than the limit of 100" in message


def test_more_holes_than_the_limit() -> None:
    field = next(f for f in REAL_FIELDS if f.name == "f2c_ee_field_130")
    message = refused(field.data(), field.file, feature=field.name, limits=FenceLimits(max_holes=2))
    assert "3 holes, more than the limit of 2" in message


def test_limits_must_be_positive() -> None:
    with pytest.raises(FenceError, match="max_vertices must be positive, got 0"):
        FenceLimits(max_vertices=0)


# -- malformed files ------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("data", "filename", "expected"),
    [
        (b"", "f.geojson", "the file is empty"),
        (
            b'{"type": "Polygon", "coordinates": [[[5, 52],',
            "f.geojson",
            "not valid JSON (Expecting",
        ),
        (b"<kml><Placemark></kml>", "f.kml", "not well-formed XML (mismatched tag: line 1"),
        (b"<html><body/></html>", "f.xml", "XML root element <html> is not KML, ISOXML"),
        (
            b"name,height\nx,1\n",
            "f.csv",
            "header ['name', 'height'] names no latitude and longitude",
        ),
        (
            b"lat,lon\n52,5\n52,abc\n",
            "f.csv",
            "CSV line 3, longitude column 2: expected a number, got 'abc'",
        ),
        (
            b"POLYGON ((5 52, 5.001 52, 5 52.001 5 52))",
            "f.wkt",
            "vertex 3 of 3: 4 numbers where 2 or 3",
        ),
        (b"POLYGON ((5 52, 5.001 52, 5 52.001, 5 52)", "f.wkt", "WKT: the text ends early"),
        (
            b"SRID=3857;POLYGON ((5 52, 5.001 52, 5 52.001, 5 52))",
            "f.wkt",
            "SRID=3857 is not WGS84",
        ),
        (
            b"POLYGON ((5 52, 5.001 52, @ 52.001, 5 52))",
            "f.wkt",
            "line 1, column 27: unexpected character '@'",
        ),
        (b"PK\x03\x04garbage", "f.kmz", "KMZ: not a readable zip archive"),
        (b"hello world", "f.geojson", "GEOJSON: the file does not start with a JSON object"),
    ],
)
def test_malformed_files(data: bytes, filename: str, expected: str) -> None:
    assert expected in refused(data, filename)


def test_kml_polygon_without_outer_boundary() -> None:
    kml = (
        b'<kml xmlns="http://www.opengis.net/kml/2.2"><Placemark><name>a</name><Polygon>'
        b"</Polygon></Placemark></kml>"
    )
    assert "KML Placemark #0 'a': a Polygon needs exactly one <outerBoundaryIs>, got 0" in refused(
        kml, "a.kml"
    )


def test_bad_feature_and_simplify_arguments() -> None:
    data = collection(feature(polygon(SQUARE)))
    assert "feature must be a name or an index, got 1.5" in refused(data, feature=1.5)
    assert "simplify_m must be a finite number >= 0, got -1.0" in refused(data, simplify_m=-1.0)


def test_fence_from_geojson_refuses_non_objects() -> None:
    with pytest.raises(FenceError, match="GeoJSON: expected a JSON object, got list"):
        fence_from_geojson([1, 2])


def test_hole_sharing_a_border_with_the_exterior() -> None:
    hole = ring_m((0, 0), (0, 100), (30, 50))  # the exterior's west edge, vertex for vertex
    message = refused(collection(feature(polygon(SQUARE, hole))))
    assert "hole 1 shares a border with the exterior ring near lat" in message
    lat, lon = _latlon_in(message)
    east, north, _ = FRAME.point_to_enu(GeoPoint(lat, lon))
    assert abs(east) < 0.01 and 0 <= north <= 100


def test_hole_drawn_onto_an_exterior_edge() -> None:
    hole = ring_m((0, 20), (30, 20), (30, 60), (0, 60))  # on the edge, not on its vertices
    message = refused(collection(feature(polygon(SQUARE, hole))))
    assert "hole 1 touches the exterior ring at vertex 1 of 5 (lat" in message
    assert "make an obstacle on the edge part of the exterior ring" in message


def test_hole_touching_the_exterior_at_one_point_is_fine() -> None:
    hole = ring_m((0, 100), (30, 40), (40, 60))  # shares the exterior's vertex (0, 100)
    fence = load_fence(collection(feature(polygon(SQUARE, hole))), "f.geojson")
    assert fence.polygon_enu().is_valid and len(fence.holes) == 1


def test_deeply_nested_input_is_refused_cleanly() -> None:
    nested: dict[str, Any] = polygon(SQUARE)
    for _ in range(20):
        nested = {"type": "GeometryCollection", "geometries": [nested]}
    assert "GeometryCollections nested deeper than 8" in refused(json.dumps(nested).encode())
    assert "not readable JSON (RecursionError)" in refused(b"[" * 100_000 + b"]" * 100_000)


def test_projected_coordinates_get_a_hint() -> None:
    utm = b"x,y\n500000,5760000\n500100,5760000\n500100,5760100\n"
    assert "are not degrees: projected coordinates (metres)?" in refused(utm, "utm.csv")


def test_gml_bad_srs_dimension() -> None:
    gml = (
        b'<f xmlns:gml="http://www.opengis.net/gml"><gml:Polygon srsName="EPSG:4326" '
        b'srsDimension="two"><gml:exterior><gml:LinearRing><gml:posList>5 52 5.001 52 5 52.001 5 52'
        b"</gml:posList></gml:LinearRing></gml:exterior></gml:Polygon></f>"
    )
    assert "srsDimension must be 2, 3 or 4, got 'two'" in refused(gml, "f.gml")


# -- text a parser cannot store or show ------------------------------------------------------


def _kml(name: str, encoding: str = "UTF-8") -> bytes:
    coords = " ".join(f"{lon},{lat}" for lon, lat in SQUARE)
    return (
        f'<?xml version="1.0" encoding="{encoding}"?>'
        '<kml xmlns="http://www.opengis.net/kml/2.2"><Placemark>'
        f"<name>{name}</name><Polygon><outerBoundaryIs><LinearRing><coordinates>{coords}"
        "</coordinates></LinearRing></outerBoundaryIs></Polygon></Placemark></kml>"
    ).encode("ascii")


@pytest.mark.parametrize("encoding", ["utf-7", "UTF-32"])
def test_xml_declaring_an_unreadable_encoding_is_refused(encoding: str) -> None:
    message = refused(_kml("plot", encoding), "f.kml")
    assert "encoding" in message and "UTF-8" in message


def _geojson_text(properties_json: str) -> bytes:
    geometry = json.dumps(polygon(SQUARE))
    return (
        '{"type": "FeatureCollection", "features": [{"type": "Feature", '
        f'"properties": {properties_json}, "geometry": {geometry}}}]}}'
    ).encode()


@pytest.mark.parametrize("value", ["NaN", "Infinity", "-Infinity", '{"deep": [1, NaN]}'])
def test_non_finite_property_is_refused_in_a_file_and_a_body(value: str) -> None:
    data = _geojson_text(f'{{"name": "plot", "yield": {value}}}')
    message = refused(data)
    assert "property 'yield" in message and "JSON has no NaN or infinity" in message
    with pytest.raises(FenceError, match="JSON has no NaN or infinity"):
        fence_from_geojson(json.loads(data))


@pytest.mark.parametrize(
    ("properties", "where"),
    [
        ('{"name": "plot\\ud800"}', "the fence name"),
        ('{"name": "plot", "note": "x\\udfff"}', "property 'note'"),
        ('{"name": "plot", "\\ud800": 1}', "a property name"),
    ],
)
def test_lone_surrogate_is_refused_with_a_printable_message(properties: str, where: str) -> None:
    message = refused(_geojson_text(properties))
    assert where in message and "lone UTF-16 surrogate" in message
    message.encode("utf-8")  # the message itself must be sendable


def test_long_fence_name_is_refused_and_the_message_stays_short() -> None:
    message = refused(collection(feature(polygon(SQUARE), name="n" * 1_000_000)))
    assert "the fence name is 1000000 characters long; at most 200 are allowed" in message
    assert len(message) < 400


def test_controls_and_bidi_overrides_are_removed_from_names() -> None:
    name = "North\x00 field\u202e\u2066 \x85east\x1b[31m"
    fence = load_fence(collection(feature(polygon(SQUARE), name=name)), "f.geojson")
    assert fence.name == "North field east[31m"
    assert any("removed 4 control or bidirectional characters" in w for w in fence.warnings)
    assert fence.to_geojson()["properties"]["name"] == fence.name
    kml = load_fence(_kml("North&#x202E;\n  field&#x9;&#x85;"), "f.kml")
    assert kml.name == "North field"


def test_csv_with_an_unclosed_quote_is_read_line_by_line() -> None:
    data = b'"\x00at;lon\n52.0;5.0\n52.0;5.001\n52.001;5.001\n52.001;5.0\n'
    try:
        fence = load_fence(data, "f.csv")
    except FenceError as error:
        assert str(error).startswith("f.csv: ")
    else:
        assert len(fence.exterior) == 4
