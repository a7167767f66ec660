"""Ray-crossing point-in-polygon agrees with shapely on random points and polygons."""

from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import Point, Polygon

from rowpilot.geometry.polygon import all_inside, first_outside, point_in_ring

SQUARE = [(0.0, 0.0), (10.0, 0.0), (10.0, 10.0), (0.0, 10.0)]


def test_square_and_concave_ring():
    assert point_in_ring(5.0, 5.0, SQUARE) and not point_in_ring(11.0, 5.0, SQUARE)
    u_shape = [(0, 0), (10, 0), (10, 10), (7, 10), (7, 3), (3, 3), (3, 10), (0, 10)]
    assert point_in_ring(1.0, 8.0, u_shape) and not point_in_ring(5.0, 8.0, u_shape)


def test_union_checks_name_the_point_outside():
    other = [(10.0, 0.0), (20.0, 0.0), (20.0, 10.0), (10.0, 10.0)]
    assert all_inside([(5.0, 5.0), (15.0, 5.0)], [SQUARE, other])
    assert first_outside([(5.0, 5.0), (25.0, 5.0)], [SQUARE, other]) == (25.0, 5.0)


@settings(max_examples=300, deadline=None)
@given(
    st.lists(
        st.tuples(st.floats(-50, 50), st.floats(-50, 50)), min_size=3, max_size=12, unique=True
    ),
    st.floats(-60, 60),
    st.floats(-60, 60),
)
def test_agrees_with_shapely(vertices, x, y):
    poly = Polygon(vertices)
    if not poly.is_valid or poly.area < 1.0 or poly.exterior.distance(Point(x, y)) < 1e-6:
        return
    assert point_in_ring(x, y, vertices) == poly.contains(Point(x, y))
