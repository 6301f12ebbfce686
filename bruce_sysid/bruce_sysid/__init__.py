"""System identification of the mass-inertial parameters (paper III.D, eq. 1)."""
