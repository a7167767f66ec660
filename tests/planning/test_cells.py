"""Fields worked in cells: around a no-go zone (a pond with its own headland), across a U and
beside a dent — the decomposition, the order, the transits through the headland."""

from __future__ import annotations

import math

import pytest
import shapely
from shapely.geometry import LineString, Point

from rowpilot.field import FieldError, build_field
from rowpilot.field.derive import DeriveOptions, derive_field
from rowpilot.field.errors import Where
from rowpilot.field.model import FieldDefinition, Ring
from rowpilot.geometry import FieldFrame
from rowpilot.planning import plan_passes
from rowpilot.planning.cells import MIN_SEGMENT_M, TRANSIT_OFFSET_M, Segment, decompose
from rowpilot.planning.mission import Mission
from rowpilot.planning.route import turn_room

FRAME = FieldFrame(52.52, 5.70)


def _ring(xy, label="feature 1") -> Ring:
    return Ring(tuple(FRAME.point_to_wgs84(x, y) for x, y in xy), Where("t.geojson", feature=label))


def circle(cx: float, cy: float, r: float, n: int = 24) -> list[tuple[float, float]]:
    return [
        (cx + r * math.cos(2 * math.pi * i / n), cy + r * math.sin(2 * math.pi * i / n))
        for i in range(n)
    ]


def _field(xy, bearing, zones=()):
    defn = FieldDefinition(
        "t", _ring(xy), (), (), no_go=tuple(_ring(z, f"zone {k}") for k, z in enumerate(zones))
    )
    return build_field(derive_field(defn, DeriveOptions(12.0, bearing, turn_room)))


POND = ([(0, 0), (64, 0), (64, 90), (0, 90)], 0.0, [circle(32, 45, 4)])


def test_segments_are_grouped_into_cells_where_a_line_splits_or_joins():
    def seg(k, lo, hi):
        return Segment(k, (0.0, lo), (0.0, hi), lo, hi)

    lines = [
        [seg(0, 0, 50)],
        [seg(1, 0, 50)],
        [seg(2, 0, 20), seg(2, 30, 50)],  # a pond: the line splits
        [seg(3, 0, 20), seg(3, 30, 50)],
        [seg(4, 0, 50)],  # and joins again
    ]
    cells = decompose(lines)
    assert [[s.line for s in c] for c in cells] == [[0, 1], [2, 3], [2, 3], [4]]
    assert [c[0].s_lo for c in cells[1:3]] == [0, 30]


def test_a_pond_gets_its_own_headland_and_the_passes_go_round_it_in_cells():
    field = _field(*POND)
    pond = field.no_go[0]
    assert pond.area == pytest.approx(math.pi * 16, rel=0.02)
    assert len(field.headlands) == 3 and len(field.main.interiors) == 1
    # The headland around the pond is the pond grown by the headland width.
    assert field.headlands[2].area == pytest.approx(math.pi * 16**2, rel=0.02)
    plan = plan_passes(field)
    assert plan.in_cells and len(plan.cells) == 4
    region = shapely.union_all([field.main, *field.headlands]).difference(pond)
    for p in plan.passes:
        line = LineString([p.start, p.end])
        assert line.length >= MIN_SEGMENT_M
        assert field.main.buffer(1e-6).contains(line)
        assert line.distance(pond) >= 12.0 - 0.05  # the pond's headland lies between (a polygon)
    # A transit keeps to the headland: out of the main field but where it leaves and comes in.
    assert plan.transits
    for k, path in plan.transits.items():
        assert path[0] == pytest.approx(plan.passes[k].end)
        assert path[-1] == pytest.approx(plan.passes[k + 1].start)
        inner = LineString(path).difference(field.main.buffer(-1e-3))
        assert region.buffer(1e-6).contains(LineString(path))
        assert LineString(path).length - inner.length < 16.5  # only its two legs cross it
        assert all(Point(q).distance(pond) > TRANSIT_OFFSET_M for q in path)
    # Every line of the plan is worked once: no segment twice, none left out.
    assert len({(p.offset_m, round(p.start[1])) for p in plan.passes}) == len(plan.passes)


def test_the_mission_takes_each_pass_boundary_and_cell_from_the_plan():
    field = _field(*POND)
    mission = Mission.for_run(field)
    plan = mission.plan
    assert mission.pass_count == len(plan.passes)
    k = next(iter(plan.transits))
    assert mission.transit_after(k) == plan.transits[k]
    assert mission.transit_after(0) is None
    mission.current = k + 1
    ring = mission.cell_ring(k + 1)
    assert ring is not None
    cell = plan.cells[plan.passes[k + 1].cell]
    assert Point(plan.passes[k + 1].start).distance(cell) < 1e-6
    boundary = mission.boundary_ahead()
    assert Point(plan.passes[k + 1].end).distance(LineString(boundary)) < 1e-6


