"""bruce_planner.core.Plan <-> bruce_msgs/FootstepPlan (no rclpy import: the functions take the message
object). The planner node publishes with ``plan_to_msg``; the WBC node rebuilds the same Plan with
``plan_from_msg``, so the controller follows exactly what the in-process runner hands it."""

from __future__ import annotations

import numpy as np

from bruce_common.rosenv import to_ros_time
from bruce_description.state import stamp_seconds

from .core import LEFT, RIGHT, Plan


def plan_to_msg(plan: Plan, msg, point_type, vector_type) -> None:
    """Fill a FootstepPlan (header stamp and frame are the caller's)."""
    msg.valid = bool(plan.usable)
    msg.stance_side = msg.STANCE_LEFT if plan.stance == LEFT else msg.STANCE_RIGHT
    msg.phase_start = to_ros_time(plan.phase_start)
    msg.elapsed, msg.step_duration = float(plan.elapsed), float(plan.duration)
    msg.nominal_duration = float(plan.nominal_duration)
    sf = plan.stance_foot
    msg.stance_foot = point_type(x=float(sf[0]), y=float(sf[1]), z=float(sf[2]))
    msg.footholds = [point_type(x=float(f[0]), y=float(f[1]), z=float(f[2])) for f in plan.footholds]
    msg.dcm_offsets = [vector_type(x=float(b[0]), y=float(b[1]), z=0.0) for b in plan.offsets]
    msg.omega = float(plan.omega)
    msg.step_count = int(plan.step_count)
    msg.touchdown = bool(plan.touchdown)
    vx, vy, wz = (float(v) for v in plan.command)
    msg.command.linear.x, msg.command.linear.y, msg.command.angular.z = vx, vy, wz


def plan_from_msg(msg) -> Plan:
    """The Plan a FootstepPlan carries (an invalid message gives a Plan with valid = False)."""
    n = len(msg.footholds)
    return Plan(valid=bool(msg.valid), stance=LEFT if msg.stance_side == msg.STANCE_LEFT else RIGHT,
                phase_start=stamp_seconds(msg.phase_start), elapsed=float(msg.elapsed),
                duration=float(msg.step_duration), nominal_duration=float(msg.nominal_duration),
                stance_foot=np.array((msg.stance_foot.x, msg.stance_foot.y, msg.stance_foot.z)),
                footholds=np.array([(f.x, f.y, f.z) for f in msg.footholds]).reshape(n, 3),
                offsets=np.array([(b.x, b.y) for b in msg.dcm_offsets]).reshape(len(msg.dcm_offsets), 2),
                omega=float(msg.omega), step_count=int(msg.step_count), touchdown=bool(msg.touchdown),
                command=np.array((msg.command.linear.x, msg.command.linear.y, msg.command.angular.z)))
