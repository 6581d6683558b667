# Paper preset: Luo et al., "The Effects of Learning in Morphologically Evolving Robot Systems"
# (Table 2 "Main experiment parameters", Table 1 RevDEknn, the text), and the authors' code where
# the paper is silent (docs/decisions.md, docs/evolution.md). This file is complete: it is the
# root every other configuration starts from.
#
# Your own file may be partial: `base: paper` (the default) or `base: quick` names the preset it
# starts from, and every key it sets replaces the base's value (mappings merge key by key, lists
# are replaced whole); a file without `name` is named after its file. The run mode
# (evolution_only | evolution_learning) is chosen on the command line, not here.
#
# Trials per run: robots built = population + generations x offspring = 100 + 30 x 50 = 1600
#   evolution_only:      1600 robots x 3 targets                                =   4,800
#   evolution_learning:  1600 robots x (X + X x g = 10 + 10 x 10) x 3 targets   = 528,000
# (the paper counts (50 + 50 x 30) robots and 100 brains per robot: 4,650 and 465,000.)
name: paper
evolution:
  population: 100        # mu
  offspring: 50          # lambda
  generations: 30        # offspring rounds after the initial population
  tournament: 2          # binary tournaments, with replacement
  crossover_prob: 0.8
  mutation_prob: 0.8
  survivors: paper       # paper: best mu - lambda parents + all offspring; tournament: authors' code
learning:                # RevDEknn
  population: 10         # X
  scaling: 0.5           # F
  crossover: 0.9         # CR
  neighbours: 3          # K
  iterations: 10         # g
  clip_initial: false    # the authors did not clip the first population's perturbations
  # lower, upper and init_sigma derive from genome.gait_scale (the learner's box is the
  # genome's weight range; the perturbations are N(0, 1) in CPPN-output units, i.e. sigma 2 in
  # weights for the authors' scale). A file that sets them apart from it is refused.
trial:
  duration: 50.0         # s per trial
  target_directions_deg: [0.0, 120.0, 240.0]
  target_distance: 10.0  # m
physics:                 # tol_sim.world.PhysicsSettings (docs/physics.md)
  physics_rate: 120.0    # Hz, with 30 solver iterations at most (240 Hz and 10 until issue 24)
  servo_gain: 7.2        # 1/s: the authors' servo, joint velocity = 0.9 error / 0.125 s
  start_heading: 90.0    # deg: the authors' robot faced world +y (targets at -90, +30, +150)
  solver_iterations: 30
  solver_residual: 0.001 # m/s: the solver stops early below it (PyBullet's 1e-7 until issue 24)
  contact_threshold: 0.002
  friction: 1.0
controller:              # tol_controller.controller.ControllerSettings
  control_rate: 8.0
  integrator: rk4
  steering_exponent: 7.0
fitness:                 # tol_evolution.run.fitness.FitnessParams, equation 8
  omega: 0.01
  epsilon: 1.0e-10
  min_progress: 0.10
  # How a robot's fitness combines its three targets: mean (the paper's and the authors'), min
  # (the worst target decides) or signed (the mean, progress away from a target counted against
  # it; docs/decisions.md, "Fitness"). Learning and selection both use it.
  aggregate: mean
genome:
  max_modules: 10        # including the core
  choose: highest        # the highest CPPN output wins (the authors' code: lowest)
  # Gait scale: how a brain CPPN output o in [-1, 1] becomes a CPG weight. authors: 2o - 1
  # (weights in [-3, 1], the authors' code); symmetric: 3o ([-3, 3]); unit: o ([-1, 1]); or an
  # explicit range [low, high]. One CPG oscillates at |w| rad/s: this sets how fast gaits are.
  gait_scale: authors
  neat:                  # CPPN mutation (the authors' MultiNEAT settings; cppn.NeatParams)
    add_connection: 0.08
    add_node: 0.01
    weight_mutation: 0.90
    activation_mutation: 0.03
    weight_sigma: 0.2
    weight_replace: 0.1
    max_weight: 8.0
    start_mutations: 10
record:                  # what each /trials record keeps (bag size: docs/evolution.md)
  path_every: 1          # every k-th 0.2 s path sample and the last; 0: none. 1 keeps all
