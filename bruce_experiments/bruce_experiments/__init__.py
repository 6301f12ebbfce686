"""The `bruce` command line and what it runs beyond bringing the robot up: scenarios, the in-process runner,
benchmarks, calibration, sweeps, fault injection, gait diagnostics, the simulated sysid run, bag plots."""
