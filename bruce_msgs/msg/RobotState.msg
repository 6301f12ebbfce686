# Estimated state of the robot (bruce_estimator). World frame is the odometry frame
# (REP-103/105: x forward, y left, z up); it drifts in yaw and position.
std_msgs/Header header               # frame_id: "odom"
bool valid                           # false: inputs stale or rejected; do not control on it
string reason                        # why it is invalid (empty when valid)
geometry_msgs/Pose base_pose         # torso (base_link) pose in the world frame [m, quaternion]
geometry_msgs/Twist base_twist       # torso linear [m/s] and angular [rad/s] velocity, world frame
string[] joint_name
float64[] q                          # joint positions [rad]
float64[] dq                         # joint velocities [rad/s]
bool left_contact                    # contact state used by the estimator (toe or heel closed)
bool right_contact
geometry_msgs/Point com_position     # whole-body CoM, world frame [m]
geometry_msgs/Vector3 com_velocity   # [m/s]
geometry_msgs/Point dcm              # xi = c + dc/omega (horizontal), z holds the CoM height [m]
float64 omega                        # LIPM natural frequency sqrt(g / c_z) [1/s]
