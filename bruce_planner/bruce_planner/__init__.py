"""DCM footstep planner of BRUCE with step location and timing adaptation (paper IV) as a ROS 2 node."""
