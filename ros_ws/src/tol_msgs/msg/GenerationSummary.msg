# One generation of an evolutionary run (topic /generations).
uint32 generation
# Ids of the population after survivor selection.
uint64[] population
float64 mean_fitness
float64 max_fitness
# Robots built (evolutionary trials) and brains assessed (learning trials) so far; trials =
# simulations run (assessments x targets).
uint64 robots_built
uint64 evaluations
uint64 trials
