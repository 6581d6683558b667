# One trial of an evolutionary run, as recorded in the run's bag (topic /trials).
# Key: (robot_id, phase, iteration, candidate, target_index) is unique within a run.

string PHASE_INHERITED=inherited
string PHASE_LEARNING=learning

uint64 robot_id
uint32 generation
# inherited: the brain the robot was born with; learning: a brain RevDEknn proposed.
string phase
# RevDEknn iteration (0 = the initial population) and the candidate's index in that ask.
uint32 iteration
uint32 candidate
# The CPG weights assessed (internal weights, then coupling; see Brain.msg).
float64[] weights
uint32 target_index
float64 target_direction  # radians
# Equation 8 terms of this trial and its fitness (0 for a trial that did not run to the end).
float64 beta
float64 alpha
float64 theta
float64 gamma
float64 fitness
# The simulator's answer: path, path length, status, worker, wall time.
TrialResult result
