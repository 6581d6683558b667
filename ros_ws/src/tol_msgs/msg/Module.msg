# One module of a robot body. A body is a tree rooted at the core; messages cannot recurse,
# so Body.msg lists the modules in breadth-first order and each names its parent by index.

string TYPE_CORE=core
string TYPE_BRICK=brick
string TYPE_HINGE=hinge

# Index of the parent in Body.modules; -1 for the core (always modules[0]).
int32 parent
# Face of the parent this module is attached to: front/back/left/right (core),
# front/left/right (brick), front (hinge). Empty for the core.
string face
# core, brick or hinge.
string type
# Roll about the axis pointing away from the parent, in degrees: 0 or 90 (180/270 accepted).
int32 rotation
