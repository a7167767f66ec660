"""ESRI shapefiles as farm portals, QGIS and ArcGIS export them: zipped or as loose files, in a
projected coordinate system, with a register's attribute table. Fixtures are written both by
pyshp and byte by byte after the ESRI specification (``shapefiles.py``); every message asserted.
"""

from __future__ import annotations

import dataclasses
import io
import math
import zipfile

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pyproj import Geod, Transformer

from rowpilot.field import FieldError
from rowpilot.field.choice import FieldChoiceError, FieldFile
from rowpilot.field.io import format_of, read_definition, read_field_file, save_field
from rowpilot.field.shapefile import read_shapefile, read_shapefile_zip
from rowpilot.field.synthetic import FieldLayout, make_field
from rowpilot.field.upload import upload_definition
from rowpilot.geometry import GeoPoint

from .shapefiles import (
    POLYGON,
    POLYLINE,
    RD_NEW_PRJ,
    UTM32N_PRJ,
    WGS84_PRJ,
    esri_files,
    esri_shp_shx,
    pyshp_files,
    rectangle,
    reversed_ring,
    zipped,
)

GEOD = Geod(ellps="WGS84")
NAME_FIELD = [("NAME", "C", 50, 0)]
#: A parcel near Hildesheim in ETRS89 / UTM zone 32N: 200 m × 100 m.
SCHLAG_12 = rectangle(560_000.0, 5_775_000.0, 200.0, 100.0)
#: A German register as a Land's farm portal exports it (byte by byte, cp1252 with a .cpg).
REGISTER_FIELDS = [("SCHLAGNR", "N", 4, 0), ("SCHLAGNAME", "C", 40, 0), ("FLAECHE", "N", 10, 4)]
REGISTER_ROWS = [[1, "Große Breite – Süd", 2.0], [2, "Am Bach", 1.5], [3, "Hinterm Hof", 0.5]]
REGISTER_SHAPES = [
    [rectangle(560_000.0, 5_775_000.0, 200.0, 100.0)],
    [rectangle(560_300.0, 5_775_000.0, 150.0, 100.0)],
    [rectangle(560_000.0, 5_775_300.0, 100.0, 50.0)],
]


def _error(call, *args) -> str:
    with pytest.raises(FieldError) as info:
        call(*args)
    message = str(info.value)
    assert "None" not in message and "\n" not in message and "Traceback" not in message
    return message


def _utm(points) -> list[tuple[float, float]]:
    """Expected WGS84 (lon, lat) of ETRS89 / UTM 32N points, from pyproj's EPSG definitions."""
    to_wgs84 = Transformer.from_crs("EPSG:25832", "EPSG:4326", always_xy=True)
    return [to_wgs84.transform(x, y) for x, y in points]


def _apart_m(p: GeoPoint, lon_lat: tuple[float, float]) -> float:
    return GEOD.inv(p.lon, p.lat, *lon_lat)[2]


def _register() -> dict[str, bytes]:
    return esri_files(
        "Schlaege_2024",
        POLYGON,
        REGISTER_SHAPES,
        REGISTER_FIELDS,
        REGISTER_ROWS,
        prj=UTM32N_PRJ,
        cpg="1252",
    )


def _parcel(**kw) -> dict[str, bytes]:
    kw.setdefault("prj", UTM32N_PRJ)
    return pyshp_files("Schlag_12", POLYGON, [[SCHLAG_12]], NAME_FIELD, [["Schlag 12"]], **kw)


# --- reading and reprojecting -------------------------------------------------------------------


def test_a_zipped_parcel_in_utm_32n_is_reprojected_within_a_centimetre():
    data = zipped(_parcel(cpg="UTF-8"), folder="Feldgrenzen_2024")
    ff = read_shapefile_zip(data, "Feldgrenzen_2024.zip")
    assert (ff.display, ff.name, ff.headlands, ff.rows) == (
        "Feldgrenzen_2024.zip",
        "Schlag_12",
        (),
        (),
    )
    [boundary] = ff.boundaries
    assert (boundary.name, boundary.holes) == ("Schlag 12", ())
    points = boundary.ring.points
    assert len(points) == 4  # the closing vertex is implicit
    for p, expected in zip(points, _utm(SCHLAG_12[:-1]), strict=True):
        assert _apart_m(p, expected) < 0.01
    assert str(boundary.ring.where) == "Feldgrenzen_2024.zip: record 1 (Schlag 12)"
    assert str(boundary.ring.where_of_vertex(2)) == (
        "Feldgrenzen_2024.zip: record 1 (Schlag 12), vertex 3"
    )
    message = _error(ff.definition)
    assert message.startswith("Feldgrenzen_2024.zip: 1 polygon, no headlands, no rows: ")


