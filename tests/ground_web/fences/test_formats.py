"""KML, KMZ, CSV, QGC plan, GML and WKT written from real fields read back as the same fence."""

from __future__ import annotations

import pytest
import shapely

from ground_web.fences import Fence, FenceError, list_features, load_fence

from .conftest import REAL_FIELDS, RealField, to_csv, to_gml3, to_kml, to_kmz, to_qgc_plan

# Fields with holes and without, concave and not, north and south of the equator.
SAMPLE = [
    f
    for f in REAL_FIELDS
    if f.name
    in {
        "fiboa_nl_67",
        "fiboa_fi_66",
        "f2c_ee_field_130",
        "fiboa_jecam_36",
        "fiboa_us_ca_scm_58",
        "isoxml_blt",
    }
]


def _reference(field: RealField) -> Fence:  # the fence as loaded from the GeoJSON collection
    return load_fence(field.data(), field.file, feature=field.name)


@pytest.fixture(params=SAMPLE, ids=lambda f: f.name)
def field(request: pytest.FixtureRequest) -> RealField:
    return request.param  # type: ignore[no-any-return]


def test_kml_round_trip(field: RealField) -> None:
    fence = load_fence(to_kml(field.name, field.rings_lonlat), "export.kml")
    reference = _reference(field)
    assert (fence.name, fence.source_format) == (field.name, "kml")
    assert (fence.exterior, fence.holes) == (reference.exterior, reference.holes)
    assert fence.properties["crop"] == "wheat"
    assert any("ignored what is not a polygon: 1 Point" in w for w in fence.warnings)


def test_kmz_round_trip(field: RealField) -> None:
    fence = load_fence(to_kmz(to_kml(field.name, field.rings_lonlat)), "export.kmz")
    assert fence.source_format == "kmz"
    assert fence.area_ha() == pytest.approx(field.area_ha, rel=0.005)
    assert len(fence.holes) == len(field.rings_lonlat) - 1


def test_kmz_without_the_extension_is_sniffed() -> None:
    field = SAMPLE[0]
    fence = load_fence(to_kmz(to_kml(field.name, field.rings_lonlat)), "upload.bin")
    assert fence.source_format == "kmz"


@pytest.mark.parametrize(
    ("header", "lat_first", "sep"),
    [
        ("lat,lon", True, ","),
        ("Longitude,Latitude", False, ","),
        ("x;y", False, ";"),
        ("latitude\tlongitude", True, "\t"),
    ],
)
def test_csv_with_header_round_trip(header: str, lat_first: bool, sep: str) -> None:
    field = next(f for f in SAMPLE if f.name == "fiboa_us_ca_scm_58")
    data = to_csv(field.rings_lonlat[0], header, lat_first, sep)
    fence = load_fence(data, "points.csv")
    reference = _reference(field)
    assert fence.source_format == "csv"
    assert fence.exterior == reference.exterior
    assert not any("not closed" in w for w in fence.warnings)  # open rings are normal in CSV


def test_csv_semicolon_with_decimal_commas() -> None:
    field = next(f for f in SAMPLE if f.name == "fiboa_us_ca_scm_58")
    data = to_csv(field.rings_lonlat[0], "Breite;Lat;Lon", True, ";")
    rows = data.decode().splitlines()
    rows = [rows[0]] + [f"x;{r.replace('.', ',')}" for r in rows[1:]]
    fence = load_fence(("\n".join(rows)).encode("cp1252"), "punkte.csv")
    assert fence.area_ha() == pytest.approx(_reference(field).area_ha(), rel=1e-9)


def test_csv_without_header_detects_swapped_columns_and_says_so() -> None:
    # Longitude beyond 90 degrees tells the columns apart.
    field = next(f for f in REAL_FIELDS if f.name == "fiboa_jp_91")
    for lat_first, assumed in [(True, "column 2 exceeds 90"), (False, "column 1 exceeds 90")]:
        fence = load_fence(to_csv(field.rings_lonlat[0], None, lat_first), "track.csv")
        assert fence.area_ha() == pytest.approx(field.area_ha, rel=0.005)
        expected_lat_col = 1 if lat_first else 2
        warning = next(w for w in fence.warnings if "no header" in w)
        assert f"read column {expected_lat_col} as latitude" in warning and assumed in warning


def test_csv_without_header_and_ambiguous_ranges_assumes_lat_first_and_says_so() -> None:
    field = next(f for f in REAL_FIELDS if f.name == "fiboa_nl_24")
    fence = load_fence(to_csv(field.rings_lonlat[0], None, True), "track.csv")
    assert fence.area_ha() == pytest.approx(field.area_ha, rel=0.005)
    assert any("assumed latitude first" in w for w in fence.warnings)


