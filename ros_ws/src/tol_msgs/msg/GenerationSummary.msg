# One generation of an evolutionary run.
uint32 generation
uint64[] population
float64 mean_fitness
float64 max_fitness
# Robots built (evolutionary trials) and brains assessed (learning trials) so far.
uint64 robots_built
uint64 evaluations
