"""Headland paths: the paper's construction points and B-spline (§3.4) and the continuous-curvature
U-turn that respects the steering's limits."""

from __future__ import annotations

import itertools
import math
import time

import pytest

from rowpilot.planning.headland import (
    HeadlandPoints,
    TurnLimits,
    distance_to_boundary,
    headland_points,
    paper_headland_path,
    path_curvature,
    quadratic_uniform_bspline,
    smooth_headland_path,
    turn_limits,
)
from rowpilot.vehicle.kinematics import DriveCommand, wheel_setpoints
from rowpilot.vehicle.params import VehicleParams

WIDTH_M = 1.5
#: The robot starts the turn 3 m before the boundary, as in the paper.
LEAD_M = 3.0
HEADINGS = [math.radians(d) for d in (30.0, 120.0, 210.0, 300.0)]


def _unit(angle: float) -> tuple[float, float]:
    return math.cos(angle), math.sin(angle)


def _boundary(
    a: tuple[float, float], heading: float, skew_rad: float = 0.0
) -> list[tuple[float, float]]:
    """A straight boundary LEAD_M ahead of a, perpendicular to the heading turned by skew."""
    hx, hy = _unit(heading)
    q = (a[0] + LEAD_M * hx, a[1] + LEAD_M * hy)
    ux, uy = _unit(heading + math.pi / 2 + skew_rad)
    return [(q[0] - 20 * ux, q[1] - 20 * uy), (q[0] + 20 * ux, q[1] + 20 * uy)]


def _depth(p, heading, boundary) -> float:
    """How far p lies past the straight boundary, measured along the heading."""
    hx, hy = _unit(heading)
    (qx, qy), (rx, ry) = boundary
    ux, uy = rx - qx, ry - qy
    return ((p[0] - qx) * uy - (p[1] - qy) * ux) / (hx * uy - hy * ux)


def _along(p, q, heading) -> float:
    hx, hy = _unit(heading)
    return (q[0] - p[0]) * hx + (q[1] - p[1]) * hy


def _across(p, q, heading) -> float:
    """Offset of q from p to the left of the heading."""
    hx, hy = _unit(heading)
    return -(q[0] - p[0]) * hy + (q[1] - p[1]) * hx


def _direction(p, q) -> float:
    return math.atan2(q[1] - p[1], q[0] - p[0])


def _angle_diff(x: float, y: float) -> float:
    return abs(math.remainder(x - y, 2 * math.pi))


def _length(path) -> float:
    return sum(math.dist(path[i], path[i + 1]) for i in range(len(path) - 1))


def _curvature_rates(path) -> list[float]:
    k = path_curvature(path)
    return [abs(k[i + 1] - k[i]) / math.dist(path[i + 1], path[i + 2]) for i in range(len(k) - 1)]


@pytest.fixture(scope="module")
def limits() -> TurnLimits:
    return turn_limits(VehicleParams(), 0.3)


# --- construction points ------------------------------------------------------------------------


@pytest.mark.parametrize("heading", HEADINGS)
@pytest.mark.parametrize("turn", ["left", "right"])
def test_points_on_a_perpendicular_boundary(heading, turn):
    a = (12.0, -7.0)
    bnd = _boundary(a, heading)
    p = headland_points(a, heading, bnd, WIDTH_M, turn)
    side = 1.0 if turn == "left" else -1.0
    assert p.a == a
    for start, tip, ext in ((p.a, p.b, p.c), (p.d, p.e, p.f)):
        assert _across(start, tip, heading) == pytest.approx(0.0, abs=1e-9)
        assert _depth(tip, heading, bnd) == pytest.approx(6.5, abs=1e-9)
        assert _along(tip, ext, heading) == pytest.approx(1.5, abs=1e-9)
        assert _across(tip, ext, heading) == pytest.approx(0.0, abs=1e-9)
    assert _along(p.a, p.b, heading) == pytest.approx(LEAD_M + 6.5, abs=1e-9)
    assert _along(p.a, p.d, heading) == pytest.approx(0.0, abs=1e-9)
    assert _across(p.a, p.d, heading) == pytest.approx(side * WIDTH_M, abs=1e-9)
    assert _across(p.b, p.e, heading) == pytest.approx(side * WIDTH_M, abs=1e-9)
    assert _across(p.c, p.f, heading) == pytest.approx(side * WIDTH_M, abs=1e-9)
    assert math.dist(p.d, p.e) == pytest.approx(math.dist(p.a, p.b), abs=1e-9)


