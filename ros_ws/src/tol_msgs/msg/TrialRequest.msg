# A batch of fast in-process trials: every brain on the same body toward every target.
# Results come back brain-major: result k is brain k // len(targets), target k % len(targets).

# Caller's id for the batch (echoed in the results), e.g. "robot-17/gen-3/learning".
string id
Body body
Brain[] brains
# Target points in the world frame (z ignored).
geometry_msgs/Point[] targets
# Simulated seconds per trial (the paper: 50).
float64 duration
