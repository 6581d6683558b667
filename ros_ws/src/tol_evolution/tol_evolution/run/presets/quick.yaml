# Quick preset: the paper's experiment scaled down so the main job (both methods x 5 seeds)
# finishes in about half an hour on a 2-core machine while learning still shows (every robot
# learns over 30 brains).
#
# A configuration file may be partial: `base: paper` (the default) or `base: quick` names the
# preset it starts from, and every key it sets replaces the base's value (mappings merge key by
# key, lists are replaced whole); a file without `name` is named after its file.
#
# Trials per run: robots built = population + generations x offspring = 12 + 4 x 6 = 36
#   evolution_only:      36 robots x 3 targets                            =   108 trials
#   evolution_learning:  36 robots x (X + X x g = 6 + 6 x 4) x 3 targets  = 3,240 trials
# Trials last 30 s, not 50: long enough to steer (a robot that turns at 7 deg/s, as the lizard
# example does with one side slowed, needs about 20 s to face the target 150 deg behind its
# start heading), short enough for the budget (docs/analysis.md, "The quick preset").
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
  duration: 30.0
fitness:
  # The paper's 0.10 m in 50 s as a speed (2 mm/s): 0.06 m in 30 s.
  min_progress: 0.06
