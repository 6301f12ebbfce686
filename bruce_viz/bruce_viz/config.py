"""Parameters of the viewing nodes (typed schemas, bruce_common.params) and the graph's topics."""

from bruce_common.params import Param

STATE_PUBLISHER_NODE = "bruce_state_publisher"
BRIDGE_NODE = "bruce_foxglove"
NODE_NAME = STATE_PUBLISHER_NODE  # scripts/gen_params_yaml.py's convention (params/state_publisher.yaml)

STATE_PUBLISHER_PARAMS = (
    Param("source", "str", "robot_state", "where the pose comes from: 'robot_state' (the joints and the base from "
          "the estimator's /robot_state at 100 Hz, base only while valid: a fifth of the messages of /joint_states "
          "at 500 Hz, which the robot's side would otherwise also send to the viewer) or 'joint_states' (the leg "
          "joints from /joint_states, odom -> base from /odom; the robot_state_publisher way, e.g. for a bag of "
          "the sensors only)",
          choices=("joint_states", "robot_state")),
    Param("publish_rate_hz", "float", 50.0, "rate of /tf (the newest /joint_states and /odom, decimated on a steady "
          "timer; a new joint state is needed for a new /tf) [Hz]", min=1.0, max=200.0),
    Param("marker_rate_hz", "float", 10.0, "rate of /footstep_markers (the newest /footstep_plan) [Hz]; 0 = no "
          "markers", min=0.0, max=100.0),
    Param("urdf_file", "str", "", "URDF published on /robot_description ('' = the one generated from the link "
          "table, bruce_description/urdf/bruce.urdf)"),
    Param("odom_frame", "str", "odom", "parent frame of the base in /tf (the estimator's /odom frame)"),
    Param("odom_timeout_s", "float", 0.5, "odom -> base is left out of /tf when /odom is older than this (wall "
          "time since it was received) [s]", min=0.0, max=60.0),
)

BRIDGE_PARAMS = (
    Param("host", "str", "127.0.0.1", "address the WebSocket server binds to (0.0.0.0: every interface, "
          "anyone on the network can read the robot's topics)"),
    Param("port", "int", 8765, "WebSocket port (0 = any free port)", min=0, max=65535),
    Param("poll_rate_hz", "float", 50.0, "the bridge takes the received messages of the topics that a client "
          "subscribed to at this rate (one wake-up per period, not one per message) [Hz]", min=1.0, max=1000.0),
    Param("newest_only_topics", "str_array", ["joint_states", "imu", "foot_contacts", "joint_commands"],
          "control-rate streams forwarded decimated: only the newest message per poll period"),
    Param("discover", "bool", True, "also advertise every other topic of the graph whose type is installed "
          "(rediscovered every second)"),
)

# The graph's topics and their types, advertised by the bridge from the start (relative names resolve in the
# bridge's namespace). Other topics are found by discovery.
GRAPH_TOPICS = {
    "/tf": "tf2_msgs/msg/TFMessage",
    "/tf_static": "tf2_msgs/msg/TFMessage",
    "robot_description": "std_msgs/msg/String",
    "joint_states": "sensor_msgs/msg/JointState",
    "imu": "sensor_msgs/msg/Imu",
    "foot_contacts": "bruce_msgs/msg/FootContacts",
    "joint_commands": "bruce_msgs/msg/JointCommand",
    "robot_state": "bruce_msgs/msg/RobotState",
    "odom": "nav_msgs/msg/Odometry",
    "footstep_plan": "bruce_msgs/msg/FootstepPlan",
    "footstep_markers": "visualization_msgs/msg/MarkerArray",
    "controller_status": "bruce_msgs/msg/ControllerStatus",
    "planner/status": "bruce_msgs/msg/ControllerStatus",
    "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
    "cmd_vel": "geometry_msgs/msg/Twist",
}
LATCHED_TOPICS = ("/tf_static", "robot_description")  # transient local: re-sent to every new subscriber
