# A run small enough for integration tests: 4 + 2 x 2 = 8 robots, 3 s trials;
# with learning 4 + 4 x 2 = 12 brains per robot (36 trials).
base: quick
name: tiny
evolution:
  population: 4
  offspring: 2
  generations: 2
learning:
  population: 4
  iterations: 2
trial:
  duration: 3.0
fitness:
  # 3 s trials: let small progress count, so selection sees non-zero fitness.
  min_progress: 0.002