def test_dutch_brp_parcels_in_rd_new_are_reprojected_within_a_centimetre():
    # BRP gewaspercelen: no name attribute, the crop in the table.
    ring = rectangle(174_000.0, 444_000.0, 120.0, 80.0)
    fields = [("CATEGORIE", "C", 20, 0), ("GEWAS", "C", 60, 0), ("GEWASCODE", "N", 6, 0)]
    files = pyshp_files(
        "brpgewaspercelen_2024",
        POLYGON,
        [[ring]],
        fields,
        [["Grasland", "Grasland, blijvend", 265]],
        prj=RD_NEW_PRJ,
    )
    ff = read_shapefile(files, "brpgewaspercelen_2024.shp")
    [boundary] = ff.boundaries
    assert boundary.name == "" and ff.name == "brpgewaspercelen_2024"
    to_wgs84 = Transformer.from_crs("EPSG:28992", "EPSG:4326", always_xy=True)
    for p, (x, y) in zip(boundary.ring.points, ring[:-1], strict=True):
        assert _apart_m(p, to_wgs84.transform(x, y)) < 0.01
    # Wageningen: RD (174 000, 444 000) is near 51.984° N, 5.664° E.
    first = boundary.ring.points[0]
    assert (first.lat, first.lon) == pytest.approx((51.9841, 5.6638), abs=1e-4)


def test_wgs84_coordinates_are_read_as_written_with_or_without_a_prj():
    ring = rectangle(5.660, 51.987, 0.002, 0.001)
    for prj in (WGS84_PRJ, None):
        files = pyshp_files("percelen", POLYGON, [[ring]], NAME_FIELD, [["Dijkstuk"]], prj=prj)
        [boundary] = read_shapefile(files, "percelen.shp").boundaries
        read = [c for p in boundary.ring.points for c in (p.lon, p.lat)]
        assert read == pytest.approx([c for xy in ring[:-1] for c in xy], abs=1e-12)


def test_a_register_of_three_parcels_lists_names_and_areas_and_picks_by_feature():
    files = _register()  # written byte by byte: not by the library that reads it
    ff = read_shapefile(files, "Schlaege_2024.shp")
    choices = ff.choices()
    assert [(c.index, c.name, c.inner_rings) for c in choices] == [
        (1, "Große Breite – Süd", 0),  # cp1252, as the .cpg says: the en dash is 0x96
        (2, "Am Bach", 0),
        (3, "Hinterm Hof", 0),
    ]
    for choice, shape in zip(choices, REGISTER_SHAPES, strict=True):
        lons, lats = zip(*_utm(shape[0]), strict=True)
        geodesic_ha = abs(GEOD.polygon_area_perimeter(lons, lats)[0]) / 10_000.0
        assert choice.area_ha == pytest.approx(geodesic_ha, abs=1e-4)
    assert [str(c) for c in choices] == [
        "   1        2.00 ha  Große Breite – Süd",
        "   2        1.50 ha  Am Bach",
        "   3        0.50 ha  Hinterm Hof",
    ]
    with pytest.raises(FieldChoiceError) as info:
        ff.definition()
    assert str(info.value) == (
        "Schlaege_2024.shp: 3 fields in the file: pick one by its number or name"
    )
    assert info.value.choices == choices
    assert ff.pick("am bach")[0] == ff.pick(2)[0] == ff.pick("2")[0] == 2
    message = _error(ff.definition, "Am Bach")
    assert message.startswith("Schlaege_2024.shp: field 2 of 3 (Am Bach), no headlands, no rows: ")
    assert _error(ff.definition, 4) == (
        "Schlaege_2024.shp: no field 4 in the file (they are numbered 1 to 3): pick one by its "
        "number or name"
    )