def test_a_u_shape_across_its_arms_is_worked_in_three_cells():
    u_shape = [(0, 0), (100, 0), (100, 80), (64, 80), (64, 36), (36, 36), (36, 80), (0, 80)]
    plan = plan_passes(_field(u_shape, 90.0))
    assert len(plan.cells) == 3
    lengths = sorted({round(p.length_m) for p in plan.passes})
    assert lengths[-1] == 100 - 24  # across the base
    assert lengths[0] == 36 - 24  # across an arm


def test_a_surveyed_field_is_never_worked_in_cells():
    # The paper's rule stays for a surveyed field: a main field crossed twice is refused.
    from rowpilot.field.synthetic import FieldLayout, make_field

    field = build_field(make_field(FieldLayout()))
    assert not plan_passes(field).in_cells


def test_a_pond_whose_headland_cuts_the_field_in_two_is_refused_by_name():
    with pytest.raises(FieldError) as err:
        _field([(0, 0), (56, 0), (56, 80), (0, 80)], 0.0, [circle(28, 40, 5)])
    assert str(err.value) == (
        "t.geojson: feature 1: a headland of 12 m splits the main field into 2 parts (a no-go "
        "zone's headland reaches across it, or the boundary narrows): give a smaller "
        "--headland-width, or split the field in your farm software"
    )


def test_a_field_with_a_pond_is_written_and_read_back_with_its_cells(tmp_path):
    from rowpilot.field.geojson import to_geojson
    from rowpilot.field.io import parse_file, save_field
    from rowpilot.field.isoxml import to_isoxml
    from rowpilot.field.kml import to_kml

    xy, bearing, zones = POND
    defn = derive_field(
        FieldDefinition("t", _ring(xy), (), (), no_go=(_ring(zones[0], "pond"),)),
        DeriveOptions(12.0, bearing, turn_room),
    )
    plan = plan_passes(build_field(defn))
    for text, fmt in (
        (to_geojson(defn), "geojson"),
        (to_kml(defn), "kml"),
        (to_isoxml(defn), "isoxml"),
    ):
        back = build_field(parse_file(text.encode(), f"t.{fmt}", fmt))
        assert (len(back.headlands), len(back.no_go), len(back.main.interiors)) == (3, 1, 1)
        again = plan_passes(back)
        assert (len(again.passes), len(again.cells)) == (len(plan.passes), len(plan.cells))
    with pytest.raises(FieldError) as err:
        save_field(defn, tmp_path / "folder")
    assert str(err.value).endswith(
        "folder: the folder format has no place for no-go zones and their headlands: write a "
        ".geojson, .kml or .xml file"
    )
    assert not (tmp_path / "folder").exists()


def test_either_first_turn_works_the_whole_field_in_cells():
    field = _field(*POND)
    left, right = plan_passes(field, "left"), plan_passes(field, "right")
    assert (left.first_turn, right.first_turn) == ("left", "right")
    assert len(left.passes) == len(right.passes) and len(right.cells) == 4
    lines = {round(p.start[0], 1) for p in left.passes}
    assert {round(p.start[0], 1) for p in right.passes} == lines  # the same lines, from the west
    assert right.passes[0].start[0] < 20.0 < left.passes[0].start[0]


def test_what_follows_a_pass_is_the_transit_when_the_next_pass_is_in_another_cell():
    from rowpilot.planning import headland
    from rowpilot.planning.turn_choice import HeadlandParams, turn_after_pass
    from rowpilot.vehicle.params import VehicleParams

    mission = Mission.for_run(_field(*POND))
    limits = headland.turn_limits(VehicleParams(), 0.3)
    k = next(iter(mission.plan.transits))
    mission.current = k
    end = mission.line(k).end
    a = (end[0], end[1] - 3.0 if mission.line(k).heading_rad > 0 else end[1] + 3.0)
    turn = turn_after_pass(mission, a, mission.line(k).heading_rad, HeadlandParams(), limits)
    assert turn.path == [a, *mission.plan.transits[k]]
    mission.current = 0  # a pass followed by one beside it in its cell: a headland turn
    line = mission.line(0)
    b = (line.end[0], line.end[1] - 3.0 if line.heading_rad > 0 else line.end[1] + 3.0)
    uturn = turn_after_pass(mission, b, line.heading_rad, HeadlandParams(), limits)
    assert uturn.path[0] == pytest.approx(b) and uturn.kind != "transit"
    paper = turn_after_pass(mission, b, line.heading_rad, HeadlandParams(generator="paper"), limits)
    assert paper.path[0] == pytest.approx(b) and len(paper.path) == 159
