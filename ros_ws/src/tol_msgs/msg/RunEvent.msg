# Something that happened to a run that is not a result: a worker that died, timed out or
# answered with an error, a batch sent again, a resume (topic /events).
string KIND_WORKER_FAILED=worker_failed
string KIND_BATCH_RETRIED=batch_retried
string KIND_RESUMED=resumed
string KIND_INFO=info

string kind
string worker
# The robot concerned, if any (0 when none; see has_robot).
bool has_robot
uint64 robot_id
string detail
