"""What every BRUCE package shares that is not the robot model: parameters, ROS runtime, environment, QP."""
