# One sample of the core's planar pose during a trial (world frame odom).
float64 t        # seconds since the start of the trial
float64 x        # metres
float64 y        # metres
float64 heading  # radians, counter-clockwise from +x, of the core's forward axis