@pytest.mark.parametrize("turn", ["left", "right"])
def test_points_on_a_skewed_boundary(turn):
    heading, a = math.radians(75.0), (3.0, 4.0)
    bnd = _boundary(a, heading, math.radians(20.0))
    p = headland_points(a, heading, bnd, WIDTH_M, turn)
    assert _depth(p.b, heading, bnd) == pytest.approx(6.5, abs=1e-9)
    assert _depth(p.e, heading, bnd) == pytest.approx(6.5, abs=1e-9)
    assert _along(p.b, p.c, heading) == pytest.approx(1.5, abs=1e-9)
    assert _along(p.e, p.f, heading) == pytest.approx(1.5, abs=1e-9)
    # The boundary, turned 20° CCW, comes 1.5 m · tan 20° nearer on the left pass line and
    # lies as much further on the right one.
    shift = WIDTH_M * math.tan(math.radians(20.0))
    want = math.dist(p.a, p.b) + (-shift if turn == "left" else shift)
    assert math.dist(p.d, p.e) == pytest.approx(want, abs=1e-9)
    assert abs(math.dist(p.d, p.e) - math.dist(p.a, p.b)) > 0.5


def test_points_on_a_polyline_boundary_use_its_extended_ends():
    # Boundary x = 5 only for y in [0, 1]; d (y = 1.5) needs the extended last segment.
    p = headland_points((0.0, 0.0), 0.0, [(5.0, 0.0), (5.0, 1.0)], WIDTH_M, "left")
    assert p.e == pytest.approx((11.5, 1.5))
    p = headland_points((0.0, 0.0), 0.0, [(4.0, -3.0), (5.0, 0.0), (6.0, 3.0)], WIDTH_M, "left")
    assert p.b == pytest.approx((11.5, 0.0))
    assert p.e == pytest.approx((5.5 + 6.5, 1.5))


def test_points_raise_when_the_boundary_is_not_ahead():
    with pytest.raises(ValueError, match="does not cross the headland boundary ahead"):
        headland_points((0.0, 0.0), 0.0, [(-3.0, -5.0), (-3.0, 5.0)], WIDTH_M, "left")
    with pytest.raises(ValueError, match="does not cross the headland boundary ahead"):
        headland_points((0.0, 0.0), 0.0, [(-5.0, 2.0), (5.0, 2.0)], WIDTH_M, "left")
    with pytest.raises(ValueError, match="at least two points"):
        headland_points((0.0, 0.0), 0.0, [(3.0, 0.0)], WIDTH_M, "left")


def test_distance_to_boundary_along_the_heading():
    bnd = _boundary((0.0, 0.0), 0.0, math.radians(20.0))
    assert distance_to_boundary((0.0, 0.0), 0.0, bnd) == pytest.approx(LEAD_M)
    assert distance_to_boundary((0.0, 1.0), 0.0, bnd) == pytest.approx(
        LEAD_M - math.tan(math.radians(20.0))
    )
    assert distance_to_boundary((0.0, 0.0), math.pi, bnd) is None
    assert distance_to_boundary((0.0, 0.0), math.radians(110.0), bnd) is None


# --- the paper's B-spline path ------------------------------------------------------------------