@pytest.mark.parametrize("survey", [True, False], ids=["survey", "geofence"])
def test_qgc_plan_round_trip(field: RealField, survey: bool) -> None:
    fence = load_fence(to_qgc_plan(field.rings_lonlat, survey), "mission.plan")
    reference = _reference(field)
    assert fence.source_format == "qgc_plan"
    assert fence.name == ("survey 1" if survey else "geofence inclusion 1")
    # Exclusion polygons inside the survey / inclusion polygon become its holes.
    assert fence.exterior == reference.exterior
    assert len(fence.holes) == len(reference.holes)
    assert fence.area_ha() == pytest.approx(reference.area_ha(), rel=1e-9)


def test_qgc_plan_with_survey_and_geofence_asks_which() -> None:
    field = SAMPLE[0]
    import json

    plan = json.loads(to_qgc_plan(field.rings_lonlat[:1], survey=True))
    plan["geoFence"]["polygons"].append(
        {"inclusion": True, "polygon": plan["mission"]["items"][1]["polygon"], "version": 1}
    )
    data = json.dumps(plan).encode()
    assert list_features(data, "m.plan") == ["survey 1", "geofence inclusion 1"]
    with pytest.raises(FenceError, match=r"2 polygons.*'survey 1', 'geofence inclusion 1'"):
        load_fence(data, "m.plan")
    assert load_fence(data, "m.plan", feature="geofence inclusion 1").name == "geofence inclusion 1"


@pytest.mark.parametrize(
    ("srs", "lat_first"),
    [
        ("urn:ogc:def:crs:EPSG::4326", True),
        ("http://www.opengis.net/def/crs/EPSG/0/4258", True),
        ("EPSG:4326", False),
        ("http://www.opengis.net/gml/srs/epsg.xml#4326", False),
    ],
)
def test_gml3_axis_order_follows_srs_name(field: RealField, srs: str, lat_first: bool) -> None:
    fence = load_fence(to_gml3(field.rings_lonlat, srs, lat_first), "parcel.gml")
    reference = _reference(field)
    assert (fence.source_format, fence.name) == ("gml", "poly.7")
    assert (fence.exterior, fence.holes) == (reference.exterior, reference.holes)


def test_gml_projected_crs_is_refused() -> None:
    field = SAMPLE[0]
    with pytest.raises(FenceError, match=r"'EPSG:28992' is not a geographic.*EPSG:4326"):
        load_fence(to_gml3(field.rings_lonlat, "EPSG:28992", False), "parcel.gml")


def test_wkt_round_trip_via_shapely_writer(field: RealField) -> None:
    polygon = shapely.Polygon(field.rings_lonlat[0], field.rings_lonlat[1:])
    for text in (shapely.to_wkt(polygon, rounding_precision=-1), "SRID=4326;" + polygon.wkt):
        fence = load_fence(text.encode(), "field.wkt")
        assert fence.area_ha() == pytest.approx(field.area_ha, rel=0.005)
        assert len(fence.holes) == len(field.rings_lonlat) - 1


def test_wkt_multipolygon_and_several_lines() -> None:
    a, b = SAMPLE[0], SAMPLE[1]
    pa = shapely.Polygon(a.rings_lonlat[0], a.rings_lonlat[1:])
    pb = shapely.Polygon(b.rings_lonlat[0], b.rings_lonlat[1:])
    multi = shapely.MultiPolygon([pa, pb]).wkt
    assert list_features(multi.encode(), "m.wkt") == ["#0", "#1"]
    two_lines = f"{pa.wkt}\n{pb.wkt}\n"
    fence = load_fence(two_lines.encode(), "two.txt", feature=1)
    assert fence.area_ha() == pytest.approx(b.area_ha, rel=0.005)


def test_geojson_multipolygon_parts_are_named() -> None:
    a, b = SAMPLE[0], SAMPLE[1]
    feature = {
        "type": "Feature",
        "properties": {"name": "farm"},
        "geometry": {"type": "MultiPolygon", "coordinates": [a.rings_lonlat, b.rings_lonlat]},
    }
    import json

    data = json.dumps({"type": "FeatureCollection", "features": [feature]}).encode()
    assert list_features(data, "farm.geojson") == ["farm part 1", "farm part 2"]
    assert load_fence(data, "farm.geojson", feature="farm part 2").area_ha() == pytest.approx(
        b.area_ha, rel=0.005
    )


