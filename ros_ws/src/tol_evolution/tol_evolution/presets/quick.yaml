# Quick preset: the paper's experiment scaled down so both modes finish in minutes on a 2-core
# machine while learning still shows (every robot still learns over 30 brains).
#
# A configuration file may be partial: `base: paper` (the default) or `base: quick` names the
# preset it starts from, and every key it sets replaces the base's value (mappings merge key by
# key, lists are replaced whole); a file without `name` is named after its file.
#
# Trials per run: robots built = population + generations x offspring = 12 + 4 x 6 = 36
#   evolution_only:      36 robots x 3 targets                            =   108 trials
#   evolution_learning:  36 robots x (X + X x g = 6 + 6 x 4) x 3 targets  = 3,240 trials
# (about 0.15 s each at 20 s of simulated time: some 4 minutes of trials on 2 cores.)
base: paper
name: quick
evolution:
  population: 12
  offspring: 6
  generations: 4
learning:
  population: 6
  iterations: 4
trial:
  duration: 20.0
fitness:
  # The paper's 0.10 m in 50 s as a speed (2 mm/s): 0.04 m in 20 s, so slow robots still score.
  min_progress: 0.04
