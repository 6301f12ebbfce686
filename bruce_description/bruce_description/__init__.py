"""BRUCE robot model (MJCF for MuJoCo and Pinocchio), joint order, frames, limits, state and command contracts."""
