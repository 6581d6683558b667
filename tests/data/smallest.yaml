# The smallest run that still evolves and learns: 4 + 2 = 6 robots over one offspring
# generation, 4 + 4 = 8 brains each with learning (24 trials a robot), 2 s trials. For tests of
# whole commands whose subject is what they write, not how the robots do (test_ablation).
base: quick
name: smallest
evolution:
  population: 4
  offspring: 2
  generations: 1
learning:
  population: 4
  iterations: 1
trial:
  duration: 2.0
fitness:
  min_progress: 0.002
