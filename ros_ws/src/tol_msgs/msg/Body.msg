# A modular robot body (RoboGen subset: core, bricks, active hinges).
# Same content as a robot description file (JSON/YAML tree), flattened breadth-first.

# Free-form name, e.g. the file stem ("spider") or an individual's id.
string name
Module[] modules
