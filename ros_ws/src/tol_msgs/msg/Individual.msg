# One robot of an evolutionary run (topic /individuals), written once its fitness is known.
uint64 id
uint64[] parents
uint32 generation
# Serialized CPPN genomes (JSON text), lossless.
string body_genome
string brain_genome
Body body
# The inherited brain's weights and the brain whose fitness counts (the learned one in
# Evolution + Learning, the inherited one in Evolution Only).
float64[] inherited_weights
float64[] best_weights
# Fitness of the inherited brain and of the learned brain (equal in Evolution Only), and
# learned - inherited.
float64 inherited_fitness
float64 learned_fitness
float64 learning_delta
# Brains assessed for this robot (1 in Evolution Only; X + X * iterations with learning) and
# trials run (assessments x targets).
uint32 assessments
uint32 trials
# Why the robot scored 0 without a normal assessment (a body that cannot be simulated, ...).
string failure
# Morphological descriptors as names and values (size, bricks, hinges, proportion, limbs,
# symmetry, branching, ...).
string[] descriptor_names
float64[] descriptor_values
