# One robot of an evolutionary run (written by the evolution node, read by analysis).
uint64 id
uint64[] parents
uint32 generation
# Serialized CPPN genomes (JSON text), lossless.
string body_genome
string brain_genome
Body body
# Fitness of the inherited brain and of the learned brain (equal in Evolution Only).
float64 inherited_fitness
float64 learned_fitness
float64 learning_delta
# Morphological descriptors as names and values (size, bricks, hinges, proportion, limbs,
# symmetry, branching, ...).
string[] descriptor_names
float64[] descriptor_values