@pytest.mark.parametrize("heading", HEADINGS)
@pytest.mark.parametrize("turn", ["left", "right"])
def test_spline_and_paper_path(heading, turn):
    a = (-4.0, 9.0)
    p = headland_points(a, heading, _boundary(a, heading, math.radians(10.0)), WIDTH_M, turn)
    spline = quadratic_uniform_bspline([p.b, p.c, p.f, p.e])
    assert len(spline) == 157
    assert spline[0] == pytest.approx(((p.b[0] + p.c[0]) / 2, (p.b[1] + p.c[1]) / 2), abs=1e-12)
    assert spline[-1] == pytest.approx(((p.f[0] + p.e[0]) / 2, (p.f[1] + p.e[1]) / 2), abs=1e-12)
    # Second-order one-sided differences for the end tangents.
    s0, s1, s2 = spline[0], spline[1], spline[2]
    t0 = (-3 * s0[0] + 4 * s1[0] - s2[0], -3 * s0[1] + 4 * s1[1] - s2[1])
    e0, e1, e2 = spline[-1], spline[-2], spline[-3]
    t1 = (3 * e0[0] - 4 * e1[0] + e2[0], 3 * e0[1] - 4 * e1[1] + e2[1])
    assert _angle_diff(math.atan2(t0[1], t0[0]), _direction(p.a, p.b)) < 1e-3
    assert _angle_diff(math.atan2(t1[1], t1[0]), _direction(p.e, p.d)) < 1e-3

    path = paper_headland_path(p)
    assert len(path) == 159
    assert path[0] == p.a
    assert path[-1] == p.d
    assert path[1:-1] == spline
    # Tangent-continuous joins: a → spline start along ab, spline end → d along ed.
    assert _angle_diff(_direction(path[0], path[1]), heading) < 1e-9
    assert _angle_diff(_direction(path[-2], path[-1]), heading + math.pi) < 1e-9


def test_spline_samples_uniformly_in_the_parameter():
    line = quadratic_uniform_bspline([(0.0, 0.0), (1.0, 0.0), (2.0, 0.0), (3.0, 0.0)], n=5)
    assert [x for x, _ in line] == pytest.approx([0.5, 1.0, 1.5, 2.0, 2.5])
    assert [y for _, y in line] == pytest.approx([0.0] * 5)
    with pytest.raises(ValueError):
        quadratic_uniform_bspline([(0.0, 0.0), (1.0, 0.0)])


# --- turn limits ----------------------------------------------------------------------------


def test_turn_limits_of_the_default_vehicle():
    params = VehicleParams()
    lim = turn_limits(params, 0.3)
    half_l, half_t = params.wheelbase_m / 2, params.track_m / 2
    wheel_limit = params.max_wheel_angle_rad - math.radians(15.0)
    # The inner wheel's angle atan2(κ L/2, 1 − κ T/2) reaches 96° at κ = 1 / (T/2 + L/2 cot 96°).
    assert lim.max_curvature_per_m == pytest.approx(
        1.0 / (half_t + half_l / math.tan(wheel_limit)), rel=1e-9
    )
    assert 1.0 / lim.max_curvature_per_m == pytest.approx(0.6496, abs=1e-4)

    delta = math.atan(lim.max_curvature_per_m * half_l)  # opposite steering: κ = 2 tan δ / L
    cmd = DriveCommand(0.3, delta, -delta)
    # From straight ahead a wheel beyond 90° is driven reversed; steering continuously from a
    # slightly tighter-than-90° inner angle keeps it on its branch. Both stay within 96°.
    for previous in ((0.0, 0.0, 0.0, 0.0), (1.6, 0.8, -1.6, -0.8)):
        angles = wheel_setpoints(cmd, params, previous).angles_rad
        assert max(abs(x) for x in angles) <= wheel_limit + 1e-9
    angles = wheel_setpoints(cmd, params, (1.6, 0.8, -1.6, -0.8)).angles_rad
    assert max(abs(x) for x in angles) == pytest.approx(wheel_limit, abs=1e-9)

    # Steepest wheel angle per curvature: the inner wheel, (a² + b²) / a with a = L/2, b = T/2.
    steepest = (half_l**2 + half_t**2) / half_l
    want = 0.5 * params.steering_rate_max_rad_s / (0.3 * steepest)
    assert lim.max_curvature_rate_per_m2 == pytest.approx(want, rel=1e-4)
    assert lim.max_curvature_rate_per_m2 == pytest.approx(1.1304, abs=1e-3)
    # The rate limit scales with 1 / speed; the curvature limit does not depend on speed.
    fast = turn_limits(params, 1.0)
    assert fast.max_curvature_per_m == lim.max_curvature_per_m
    assert fast.max_curvature_rate_per_m2 == pytest.approx(0.3 * lim.max_curvature_rate_per_m2)


def test_turn_limits_reject_bad_arguments():
    with pytest.raises(ValueError):
        turn_limits(VehicleParams(), 0.0)
    with pytest.raises(ValueError):
        turn_limits(VehicleParams(), 0.3, angle_margin_rad=math.radians(120.0))


# --- the smooth path --------------------------------------------------------------------------


