"""/footstep_plan (bruce_msgs/FootstepPlan) drawn as visualization_msgs/MarkerArray (RViz and Foxglove).

Namespaces: ``stance`` the current stance foot (p_0), ``footholds`` the planned footholds p_1..p_N (feet
alternate from the stance side), ``dcm_targets`` the DCM at each touchdown (xi_k = p_k + b_k), ``path``
a line through p_0..p_N, ``timing`` the adapted step duration T* over the stance foot. Each array
starts with a DELETEALL so that a shorter plan leaves nothing behind; an invalid plan draws nothing.
"""

from __future__ import annotations

import math

FOOT_LENGTH, FOOT_WIDTH, FOOT_THICKNESS = 0.085, 0.03, 0.004  # m (line feet: the toe-heel length)
COLOURS = {"left": (0.2, 0.4, 0.9, 0.8), "right": (0.9, 0.25, 0.2, 0.8), "stance": (0.1, 0.8, 0.2, 0.9),
           "dcm": (1.0, 0.8, 0.0, 0.9), "path": (0.8, 0.8, 0.8, 0.6), "text": (1.0, 1.0, 1.0, 1.0)}
STANCE_LEFT = 0


def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


def plan_markers(plan, yaw: float = 0.0):
    """The MarkerArray of a FootstepPlan message (frame and stamp of its header). ``yaw``: heading of the
    foot boxes (the base's yaw in the plan's frame)."""
    from geometry_msgs.msg import Point
    from visualization_msgs.msg import Marker, MarkerArray

    out = MarkerArray()
    out.markers.append(Marker(header=plan.header, action=Marker.DELETEALL))
    if not plan.valid:
        return out
    qz, qw = math.sin(0.5 * yaw), math.cos(0.5 * yaw)

    def marker(ns: str, mid: int, kind: int, colour: str, x: float, y: float, z: float, size) -> Marker:
        m = Marker(header=plan.header, ns=ns, id=mid, type=kind, action=Marker.ADD)
        m.pose.position.x, m.pose.position.y, m.pose.position.z = x, y, z
        m.pose.orientation.z, m.pose.orientation.w = qz, qw
        m.scale.x, m.scale.y, m.scale.z = size
        m.color.r, m.color.g, m.color.b, m.color.a = COLOURS[colour]
        return m

    foot = (FOOT_LENGTH, FOOT_WIDTH, FOOT_THICKNESS)
    p0 = plan.stance_foot
    if not _finite(p0.x, p0.y, p0.z):
        return out
    out.markers.append(marker("stance", 0, Marker.CUBE, "stance", p0.x, p0.y, p0.z + 0.5 * FOOT_THICKNESS, foot))
    path = marker("path", 0, Marker.LINE_STRIP, "path", 0.0, 0.0, 0.0, (0.005, 0.0, 0.0))
    path.pose.orientation.z, path.pose.orientation.w = 0.0, 1.0
    path.points.append(Point(x=p0.x, y=p0.y, z=p0.z))
    stance_left = plan.stance_side == STANCE_LEFT
    for k, p in enumerate(plan.footholds):
        if not _finite(p.x, p.y, p.z):
            break
        swing_left = not stance_left if k % 2 == 0 else stance_left  # p_1 is the swing foot's
        out.markers.append(marker("footholds", k, Marker.CUBE, "left" if swing_left else "right",
                                  p.x, p.y, p.z + 0.5 * FOOT_THICKNESS, foot))
        path.points.append(Point(x=p.x, y=p.y, z=p.z))
        if k < len(plan.dcm_offsets):
            b = plan.dcm_offsets[k]
            if _finite(b.x, b.y):
                out.markers.append(marker("dcm_targets", k, Marker.SPHERE, "dcm", p.x + b.x, p.y + b.y, p.z + 0.01,
                                          (0.02, 0.02, 0.02)))
    if len(path.points) > 1:
        out.markers.append(path)
    if _finite(plan.step_duration, plan.elapsed):
        text = marker("timing", 0, Marker.TEXT_VIEW_FACING, "text", p0.x, p0.y, p0.z + 0.08, (0.0, 0.0, 0.03))
        text.text = f"T* {plan.step_duration:.3f} s  t {plan.elapsed:.3f} s  step {plan.step_count}"
        out.markers.append(text)
    return out
