"""The support polygon (bruce_wbc.support) against hand-computed cases."""

import numpy as np
import pytest

from bruce_wbc import support

# two line feet 0.1 m apart, toe 0.05 m ahead and heel 0.035 m behind the ankle (bruce_robot.md)
FEET = np.array([[0.05, 0.05], [-0.035, 0.05], [0.05, -0.05], [-0.035, -0.05]])


def test_hull_is_counter_clockwise_and_drops_inner_and_collinear_points():
    pts = np.vstack([FEET, [[0.0, 0.0], [0.05, 0.0]]])  # the middle, and a point on the toe edge
    h = support.convex_hull(pts)
    assert {tuple(p) for p in h} == {tuple(p) for p in FEET}
    area2 = sum(h[i, 0] * h[(i + 1) % 4, 1] - h[(i + 1) % 4, 0] * h[i, 1] for i in range(4))
    assert area2 == pytest.approx(2 * 0.085 * 0.1)  # positive: counter-clockwise


@pytest.mark.parametrize("point, expected", [
    ((0.0, 0.0), 0.035),  # the nearest edge is the heel line, 0.035 m behind
    ((0.04, 0.0), 0.01),  # 1 cm behind the toe line
    ((0.06, 0.0), -0.01),  # 1 cm ahead of it: outside
    ((0.0, 0.07), -0.02),  # 2 cm beyond the left foot
    ((0.06, 0.06), -np.hypot(0.01, 0.01)),  # beyond a corner: the distance to the corner
])
def test_signed_distance_is_positive_inside_and_negative_outside(point, expected):
    assert support.signed_distance(point, support.convex_hull(FEET)) == pytest.approx(expected)


def test_one_line_foot_has_no_inside():
    assert support.signed_distance((0.0, 0.05), support.convex_hull(FEET[:2])) == pytest.approx(0.0)
    assert support.signed_distance((0.0, 0.0), support.convex_hull(FEET[:2])) == pytest.approx(-0.05)


def test_inset_point_keeps_an_inner_point_and_brings_others_margin_inside():
    h = support.convex_hull(FEET)
    assert support.inset_point((0.0, 0.01), h, 0.02).tolist() == pytest.approx([0.0, 0.01])
    # 1 cm behind the toe line, 2 cm wanted: moved 1 cm back, sideways unchanged
    assert support.inset_point((0.04, 0.01), h, 0.02).tolist() == pytest.approx([0.03, 0.01])
    # beyond the front-left corner: onto the shrunk polygon's corner
    assert support.inset_point((0.2, 0.2), h, 0.02).tolist() == pytest.approx([0.03, 0.03])
    # a margin larger than half the polygon: its middle
    assert support.inset_point((0.2, 0.0), h, 0.06).tolist() == pytest.approx([0.0075, 0.0])
