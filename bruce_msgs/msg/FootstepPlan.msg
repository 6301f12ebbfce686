# Output of the DCM footstep planner (bruce_planner), world frame.
uint8 STANCE_LEFT=0
uint8 STANCE_RIGHT=1

std_msgs/Header header
bool valid
uint8 stance_side
builtin_interfaces/Time phase_start      # when the current single-stance phase began
float64 elapsed                          # time since phase_start [s]
float64 step_duration                    # adapted duration T* of the current step [s]
float64 nominal_duration                 # T_nom [s]
geometry_msgs/Point stance_foot          # p_0, current stance foot (CoP) [m]
geometry_msgs/Point[] footholds          # p_1..p_N [m]
geometry_msgs/Vector3[] dcm_offsets      # b_1..b_N = xi_k - p_k [m]
float64 omega                            # [1/s]
uint32 step_count                        # completed steps since walking started
bool touchdown                           # this plan was published at a touchdown (stance switch)
geometry_msgs/Twist command              # the smoothed velocity command the gait follows (heading frame)