def test_the_name_is_the_first_name_attribute_the_table_has():
    for field, value in (("name", "Koppel"), ("FELDNAME", "Im Grund"), ("FLIK", "DENILI0563001")):
        fields = [("FID", "N", 9, 0), (field, "C", 30, 0)]
        files = pyshp_files("p", POLYGON, [[SCHLAG_12]], fields, [[7, value]], prj=UTM32N_PRJ)
        assert read_shapefile(files, "p.shp").boundaries[0].name == value
    fields = [("SCHLAGNAME", "C", 30, 0), ("FIELD_NAME", "C", 30, 0)]
    files = pyshp_files("p", POLYGON, [[SCHLAG_12]], fields, [["b", "a"]], prj=UTM32N_PRJ)
    assert read_shapefile(files, "p.shp").boundaries[0].name == "a"  # FIELD_NAME comes first
    fields = [("SCHLAG", "N", 5, 0)]
    files = pyshp_files("p", POLYGON, [[SCHLAG_12]], fields, [[12]], prj=UTM32N_PRJ)
    assert read_shapefile(files, "p.shp").boundaries[0].name == "12"


def test_text_without_a_cpg_is_utf8_else_windows_1252():
    for encoding in ("utf-8", "cp1252"):
        files = esri_files(
            "p",
            POLYGON,
            [[SCHLAG_12]],
            NAME_FIELD,
            [["Flurstück Süd"]],
            prj=UTM32N_PRJ,
            encoding=encoding,
        )
        assert read_shapefile(files, "p.shp").boundaries[0].name == "Flurstück Süd"
    files = _parcel(cpg="KOI9")
    assert _error(read_shapefile, files, "p.shp") == (
        "p.shp: Schlag_12.cpg names the text encoding 'KOI9', which is unknown (UTF-8, 1252 or "
        "ISO-8859-1, say)"
    )
    files = esri_files(
        "p",
        POLYGON,
        [[SCHLAG_12]],
        NAME_FIELD,
        [["Flurstück"]],
        prj=UTM32N_PRJ,
        cpg="UTF-8",
        encoding="latin-1",
    )
    assert _error(read_shapefile, files, "p.shp") == (
        "p.shp: record 1: its NAME attribute in p.dbf cannot be read as text (utf-8, as p.cpg says)"
    )


def test_a_hole_is_a_no_go_zone_whichever_way_the_writer_winds():
    outer = rectangle(560_000.0, 5_775_000.0, 200.0, 100.0)
    pond = reversed_ring(rectangle(560_050.0, 5_775_030.0, 20.0, 20.0))
    for parts, ring in (
        ([outer, pond], 2),
        ([pond, outer], 1),
        ([reversed_ring(outer), reversed_ring(pond)], 2),
    ):
        files = esri_files("p", POLYGON, [parts], NAME_FIELD, [["Teichwiese"]], prj=UTM32N_PRJ)
        ff = read_shapefile(files, "p.shp")
        [boundary] = ff.boundaries
        (zone,) = boundary.holes  # the pond, as written, within a centimetre
        for p, lon_lat in zip(zone.points, _utm(parts[ring - 1][:-1]), strict=True):
            assert _apart_m(p, lon_lat) < 0.01
        assert str(zone.where_of_vertex(3)) == (
            f"p.shp: record 1 (Teichwiese), ring {ring}, vertex 4"
        )
        assert round(ff.choices()[0].area_ha, 2) == 2.0  # the outer ring, not the pond
        assert str(ff.choices()[0]).endswith("Teichwiese  (1 no-go zone)")
        assert _error(ff.definition) == (
            "p.shp: 1 polygon (1 no-go zone), no headlands, no rows: give --headland-width M "
            "(and --row-bearing DEG, or a guidance line) to derive them"
        )


def test_a_record_of_several_separate_areas_is_refused_by_name():
    parts = [SCHLAG_12, rectangle(561_000.0, 5_775_000.0, 50.0, 50.0)]
    files = pyshp_files("p", POLYGON, [parts], NAME_FIELD, [["Zwei Stücke"]], prj=UTM32N_PRJ)
    assert _error(read_shapefile, files, "p.shp") == (
        "p.shp: record 1 (Zwei Stücke): a multipolygon of 2 separate areas: a field is one "
        "area (split the record into one per area in your GIS)"
    )


