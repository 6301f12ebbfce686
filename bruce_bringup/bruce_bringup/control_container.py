"""bruce-control: the state estimator, the footstep planner and the whole-body controller as three rclpy
nodes in one process (a component container), the estimate and the plan handed over in memory.

Each node keeps its name, its parameters (pass the three parameter files), its topics, services and
diagnostics; /robot_state and /footstep_plan are still published, for tools and other nodes. What the
container removes is DDS on the control loop: per joint-state sample the tick is the in-process runner's
(bruce_experiments.inproc), in the same order and on the same objects:

    estimate -> WBC tick (on the latest plan) -> /joint_commands -> replan (when due, at replan_rate_hz of
    the robot's time; the next tick follows it) -> /footstep_plan -> /robot_state

so a lockstep graph computes what the in-process runner computes, whatever the machine's load, and the
sensors' arrival to the command's departure is one process. Measured here (`bruce bench ros`), a DDS
message costs ~0.1 ms of CPU to receive and ~0.1 ms to publish; at 500 Hz the separate-process graph spent
most of its 2 ms period in transport.

    bruce-control --ros-args --params-file params/estimator.yaml --params-file params/planner.yaml \\
                             --params-file params/wbc.yaml --params-file params/common.yaml
"""

from __future__ import annotations

import sys

from bruce_common import ros_runtime
from bruce_common.params import ParameterError
from bruce_common.timing import CTRL_END, Housekeeping

NAME = "bruce_control"
SLACK_USE = 0.9  # reports may use the control period up to this fraction of it after the tick's input came


class ControlContainer:
    def __init__(self):
        from bruce_estimator.node import EstimatorNode
        from bruce_planner.node import PlannerNode
        from bruce_wbc import modes
        from bruce_wbc.node import WbcNode

        # the nodes' periodic reports run in the slack of the control period, one per tick, after its command
        self.housekeeping = Housekeeping()
        self.est = EstimatorNode(composed=True, housekeeping=self.housekeeping)
        self.planner = PlannerNode(state_topic=False, housekeeping=self.housekeeping)
        self.wbc = WbcNode(state_topic=False, housekeeping=self.housekeeping)
        self.housekeeping.start_backstop(self.wbc.node)  # no ticks (a stalled sensor stream): reports still go out
        self._walking = modes.WALKING
        self.period = 1.0 / self.wbc.p.control_rate_hz
        self.est.on_estimate = self.on_estimate
        self.est.on_repeat = self.wbc.republish
        self.est.trace = self.housekeeping.trace = self.trace = self.wbc.trace
        if self.trace is not None:
            self.trace.watch_gc()
        self.nodes = [self.est.node, self.planner.node, self.wbc.node]

    def on_estimate(self, est, stamp) -> None:
        """The control tick on one estimate: the command (on the latest plan), then the replan (if due) that the
        next tick follows, then the plan's message. The planner is off the critical path: its plan reaches the
        controller one control period after the state it was computed from, in every mode of running."""
        ctrl = self.wbc.controller
        self.wbc.on_state_data(est, stamp)
        plan = self.planner.plan_on(est, walking=est.valid and ctrl.mode == self._walking)
        if plan is not None:
            ctrl.set_plan(plan, est.time)
            self.planner.publish(plan, stamp)
        if self.trace is not None:
            self.trace.mark(CTRL_END, stamp.sec * 1_000_000_000 + stamp.nanosec)
        # a report only if it fits before the next tick's sensors are due (one period after this tick's came)
        self.housekeeping.run_one(self.est.input_wall_time + SLACK_USE * self.period)


def main(argv=None) -> int:
    import rclpy

    from bruce_estimator.config import ESTIMATOR_PARAMS
    from bruce_estimator.config import NODE_NAME as EST
    from bruce_planner.config import NODE_NAME as PLAN
    from bruce_planner.config import PLANNER_PARAMS
    from bruce_wbc.config import NODE_NAME as WBC
    from bruce_wbc.config import WBC_PARAMS

    error = ros_runtime.check_parameters({EST: ESTIMATOR_PARAMS, PLAN: PLANNER_PARAMS, WBC: WBC_PARAMS}, argv)
    if error:
        print(f"{NAME}: parameter error: {error}", file=sys.stderr)
        return 2
    stop = ros_runtime.init(argv)
    try:
        c = ControlContainer()
    except ParameterError as exc:
        print(f"{NAME}: parameter error: {exc}", file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    ros_runtime.apply_realtime(c.wbc.p, c.wbc.log)  # the process's settings: the WBC node's parameters
    return ros_runtime.run_nodes(c.nodes, stop, before_shutdown=c.wbc.on_shutdown)


if __name__ == "__main__":
    raise SystemExit(main())
