"""Operator tools of the BRUCE stack: the MCAP recorder and player, teleoperation, the live status view and
the topic monitor they share (no dependency on the bringup package)."""