def test_polylines_are_guidance_lines_straight_and_curved():
    straight = [(560_010.0, 5_775_010.0), (560_010.0, 5_775_090.0)]
    curve = [(560_000.0, 5_775_000.0 + 25.0 * k) for k in range(5)]
    curve = [(x + 3.0 * math.sin(k), y) for k, (x, y) in enumerate(curve)]
    files = pyshp_files(
        "AB_Linien",
        POLYLINE,
        [[straight], [curve]],
        NAME_FIELD,
        [["AB 1"], ["Kurve"]],
        prj=UTM32N_PRJ,
    )
    ff = read_shapefile(files, "AB_Linien.shp")
    assert ff.boundaries == () and ff.headlands == ()
    line, bend = ff.rows
    assert not line.curved and line.via == ()
    assert bend.curved and len(bend.via) == 3
    for row, points in ((line, straight), (bend, curve)):
        for p, expected in zip(row.points, _utm(points), strict=True):
            assert _apart_m(p, expected) < 0.01
    assert str(bend.where) == "AB_Linien.shp: record 2 (Kurve)"
    assert (
        _error(ff.definition) == "AB_Linien.shp: no field boundary in the file (a Polygon record)"
    )
    hand_made = esri_files("l", POLYLINE, [[straight]], NAME_FIELD, [["AB"]], prj=UTM32N_PRJ)
    [row] = read_shapefile(hand_made, "l.shp").rows
    assert _apart_m(row.end, _utm(straight)[1]) < 0.01
    two_parts = pyshp_files(
        "l", POLYLINE, [[straight, curve]], NAME_FIELD, [["AB"]], prj=UTM32N_PRJ
    )
    assert _error(read_shapefile, two_parts, "l.shp") == (
        "l.shp: record 1 (AB): a PolyLine of 2 parts: a guidance line is one line (split the "
        "record into one per line in your GIS)"
    )


def test_points_null_shapes_and_deleted_records_are_skipped():
    points = pyshp_files("pts", 1, [[[(560_000.0, 5_775_000.0)]]], NAME_FIELD, [["Mast"]])
    points["pts.prj"] = UTM32N_PRJ.encode()
    ff = read_shapefile(points, "pts.shp")
    assert (ff.boundaries, ff.rows) == ((), ())
    files = pyshp_files(
        "p", POLYGON, [None, [SCHLAG_12]], NAME_FIELD, [["leer"], ["Schlag 12"]], prj=UTM32N_PRJ
    )
    assert [b.name for b in read_shapefile(files, "p.shp").boundaries] == ["Schlag 12"]
    files = esri_files(
        "r",
        POLYGON,
        REGISTER_SHAPES,
        REGISTER_FIELDS,
        REGISTER_ROWS,
        prj=UTM32N_PRJ,
        deleted=[1],
    )
    ff = read_shapefile(files, "r.shp")
    assert [b.name for b in ff.boundaries] == ["Große Breite – Süd", "Hinterm Hof"]
    assert str(ff.boundaries[1].ring.where) == "r.shp: record 3 (Hinterm Hof)"


def test_polygon_z_is_read_and_multipatches_are_refused():
    files = pyshp_files("z", 15, [[SCHLAG_12]], NAME_FIELD, [["Höhe"]], prj=UTM32N_PRJ)
    assert read_shapefile(files, "z.shp").boundaries[0].name == "Höhe"
    files = pyshp_files("m", 31, [[SCHLAG_12]], NAME_FIELD, [["3D"]], prj=UTM32N_PRJ)
    assert _error(read_shapefile, files, "m.shp") == (
        "m.shp: m.shp holds MultiPatches (3D surfaces): export the field as Polygons"
    )


# --- what is missing or broken ------------------------------------------------------------------


def test_a_missing_dbf_is_named():
    files = _parcel()
    del files["Schlag_12.dbf"]
    assert _error(read_shapefile, files, "Schlag_12.shp") == (
        "Schlag_12.shp: Schlag_12.dbf is missing: a shapefile is its .shp with the .dbf (the "
        "attribute table) and the .prj (the coordinate system); give them together, or zipped"
    )


