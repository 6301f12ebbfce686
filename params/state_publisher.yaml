# bruce_state_publisher: generated from bruce_viz.config.STATE_PUBLISHER_PARAMS by scripts/gen_params_yaml.py; edit values here.
bruce_state_publisher:
  ros__parameters:
    source: "robot_state"  # where the pose comes from: 'robot_state' (the joints and the base from the estimator's /robot_state at 100 Hz, base only while valid: a fifth of the messages of /joint_states at 500 Hz, which the robot's side would otherwise also send to the viewer) or 'joint_states' (the leg joints from /joint_states, odom -> base from /odom; the robot_state_publisher way, e.g. for a bag of the sensors only)
    publish_rate_hz: 50.0  # rate of /tf (the newest /joint_states and /odom, decimated on a steady timer; a new joint state is needed for a new /tf) [Hz]
    marker_rate_hz: 10.0  # rate of /footstep_markers (the newest /footstep_plan) [Hz]; 0 = no markers
    urdf_file: ""  # URDF published on /robot_description ('' = the one generated from the link table, bruce_description/urdf/bruce.urdf)
    odom_frame: "odom"  # parent frame of the base in /tf (the estimator's /odom frame)
    odom_timeout_s: 0.5  # odom -> base is left out of /tf when /odom is older than this (wall time since it was received) [s]