@pytest.mark.parametrize(
    ("header", "row"),
    [
        ("id,GPS Latitude,GPS Longitude,alt", "7,{lat!r},{lon!r},31.5"),
        ("x,y,lat,lon", "1.0,2.0,{lat!r},{lon!r}"),
        ("Lat (deg);Lon (deg)", "{lat!r};{lon!r}"),
        ("LONG\tLAT", "{lon!r}\t{lat!r}"),
    ],
)
def test_csv_header_words_pick_the_columns(header: str, row: str) -> None:
    field = next(f for f in REAL_FIELDS if f.name == "fiboa_se_6")
    lines = [header] + [row.format(lat=lat, lon=lon) for lon, lat in field.rings_lonlat[0][:-1]]
    fence = load_fence("\n".join(lines).encode(), "points.csv")
    assert fence.area_ha() == pytest.approx(field.area_ha, rel=0.005)


def test_json_plan_file_that_is_not_a_plan() -> None:
    with pytest.raises(FenceError, match='no "fileType": "Plan"'):
        load_fence(b'{"type": "Polygon", "coordinates": []}', "mission.plan")


def test_kml_multigeometry_in_folders() -> None:
    a, b = SAMPLE[0], SAMPLE[3]

    def poly(field: RealField) -> str:
        def coords(ring: list[list[float]]) -> str:
            return " ".join(f"{lon!r},{lat!r}" for lon, lat in ring)

        inner = "".join(
            f"<innerBoundaryIs><LinearRing><coordinates>{coords(r)}</coordinates></LinearRing>"
            "</innerBoundaryIs>"
            for r in field.rings_lonlat[1:]
        )
        return (
            f"<Polygon><outerBoundaryIs><LinearRing><coordinates>{coords(field.rings_lonlat[0])}"
            f"</coordinates></LinearRing></outerBoundaryIs>{inner}</Polygon>"
        )

    kml = (
        '<kml xmlns="http://earth.google.com/kml/2.1"><Document><Folder><name>farm</name>'
        f"<Placemark><name>home</name><MultiGeometry>{poly(a)}{poly(b)}</MultiGeometry></Placemark>"
        f"</Folder><Folder><Placemark>{poly(b)}</Placemark></Folder></Document></kml>"
    ).encode()
    assert list_features(kml, "farm.kml") == ["home part 1", "home part 2", "#2"]
    fence = load_fence(kml, "farm.kml", feature="home part 1")
    assert fence.area_ha() == pytest.approx(a.area_ha, rel=0.005)
    assert len(fence.holes) == len(a.rings_lonlat) - 1
    assert load_fence(kml, "farm.kml", feature="#2").area_ha() == pytest.approx(
        b.area_ha, rel=0.005
    )


def _partfield(polygons: str) -> bytes:
    return (
        '<?xml version="1.0" encoding="UTF-8"?><ISO11783_TaskData VersionMajor="4" VersionMinor="3">'
        f'<PFD A="PFD1" C="Acker" D="1000">{polygons}</PFD></ISO11783_TaskData>'
    ).encode()


def _pln(kind: str, *rings: tuple[str, list[tuple[float, float]]]) -> str:
    """A PLN of PolygonType ``kind`` with LSGs given as (LineStringType, [(lat, lon), ...])."""
    lsgs = "".join(
        f'<LSG A="{lsg}">'
        + "".join(f'<PNT A="2" C="{la!r}" D="{lo!r}"/>' for la, lo in ring)
        + "</LSG>"
        for lsg, ring in rings
    )
    return f'<PLN A="{kind}">{lsgs}</PLN>'


_FIELD_RING = [(48.0, 15.0), (48.0, 15.002), (48.002, 15.002), (48.002, 15.0)]
_POND_RING = [(48.0005, 15.0005), (48.0008, 15.0005), (48.0008, 15.0008)]


def test_isoxml_boundary_with_holes_and_an_obstacle_polygon() -> None:
    boundary = _pln("1", ("1", _FIELD_RING), ("2", _POND_RING))
    obstacle = _pln("6", ("1", [(48.001, 15.001), (48.0011, 15.001), (48.0011, 15.0011)]))
    data = _partfield(boundary + obstacle)
    fence = load_fence(data, "TASKDATA.XML")
    assert (fence.name, len(fence.holes)) == ("Acker", 1)
    assert fence.properties["declared_area_m2"] == 1000.0
    assert any("1 water, building or obstacle polygons" in w for w in fence.warnings)


def test_isoxml_mainfield_when_there_is_no_boundary() -> None:
    fence = load_fence(_partfield(_pln("9", ("1", _FIELD_RING))), "TASKDATA.XML")
    assert fence.name == "Acker"
    assert any("used the mainfield (type 9)" in w for w in fence.warnings)
    with pytest.raises(FenceError, match="only partfield without a boundary polygon"):
        load_fence(_partfield(_pln("10", ("1", _FIELD_RING))), "TASKDATA.XML")
