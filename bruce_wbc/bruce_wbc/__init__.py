"""Weighted-QP inverse-dynamics whole-body controller of BRUCE (paper V) as a ROS 2 node."""
