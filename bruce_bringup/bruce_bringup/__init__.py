"""Bringing the robot up: the launcher, the graph profiles (sim, hw, fake-hw) as data, bruce-control (the
estimator, planner and WBC nodes in one process) and bruce-hold. No dependency on the experiments or the tools."""