def test_a_missing_prj_with_projected_coordinates_is_refused():
    files = _parcel(prj=None)
    assert _error(read_shapefile, files, "Schlag_12.shp") == (
        "Schlag_12.shp: no .prj: cannot tell the coordinate system; add the .prj file "
        "(Schlag_12.prj): x 560000.00, y 5775000.00 is no longitude and latitude"
    )


def test_an_unreadable_prj_is_named():
    cases = [
        ('PROJCS["Unknown"]', "is not a coordinate system pyproj can read: 'PROJCS[\"Unknown\"]'"),
        ("", "is empty: it should name the coordinate system"),
        (
            'LOCAL_CS["Werkstatt",UNIT["Meter",1.0]]',
            "names the Engineering CRS 'Werkstatt', not a place on the earth: export the field in "
            "a geographic or projected coordinate system",
        ),
    ]
    for wkt, expected in cases:
        files = _parcel(prj=wkt)
        assert _error(read_shapefile, files, "Schlag_12.shp") == (
            f"Schlag_12.shp: Schlag_12.prj {expected}"
        )


def test_a_truncated_or_damaged_shp_is_refused():
    files = _register()
    shp = files["Schlaege_2024.shp"]
    files["Schlaege_2024.shp"] = shp[:-30]
    assert _error(read_shapefile, files, "s.zip") == (
        f"s.zip: Schlaege_2024.shp is truncated: its header says {len(shp)} bytes, the file "
        f"has {len(shp) - 30}"
    )
    # Cut, and the header's length made to match: the last record runs past the end.
    cut = bytearray(shp[:-30])
    cut[24:28] = (len(cut) // 2).to_bytes(4, "big")
    files["Schlaege_2024.shp"] = bytes(cut)
    assert _error(read_shapefile, files, "s.zip") == (
        "s.zip: record 3: the record's 128 bytes run past the end of Schlaege_2024.shp "
        "(truncated or damaged)"
    )
    files["Schlaege_2024.shp"] = shp[:60]
    assert _error(read_shapefile, files, "s.zip") == (
        "s.zip: Schlaege_2024.shp is not a shapefile: 60 bytes, shorter than its 100-byte header"
    )
    files["Schlaege_2024.shp"] = b"PK\x03\x04" + shp[4:]
    assert _error(read_shapefile, files, "s.zip") == (
        "s.zip: Schlaege_2024.shp is not a shapefile: it does not begin with file code 9994"
    )
    # A record claiming more points than its bytes hold.
    broken = bytearray(shp)
    broken[100 + 8 + 40 : 100 + 8 + 44] = (1000).to_bytes(4, "little")
    files["Schlaege_2024.shp"] = bytes(broken)
    assert _error(read_shapefile, files, "s.zip") == (
        "s.zip: record 1: 1 part and 1000 points do not fit in the record's 128 bytes (a "
        "damaged file)"
    )


@settings(max_examples=300, deadline=None)
@given(
    member=st.sampled_from([".shp", ".shx", ".dbf", ".prj", ".cpg"]),
    cut=st.integers(min_value=0, max_value=2_000),
    flips=st.lists(st.tuples(st.integers(0, 2_000), st.integers(0, 255)), max_size=4),
)
def test_a_damaged_file_is_a_field_error_never_a_traceback(member, cut, flips):
    files = _register()
    name = "Schlaege_2024" + member
    data = bytearray(files[name])
    for at, value in flips:
        if data:
            data[at % len(data)] = value
    files[name] = bytes(data[: len(data) - cut % (len(data) + 1)] if cut % 3 == 0 else data)
    outcomes = []
    for read, source in ((read_shapefile, files), (read_shapefile_zip, zipped(files))):
        try:
            outcomes.append(read(source, "s"))
        except FieldError as exc:
            assert "None" not in str(exc) and "\n" not in str(exc)
            outcomes.append(str(exc))
    assert outcomes[0] == outcomes[1]  # zipped or loose, the same


def test_files_of_different_shapefiles_are_not_mixed():
    files = _register()
    _, other_shx = esri_shp_shx(POLYGON, REGISTER_SHAPES[:2])
    files["Schlaege_2024.shx"] = other_shx
    assert _error(read_shapefile, files, "s.shp") == (
        "s.shp: Schlaege_2024.shx indexes 2 records, Schlaege_2024.shp holds 3: they are not of "
        "one shapefile (or one is damaged)"
    )
    files = _register()
    files["Schlaege_2024.dbf"] = _parcel()["Schlag_12.dbf"]
    assert _error(read_shapefile, files, "s.shp") == (
        "s.shp: Schlaege_2024.dbf has 1 record and Schlaege_2024.shp 3: they are not of one "
        "shapefile (or one is damaged)"
    )
    files["Schlaege_2024.dbf"] = _register()["Schlaege_2024.dbf"][:200]
    assert _error(read_shapefile, files, "s.shp") == (
        "s.shp: Schlaege_2024.dbf is truncated: its header says 3 records of 55 bytes after 129 "
        "bytes of header, the file has 200 bytes"
    )


def test_zips_without_a_shapefile_or_with_several_are_refused_by_name():
    data = zipped({"Feldgrenzen.kml": b"<kml/>", "readme.txt": b"hi"})
    assert _error(read_shapefile_zip, data, "export.zip") == (
        "export.zip: no .shp file in the zip (Feldgrenzen.kml, readme.txt): a shapefile is a "
        ".shp with its .dbf, .shx and .prj"
    )
    assert _error(read_shapefile_zip, b"not a zip", "export.zip") == (
        "export.zip: not a zip archive (or a damaged one)"
    )
    two = {**_register(), **_parcel()}
    assert _error(read_shapefile_zip, zipped(two, "export"), "export.zip") == (
        "export.zip: 2 Polygon shapefiles in the zip (export/Schlaege_2024.shp, "
        "export/Schlag_12.shp): give the one with the field alone"
    )
    lines = pyshp_files("AB", POLYLINE, [[[(0.0, 0.0), (0.0, 1.0)]]], NAME_FIELD, [["AB"]])
    ff = read_shapefile_zip(zipped({**lines, **_parcel()}), "export.zip")
    assert [b.name for b in ff.boundaries] == ["Schlag 12"] and ff.rows == ()
    points = pyshp_files("pts", 1, [[[(0.0, 0.0)]]], NAME_FIELD, [["Mast"]])
    assert _error(read_shapefile_zip, zipped({**lines, **points}), "export.zip") == (
        "export.zip: 2 shapefiles in the zip and none of Polygons (AB.shp: PolyLine, pts.shp: "
        "Point): a field boundary is a Polygon shapefile"
    )


def test_a_zip_that_unpacks_to_too_much_is_refused(monkeypatch):
    monkeypatch.setattr("rowpilot.field.shapefile.MAX_UNPACKED_BYTES", 1_000_000)
    bomb = zipped({**_parcel(), "Schlag_12.dbf": b" " * 2_000_000})
    assert len(bomb) < 10_000
    assert _error(read_shapefile_zip, bomb, "bomb.zip") == (
        "bomb.zip: its shapefiles unpack to more than 1 MB, more than a field's may be"
    )


def test_a_zip_made_on_a_mac_reads_past_its_resource_forks():
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w") as archive:
        for name, data in _parcel().items():
            archive.writestr(f"Schlag_12/{name}", data)
            archive.writestr(f"__MACOSX/Schlag_12/._{name}", b"\x00\x05\x16\x07")
    ff = read_shapefile_zip(out.getvalue(), "Schlag_12.zip")
    assert [b.name for b in ff.boundaries] == ["Schlag 12"]


# --- the file path and the upload ---------------------------------------------------------------


def test_format_of_knows_shapefiles_and_shapefiles_are_not_written(tmp_path):
    assert format_of(tmp_path / "a.zip") == format_of(tmp_path / "a.SHP") == "shapefile"
    assert _error(format_of, tmp_path / "a.gpkg").endswith(
        "unknown field format '.gpkg' (use a folder, .geojson, .kml, TASKDATA.XML, or a "
        "shapefile: .zip or .shp)"
    )
    assert _error(save_field, make_field(FieldLayout()), tmp_path / "out.zip") == (
        f"{tmp_path / 'out.zip'}: a shapefile is read, not written: write a folder, .geojson, "
        ".kml or TASKDATA.XML"
    )
    assert not (tmp_path / "out.zip").exists()


def test_a_shp_on_disk_reads_its_sibling_files(tmp_path):
    for name, data in _register().items():
        (tmp_path / name).write_bytes(data)
    (tmp_path / "Schlaege_2024.shp.xml").write_text("<metadata/>")  # ArcGIS's, ignored
    for name, data in _parcel(prj=None).items():  # another shapefile in the folder
        (tmp_path / name).write_bytes(data)
    shp = tmp_path / "Schlaege_2024.shp"
    message = _error(read_definition, shp, "Hinterm Hof")
    assert message.startswith(f"{shp}: field 3 of 3 (Hinterm Hof), no headlands, no rows: ")
    (tmp_path / "Schlaege_2024.prj").unlink()
    assert _error(read_definition, shp).startswith(f"{shp}: no .prj: cannot tell")


def test_an_upload_reads_as_the_file_does(tmp_path):
    files = _register()
    data = zipped(files, "Schlaege_2024")
    (tmp_path / "Schlaege_2024.zip").write_bytes(data)
    for name, body in files.items():
        (tmp_path / name).write_bytes(body)
    by_path = read_field_file(data, "Schlaege_2024.zip", "shapefile")
    assert isinstance(by_path, FieldFile) and len(by_path.boundaries) == 3

    uploads = {
        "Schlaege_2024.zip": [("Schlaege_2024.zip", data)],
        "Schlaege_2024.shp": [
            (n, files[n]) for n in ("Schlaege_2024.shp", "Schlaege_2024.dbf", "Schlaege_2024.prj")
        ],
    }
    on_disk = {
        "Schlaege_2024.zip": tmp_path / "Schlaege_2024.zip",
        "Schlaege_2024.shp": tmp_path / "Schlaege_2024.shp",
    }
    for display, upload in uploads.items():
        with pytest.raises(FieldChoiceError) as uploaded:
            upload_definition(upload, None)
        with pytest.raises(FieldChoiceError) as read:
            read_definition(on_disk[display])
        assert str(uploaded.value) == (
            f"{display}: 3 fields in the file: pick one by its number or name"
        )
        assert uploaded.value.choices == read.value.choices == by_path.choices()
        found = "field 2 of 3 (Am Bach), no headlands, no rows: "
        assert _error(upload_definition, upload, None, "Am Bach").startswith(f"{display}: {found}")
        assert _error(read_definition, on_disk[display], 2).startswith(
            f"{on_disk[display]}: {found}"
        )
    assert _error(upload_definition, [("Schlaege_2024.shp", files["Schlaege_2024.shp"])], None) == (
        "Schlaege_2024.shp: Schlaege_2024.dbf is missing: a shapefile is its .shp with the .dbf "
        "(the attribute table) and the .prj (the coordinate system); give them together, or "
        "zipped"
    )
    mixed = [("Schlaege_2024.shp", files["Schlaege_2024.shp"]), ("field.txt", b"52 5\n")]
    assert _error(upload_definition, mixed, None) == (
        "field.txt: not a file of a shapefile (.shp, .dbf, .prj, .shx, .cpg) — upload either "
        "the shapefile's files or one .zip of them"
    )


def test_a_brp_parcel_becomes_a_field_with_a_headland_width():
    # The same 120 m × 80 m BRP parcel, zipped as the register's download is, derived and planned.
    from rowpilot.field import build_field
    from rowpilot.field.derive import DeriveOptions
    from rowpilot.field.io import parse_file
    from rowpilot.planning import plan_passes
    from rowpilot.planning.route import turn_room

    ring = rectangle(174_000.0, 444_000.0, 120.0, 80.0)
    files = pyshp_files(
        "brpgewaspercelen_2024",
        POLYGON,
        [[ring]],
        [("GEWAS", "C", 60, 0)],
        [["Suikerbieten"]],
        prj=RD_NEW_PRJ,
    )
    data = zipped(files)
    defn = parse_file(data, "brp.zip", "shapefile", derive=DeriveOptions(12.0, 90.0, turn_room))
    assert defn.derived is not None and defn.derived.layout == "end headlands"
    plan = plan_passes(build_field(dataclasses.replace(defn, name="Suikerbieten")))
    # Rows east along the 120 m edges: 80 m across, the outer passes 2.17 m from the sides.
    side = turn_room(1.5).side_m
    assert len(plan.passes) == int((80 - 2 * side) / 1.5 + 1e-6) + 1
    assert all(p.length_m == pytest.approx(120 - 24, abs=0.05) for p in plan.passes)
