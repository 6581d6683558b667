# The outcome of one fast trial.

uint8 STATUS_OK=0
# The physics blew up (NaN state, absurd speed, robot leaving the ground): path ends there.
uint8 STATUS_UNSTABLE=1
# The body or brain could not be simulated (see error); path empty.
uint8 STATUS_INVALID=2

string id
uint32 brain_index
geometry_msgs/Point target
uint8 status
# Human-readable reason when status != STATUS_OK.
string error
# Core pose every 0.2 s (sample_period), the first at the start.
PathSample[] path
float64 sample_period
# Sum of distances between consecutive samples, metres.
float64 path_length
# Simulated seconds actually run and wall-clock seconds it took.
float64 sim_time
float64 wall_time
# Which worker ran it (node's fully qualified name).
string worker
