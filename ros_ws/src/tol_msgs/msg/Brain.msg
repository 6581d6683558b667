# CPG weights for one body: one oscillator per active hinge, coupled between neighbours
# (Manhattan grid distance <= 2). Self-describing so it can be checked against its body.

# Joint names in controller order (one CPG each).
string[] joints
# Internal weight w_i of each joint's CPG (x <-> y), same order as joints.
float64[] internal
# Neighbour pairs (pair_first[k], pair_second[k]) as indices into joints, first < second.
uint32[] pair_first
uint32[] pair_second
# Coupling weight w_ij between x neurons of each pair (w_ji = -w_ij).
float64[] coupling
