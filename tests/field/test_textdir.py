"""The paper's plain-text folder: parsing, writing, and every validation error by name."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import pytest
import shapely

from rowpilot.field import FieldError, build_field, textdir
from rowpilot.field.io import load_field, read_definition, save_field
from rowpilot.field.synthetic import FieldLayout, make_field

from ..conftest import move_ring, shifted, write_folder


def _error(folder: Path) -> str:
    with pytest.raises(FieldError) as exc:
        load_field(folder)
    msg = str(exc.value)
    assert "\n" not in msg
    return msg


def _set_line(path: Path, lineno: int, text: str) -> None:
    lines = path.read_text().splitlines()
    lines[lineno - 1] = text
    path.write_text("\n".join(lines) + "\n")


def test_example_field_matches_the_paper_dimensions():
    field = load_field(Path(__file__).resolve().parents[2] / "fields" / "wageningen-2008")
    assert field.name == "wageningen-2008"
    assert field.working_width_m == 1.5
    assert field.settings.row_spacing_m == 0.5 and field.settings.speed_mps == 0.3
    assert abs(field.rows[0].length_m - 41.0) < 0.1  # rows surveyed 2 m inside a 45 m field
    assert 44.9 < field.main.length / 2 - 9.0 < 45.1  # perimeter/2 - width = length
    for h in field.headlands:
        assert abs(h.area - 18.0 * 9.0) < 1.0  # 18 m deep headlands
    # Surveyed as the paper's beds: the first row the middle of a three-row bed, 0.75 m from
    # the field's edge, and so the sixth pass's middle row at the other edge.
    # As surveyed, the row is not quite parallel to the edge: 0.74 m from it at A, 0.72 m at B.
    a, b = field.rows[0].start, field.rows[0].end
    edge = [field.main.exterior.distance(shapely.Point(p)) for p in (a, b)]
    assert edge == pytest.approx([0.742, 0.720], abs=0.001)
    assert field.settings.boundary_margin_m == 0.3  # no fence or ditch: the paper's §5 remedy


def test_parses_commas_comments_blank_lines_and_a_repeated_closing_vertex(tmp_path):
    folder = write_folder(make_field(FieldLayout()), tmp_path / "f")
    lines = [ln for ln in (folder / "field.txt").read_text().splitlines() if not ln.startswith("#")]
    text = "# corners\n\n" + "\n".join(ln.replace(" ", ",  ") + "  # corner" for ln in lines)
    (folder / "field.txt").write_text(text + "\n" + lines[0] + "\n")
    field = load_field(folder)
    assert abs(field.main.area - 405.0) < 0.01
    assert len(field.main.exterior.coords) == 5


def test_write_then_read_is_exact(tmp_path):
    defn = make_field(FieldLayout(lat_deg=-41.3, lon_deg=174.8, bearing_deg=250.0), "nz")
    defn = defn.with_settings(working_width_m=1.5, first_turn="left", speed_mps=0.5)
    save_field(defn, tmp_path / "nz")
    back = read_definition(tmp_path / "nz")
    assert back.name == "nz"
    assert back.settings == defn.settings
    for a, b in zip(back.boundary.points, defn.boundary.points, strict=True):
        assert math.isclose(a.lat, b.lat, abs_tol=1e-10) and math.isclose(
            a.lon, b.lon, abs_tol=1e-10
        )
    assert len(back.rows) == 2 and back.rows[1].where.feature == "row C→D"


def test_defaults_without_field_toml(example_copy):
    (example_copy / "field.toml").unlink()
    field = load_field(example_copy)
    assert field.name == "wageningen-2008"  # from the folder name
    assert field.settings.row_spacing_m == 0.5 and field.settings.speed_mps == 0.3
    assert abs(field.working_width_m - 1.5) < 0.03  # measured between the surveyed rows
    assert field.settings.first_turn is None and field.first_turn == "right"


# --- one test per validation error -------------------------------------------------------------


def test_bad_number_names_file_and_line(example_copy):
    _set_line(example_copy / "field.txt", 3, "51.98x7 5.6611")
    msg = _error(example_copy)
    assert msg == f"{example_copy / 'field.txt'}:3: latitude '51.98x7' is not a number"


def test_wrong_value_count(example_copy):
    _set_line(example_copy / "headland1.txt", 2, "51.9873 5.6609 12.0")
    assert _error(example_copy).endswith(
        "headland1.txt:2: expected 'lat lon', found 3 values in '51.9873 5.6609 12.0'"
    )


def test_latitude_out_of_range(example_copy):
    _set_line(example_copy / "path.txt", 4, "91.5 5.66")
    assert _error(example_copy).endswith("path.txt:4: latitude 91.5 is out of range [-90, 90]")


def test_longitude_out_of_range(example_copy):
    _set_line(example_copy / "headland2.txt", 5, "51.98 185.0")
    assert _error(example_copy).endswith(
        "headland2.txt:5: longitude 185.0 is out of range [-180, 180]"
    )


def test_not_a_finite_number(example_copy):
    _set_line(example_copy / "field.txt", 2, "nan 5.66")
    assert _error(example_copy).endswith("field.txt:2: latitude 'nan' is not a finite number")


def test_fewer_than_three_vertices(example_copy):
    lines = (example_copy / "field.txt").read_text().splitlines()
    (example_copy / "field.txt").write_text("\n".join(lines[:3]) + "\n")
    msg = _error(example_copy)
    assert msg.endswith("field.txt: main field has 2 distinct vertices, at least 3 are needed")


def test_self_intersecting_ring_names_the_crossing_edge(example_copy):
    path = example_copy / "headland1.txt"
    lines = path.read_text().splitlines()
    lines[2], lines[3] = lines[3], lines[2]  # a bow tie
    path.write_text("\n".join(lines) + "\n")
    msg = _error(example_copy)
    assert "headland1.txt:" in msg and msg.endswith("headland 1 ring intersects itself")
    line = int(msg.split("headland1.txt:")[1].split(":")[0])
    assert line in (2, 3, 4, 5)


def test_headland_that_does_not_share_an_edge(tmp_path):
    defn = move_ring(make_field(FieldLayout()), "headland2", 0.0, 3.0)
    msg = _error(write_folder(defn, tmp_path / "f"))
    assert msg.endswith(
        "headland2.txt: headland 2 does not share an edge with the main field (within 0.5 m)"
    )


def test_headland_within_half_a_metre_still_shares_its_edge(tmp_path):
    # A survey error of 30 cm along the shared edge is tolerated; the plan still works.
    defn = move_ring(make_field(FieldLayout(bearing_deg=0.0)), "headland2", 0.0, 0.3)
    field = load_field(write_folder(defn, tmp_path / "f"))
    assert len(field.headlands) == 2


def test_headland_overlapping_the_main_field(tmp_path):
    defn = move_ring(make_field(FieldLayout(bearing_deg=0.0)), "headland1", 0.0, 10.0)
    msg = _error(write_folder(defn, tmp_path / "f"))
    assert "headland1.txt: headland 1" in msg


def test_row_outside_field_and_headlands(tmp_path):
    defn = make_field(FieldLayout(bearing_deg=0.0))
    row = defn.rows[0]
    defn = replace(defn, rows=(replace(row, end=shifted(row.end, 0.0, 25.0)), defn.rows[1]))
    msg = _error(write_folder(defn, tmp_path / "f"))
    assert "path.txt:2: row A→B: row 1 is not inside the field and headlands" in msg
    assert "m of it lies outside" in msg


def test_rows_not_parallel(tmp_path):
    defn = make_field(FieldLayout(bearing_deg=0.0))
    row = defn.rows[1]
    defn = replace(defn, rows=(defn.rows[0], replace(row, end=shifted(row.end, 6.0, 0.0))))
    msg = _error(write_folder(defn, tmp_path / "f"))
    assert "path.txt:4: row C→D: row 2 is not parallel to row 1" in msg
    assert "(at most 5°)" in msg


def test_rows_four_degrees_apart_are_parallel_enough(tmp_path):
    defn = make_field(FieldLayout(bearing_deg=0.0))
    row = defn.rows[1]
    angle = math.radians(4.0)
    length = 41.0
    defn = replace(
        defn,
        rows=(
            defn.rows[0],
            replace(
                row,
                end=shifted(row.start, length * math.sin(angle) * -0.1, length * math.cos(angle)),
            ),
        ),
    )
    load_field(write_folder(defn, tmp_path / "f"))


def test_zero_working_width(example_copy):
    toml = example_copy / "field.toml"
    toml.write_text(toml.read_text().replace("working_width_m = 1.5", "working_width_m = 0"))
    msg = _error(example_copy)
    assert msg == f"{toml}:9: working_width_m must be positive, got 0.0"


def test_negative_row_spacing(example_copy):
    toml = example_copy / "field.toml"
    toml.write_text(toml.read_text().replace("row_spacing_m = 0.5", "row_spacing_m = -0.5"))
    assert _error(example_copy).endswith("field.toml:8: row_spacing_m must be positive, got -0.5")


def test_coincident_rows_give_no_working_width(tmp_path):
    defn = make_field(FieldLayout(working_width_m=0.0))
    msg = _error(write_folder(defn, tmp_path / "f"))
    assert msg.endswith(
        "path.txt:4: row C→D: rows 1 and 2 are 0.000 m apart: the working width must be positive"
    )


def test_missing_file(example_copy):
    (example_copy / "headland2.txt").unlink()
    assert _error(example_copy) == f"{example_copy / 'headland2.txt'}: file is missing"


def test_missing_folder(tmp_path):
    assert _error(tmp_path / "nope") == f"{tmp_path / 'nope'}: is not a field folder"


def test_unknown_setting_and_bad_toml(example_copy):
    toml = example_copy / "field.toml"
    original = toml.read_text()
    toml.write_text(original + "working_widht_m = 1.5\n")
    assert "field.toml:13: unknown setting 'working_widht_m'" in _error(example_copy)
    toml.write_text(original + "speed_mps = = 3\n")
    assert "field.toml:13: invalid TOML" in _error(example_copy)
    toml.write_text(original.replace('"right"', '"sideways"'))
    assert _error(example_copy).endswith(
        "field.toml:11: first_turn must be 'left' or 'right', not 'sideways'"
    )
    toml.write_text(original.replace("speed_mps = 0.3", "speed_mps = true"))
    assert _error(example_copy).endswith("field.toml:10: speed_mps must be a number, not True")


def test_odd_number_of_row_positions(example_copy):
    path = example_copy / "path.txt"
    path.write_text(path.read_text() + "51.9876 5.6611\n")
    assert _error(example_copy).endswith(
        "path.txt:6: has 5 positions: rows need a begin and an end each"
    )


def test_nothing_is_written_when_validation_fails(tmp_path):
    bad = move_ring(make_field(FieldLayout()), "headland2", 0.0, 5.0)
    dst = tmp_path / "out"
    with pytest.raises(FieldError):
        save_field(bad, dst)
    assert list(tmp_path.iterdir()) == []
    # An existing field survives a failed overwrite untouched.
    good = make_field(FieldLayout())
    save_field(good, dst)
    before = {p.name: p.read_text() for p in dst.iterdir()}
    with pytest.raises(FieldError):
        save_field(bad, dst, overwrite=True)
    assert {p.name: p.read_text() for p in dst.iterdir()} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_folder_files_are_the_paper_files():
    files = textdir.folder_files(make_field(FieldLayout()))
    assert set(files) == {"field.txt", "headland1.txt", "headland2.txt", "path.txt", "field.toml"}
    body = [ln for ln in files["path.txt"].splitlines() if not ln.startswith("#")]
    assert [ln.split("# ")[1] for ln in body] == ["A", "B", "C", "D"]
    assert build_field(make_field(FieldLayout())).working_width_m == pytest.approx(1.5, abs=1e-6)
