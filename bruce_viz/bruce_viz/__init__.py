"""Seeing the robot the way ROS users do: URDF on /robot_description, /tf, footstep markers, Foxglove."""
