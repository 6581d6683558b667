# What a trial worker (sim_node) is doing. Published on <namespace>/worker_status about once a
# second (parameter status_period), also while it serves a run_trials request, so that an
# experiment can tell a busy worker from a hung or unreachable one.

builtin_interfaces/Time stamp   # wall-clock time of this report
string node                     # the worker's fully qualified node name
bool busy                       # serving a run_trials request now
string request_id               # the request being served ('' when idle)
uint32 trials_done              # trials of that request finished so far
uint32 trials_total             # trials that request asks for
uint64 steps                    # physics steps simulated since the node started: grows while it works
float64 physics_rate            # Hz (steps / physics_rate = simulated seconds)