def _check_smooth(path, a, heading, bnd, turn, lim, step_m=0.05):
    side = 1.0 if turn == "left" else -1.0
    hx, hy = _unit(heading)
    d = (a[0] - side * WIDTH_M * hy, a[1] + side * WIDTH_M * hx)
    assert path[0] == a
    assert math.dist(path[-1], d) < 1e-6
    assert _angle_diff(_direction(path[0], path[1]), heading) < 1e-3
    assert _angle_diff(_direction(path[-2], path[-1]), heading + math.pi) < 1e-3
    steps = [math.dist(path[i], path[i + 1]) for i in range(len(path) - 1)]
    assert max(steps) <= step_m + 1e-9
    assert max(steps) < 2 * min(steps)
    assert max(abs(k) for k in path_curvature(path)) <= lim.max_curvature_per_m * 1.02
    assert max(_curvature_rates(path)[1:-1]) <= lim.max_curvature_rate_per_m2 * 1.05
    assert max(_depth(p, heading, bnd) for p in path) <= 6.5 + 1.5 + 1e-9
    # It does turn around: the lateral excursion reaches the next pass line.
    assert max(side * _across(a, p, heading) for p in path) >= WIDTH_M - 1e-9


@pytest.mark.parametrize("speed", [0.3, 1.0])
@pytest.mark.parametrize("heading", HEADINGS)
@pytest.mark.parametrize("turn", ["left", "right"])
@pytest.mark.parametrize("skew_deg", [0.0, 20.0, -20.0])
def test_smooth_path(speed, heading, turn, skew_deg):
    lim = turn_limits(VehicleParams(), speed)
    a = (100.0, -50.0)
    bnd = _boundary(a, heading, math.radians(skew_deg))
    path = smooth_headland_path(a, heading, bnd, WIDTH_M, turn, lim)
    _check_smooth(path, a, heading, bnd, turn, lim)
    # As deep as the paper's path (c and f, 8 m past the boundary), less the 1 mm margin.
    assert max(_depth(p, heading, bnd) for p in path) == pytest.approx(8.0, abs=2e-3)


@pytest.mark.parametrize("width", [3.0, 6.0])
def test_smooth_path_for_a_working_width_wider_than_the_tightest_turn(width, limits):
    a, heading = (0.0, 0.0), math.radians(200.0)
    bnd = _boundary(a, heading)
    path = smooth_headland_path(a, heading, bnd, width, "right", limits, step_m=0.1)
    hx, hy = _unit(heading)
    assert math.dist(path[-1], (a[0] + width * hy, a[1] - width * hx)) < 1e-6
    assert max(math.dist(path[i], path[i + 1]) for i in range(len(path) - 1)) <= 0.1 + 1e-9
    assert max(abs(k) for k in path_curvature(path)) <= limits.max_curvature_per_m * 1.02
    assert max(_curvature_rates(path)[1:-1]) <= limits.max_curvature_rate_per_m2 * 1.05
    # A plain U-turn: it never swings out beyond the two pass lines.
    assert min(-_across(a, p, heading) for p in path) >= -1e-9
    assert max(-_across(a, p, heading) for p in path) <= width + 1e-9


def test_smooth_path_is_an_omega_turn_for_the_paper_working_width():
    lim = turn_limits(VehicleParams(), 1.0)
    a = (0.0, 0.0)
    path = smooth_headland_path(a, 0.0, _boundary(a, 0.0), WIDTH_M, "left", lim)
    # It first swings away from the turn side, then loops beyond the next pass line.
    assert min(y for _, y in path) < -0.3
    assert max(y for _, y in path) > WIDTH_M + 0.3


def test_paper_path_exceeds_the_limits_and_the_smooth_one_does_not(limits):
    """The documented comparison: the paper's B-spline turns at R ≈ 0.53 m with curvature jumps,
    tighter than the ≈ 0.65 m the wheel angles allow (hence 52 cm lateral error in §4.2)."""
    a, heading = (0.0, 0.0), 0.0
    bnd = _boundary(a, heading)
    paper = paper_headland_path(headland_points(a, heading, bnd, WIDTH_M, "left"))
    smooth = smooth_headland_path(a, heading, bnd, WIDTH_M, "left", limits)
    paper_k = max(abs(k) for k in path_curvature(paper))
    smooth_k = max(abs(k) for k in path_curvature(smooth))
    assert paper_k == pytest.approx(1.886, abs=0.01)  # vertex of the 0.75 m × 0.75 m parabola
    assert paper_k > limits.max_curvature_per_m
    assert smooth_k <= limits.max_curvature_per_m * 1.02
    assert max(_curvature_rates(paper)) > 10 * limits.max_curvature_rate_per_m2
    # Same start, end and depth; about the same length.
    assert smooth[0] == paper[0]
    assert math.dist(smooth[-1], paper[-1]) < 1e-6
    assert _length(smooth) == pytest.approx(_length(paper), rel=0.05)


