"""BRUCE robot model (MJCF for MuJoCo and Pinocchio), joint order, frames, limits, shared parameter handling."""
