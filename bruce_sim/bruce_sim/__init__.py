"""MuJoCo simulation of BRUCE as a ROS 2 node, interchangeable with the BEAR hardware driver."""