def test_smooth_path_raises_when_the_turn_does_not_fit(limits):
    # Starting 7.5 m past the boundary leaves 0.5 m for a turn that is 1.57 m deep.
    bnd = [(-7.5, -10.0), (-7.5, 10.0)]
    with pytest.raises(ValueError, match="does not cross the headland boundary ahead"):
        smooth_headland_path((0.0, 0.0), 0.0, bnd, WIDTH_M, "left", limits)
    # The boundary just ahead, but too little depth allowed past it.
    bnd = [(0.5, -10.0), (0.5, 10.0)]
    with pytest.raises(ValueError, match="the turn does not fit"):
        smooth_headland_path(
            (0.0, 0.0), 0.0, bnd, WIDTH_M, "left", limits, overshoot_m=0.0, extension_m=0.5
        )
    with pytest.raises(ValueError):
        smooth_headland_path((0.0, 0.0), 0.0, bnd, 0.0, "left", limits)


def test_smooth_path_generation_is_fast(limits):
    a = (0.0, 0.0)
    bnd = _boundary(a, 0.0, math.radians(20.0))
    fast = turn_limits(VehicleParams(), 1.0)
    best = math.inf
    for _ in range(5):
        t0 = time.perf_counter()
        smooth_headland_path(a, 0.0, bnd, WIDTH_M, "right", limits)
        smooth_headland_path(a, 0.0, bnd, WIDTH_M, "left", fast)
        best = min(best, (time.perf_counter() - t0) / 2)
    assert best < 0.020


def test_path_curvature_of_a_circle():
    r = 2.0
    pts = [(r * math.cos(t / 10), r * math.sin(t / 10)) for t in range(20)]
    assert path_curvature(pts) == pytest.approx([0.5] * 18)
    assert path_curvature(list(reversed(pts))) == pytest.approx([-0.5] * 18)
    assert path_curvature([(0.0, 0.0), (1.0, 0.0), (2.0, 0.0)]) == [0.0]


def test_headland_points_is_a_value():
    p = HeadlandPoints((0, 0), (1, 0), (2, 0), (0, 1), (1, 1), (2, 1))
    with pytest.raises(AttributeError):
        p.a = (5.0, 5.0)  # type: ignore[misc]


@pytest.mark.parametrize("speed", [0.3, 0.5, 1.0])
@pytest.mark.parametrize("skew", [0.0, 0.15, -0.3])
@pytest.mark.parametrize("turn", ["left", "right"])
def test_the_smooth_turn_is_at_least_as_long_as_its_floor_and_its_path_the_same_numbers(
    speed, skew, turn
):
    from rowpilot.planning.headland import smooth_headland, smooth_length_floor

    lim = turn_limits(VehicleParams(), speed)
    for heading in HEADINGS:
        a = (3.0, -2.0)
        bnd = _boundary(a, heading, skew)
        path = smooth_headland_path(a, heading, bnd, WIDTH_M, turn, lim)
        floor = smooth_length_floor(a, heading, bnd, WIDTH_M, turn, lim)
        length = sum(math.dist(p, q) for p, q in itertools.pairwise(path))
        # A floor, and near enough to tell a quicker turn from it (within 3 m).
        assert floor is not None and length - 3.0 < floor <= length
        parts = smooth_headland(a, heading, bnd, WIDTH_M, turn, lim)
        assert parts.points() == path
        assert parts.xy().tolist() == [list(p) for p in path]
    # A boundary of more than one segment: no floor.
    bent = [*bnd, (bnd[-1][0] + 5.0, bnd[-1][1] + 1.0)]
    assert smooth_length_floor(a, heading, bent, WIDTH_M, turn, lim) is None
