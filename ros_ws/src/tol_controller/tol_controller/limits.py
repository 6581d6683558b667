"""The active hinge's limits: how far, how hard and how fast its servo turns.

One home for these physical facts: the controller clips its commands to ``JOINT_LIMIT``, the
simulator's servo model and the URDF take all three, and tol_hardware maps +-JOINT_LIMIT onto
a servo's calibrated pulse range (docs/physics.md, "The model"). Plain numbers, no imports of
the rest of the project, so every layer can use them.
"""

from __future__ import annotations

import math

# The hinge turns +-45 degrees either side of straight (docs/physics.md).
JOINT_LIMIT = math.radians(45.0)
# The active hinge's servo: max effort (N m) and speed (rad/s).
SERVO_MAX_EFFORT = 0.1766
SERVO_MAX_VELOCITY = 5.236
