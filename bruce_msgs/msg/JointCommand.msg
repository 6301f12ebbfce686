# One command for the leg actuators, the same for the MuJoCo sim and the BEAR bus.
# Per joint, in the order of `name`, the actuator applies (BEAR direct-force mode):
#   tau = kp * (position - q) + kd * (velocity - dq) + effort
# saturated at the actuator torque limit.

uint8 MODE_DAMPING=0       # tau = -kd_damp * dq, all other fields ignored (safe state)
uint8 MODE_DIRECT_FORCE=1  # joint PD + feed-forward torque, as above
uint8 MODE_POSITION=2      # joint PD only (effort ignored)

std_msgs/Header header     # stamp: time the command was computed
uint8 mode
string[] name              # joint names; must match the robot's leg joints
float64[] position         # q_ref [rad]
float64[] velocity         # dq_ref [rad/s]
float64[] effort           # tau_ff [N m]
float64[] kp               # [N m/rad]
float64[] kd               # [N m s/rad]
