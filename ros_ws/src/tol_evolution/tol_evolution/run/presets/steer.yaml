# Steer preset: the quick preset at the scale where evolution finds bodies the paper's steering
# policy can turn and learning steers them (issue 7; docs/analysis.md, "The steer scale").
# About 5x the quick preset's trials per Evolution + Learning run: 30-60 minutes per run on
# 2 cores (4-7 trials/s, as this VM's speed varied), so a campaign of 5 seeds of both methods
# takes 2.5-5 hours on one 2-core machine, or spread it over more hosts (docs/scale.md, "Several
# machines").
#
# Trials per run: robots built = 24 + 6 x 12 = 96
#   evolution_only:      96 robots x 3 targets                                =    288 trials
#   evolution_learning:  96 robots x (X + X x g = 10 + 10 x 5) x 3 targets    = 17,280 trials
#                        at most (a jointless body needs one brain)
base: quick
name: steer
evolution:
  population: 24
  offspring: 12
  generations: 6
learning:
  population: 10
  iterations: 5
