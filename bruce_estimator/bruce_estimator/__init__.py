"""Complementary-filter state estimator of BRUCE (paper III.C) as a ROS 2 node."""
