"""bruce-hold: a trivial joint-PD hold controller (stand posture), for bring-up and benchmarks.

Subscribes /joint_states; for every sample publishes a DIRECT_FORCE
/joint_commands that holds the ``stand`` keyframe, stamped with the sample's
stamp (what the sim's lockstep mode waits for). It is not the walking
controller: no balance, no gravity compensation.
"""

from __future__ import annotations

import sys

from bruce_common import ros_runtime
from bruce_common.params import Param, ParameterError, declare_and_load
from bruce_description import model as desc
from bruce_description.joint_command import MODE_DIRECT_FORCE

NODE_NAME = "bruce_hold"
HOLD_PARAMS = (
    Param("kp", "float", 60.0, "joint stiffness [N m/rad] (BEAR position-mode start-up gain)", min=0.0, max=500.0),
    Param("kd", "float", 1.0, "joint damping [N m s/rad]", min=0.0, max=20.0),
    Param("sensor_qos_reliable", "bool", False,
          "read /joint_states reliably: the sim's lockstep, where every sample counts "
          "(the launcher sets it for the sim). False: best effort, which takes the hardware's best-effort sensor "
          "streams (a reliable one blocked the BEAR bus thread 74 ms once, mid-run) and a reliable writer too"),
)


def hold_command(params_dir=None, robot=None):
    """The hold's actuator command (stand keyframe, params/hold.yaml's gains) for the in-process benches."""
    from pathlib import Path

    import numpy as np

    from bruce_common.params import load_node_params
    from bruce_description.joint_command import ActuatorCommand

    p = load_node_params(NODE_NAME, HOLD_PARAMS, Path(params_dir) / "hold.yaml" if params_dir else None)
    robot = robot or desc.default_model()
    n = desc.N_JOINTS
    return ActuatorCommand(MODE_DIRECT_FORCE, robot.stand_joint_positions, np.zeros(n), np.zeros(n),
                           np.full(n, p.kp), np.full(n, p.kd))


def main(argv=None) -> int:
    import rclpy
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    from bruce_common.ros_runtime import reliable_qos as _qos
    from bruce_msgs.msg import JointCommand

    argv = sys.argv if argv is None else argv
    error = ros_runtime.check_parameters({NODE_NAME: HOLD_PARAMS}, argv)
    if error:
        print(f"{NODE_NAME}: parameter error: {error}", file=sys.stderr)
        return 2
    stop = ros_runtime.init(argv)
    node = Node(NODE_NAME)
    try:
        p = declare_and_load(node, HOLD_PARAMS)
    except ParameterError as exc:
        print(f"{NODE_NAME}: parameter error: {exc}", file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    n = desc.N_JOINTS
    cmd = JointCommand(mode=MODE_DIRECT_FORCE, name=list(desc.JOINT_NAMES),
                       position=desc.default_model().stand_joint_positions.tolist(),
                       velocity=[0.0] * n, effort=[0.0] * n, kp=[p.kp] * n, kd=[p.kd] * n)
    pub = node.create_publisher(JointCommand, "joint_commands", _qos())

    def on_state(msg: JointState) -> None:
        cmd.header.stamp = msg.header.stamp
        pub.publish(cmd)

    node.create_subscription(JointState, "joint_states", on_state,
                             _qos() if p.sensor_qos_reliable else ros_runtime.sensor_qos())
    return ros_runtime.run_node(node, stop)


if __name__ == "__main__":
    raise SystemExit(main())
