"""Morphological descriptors of a body (the authors' definitions, in grid cells); the
`describe` command (tol_evolution.cli.describe) prints them as JSON.

Every module occupies one integer grid cell (tol_controller.body; the core at the origin, z up).
With m modules (core included):

- size = m; bricks; hinges.
- proportion = shorter / longer side of the x-y bounding rectangle, a side = max - min + 1.
- limbs = leaves / l_max, leaves = non-core modules with no child, l_max = m - 1 for m < 6,
  else 2 floor((m - 6) / 3) + ((m - 6) mod 3) + 4; 0 when l_max = 0 (a lone core).
- symmetry = max(mirror_x, mirror_y). mirror_x is the fraction of the modules off the mirror's
  axis (x != 0) whose mirror cell (-x, y, z) holds a module; mirror_y likewise for y -> -y.
  A mirror with no off-axis module scores ``no_off_axis_symmetry`` (default 0, as the authors'
  code: a straight snake along y scores 0 although it is mirror-symmetric about its own axis;
  pass 1.0 to count such a mirror as perfect).
- branching = (bricks with all 3 faces used + the core if all 4 are used) / floor((m - 2) / 3),
  0 when m < 5.

Extras: width, length, height (bounding box in cells along grid x, y, z: x right, y forward),
leaves, branching_modules, joints_vertical (hinges whose axis is vertical), mirror_x, mirror_y.
Note "height" is the z extent, not the y extent Revolve's 2-D renderer calls height.

Each call works from the body alone, with sets of cells (no arrays indexed by coordinates, so
negative cells cannot wrap), and keeps no state between calls.
"""

from __future__ import annotations

from collections import Counter

from tol_controller.body import BRICK, CORE, FACES, HINGE, Body

# Symmetry of a mirror that has no module off its axis (the authors' code: 0).
NO_OFF_AXIS_SYMMETRY = 0.0

Cell = tuple[int, int, int]


def limb_limit(m: int) -> int:
    """l_max: the most leaves a body of m modules could have (authors' practical limit)."""
    if m < 6:
        return max(m - 1, 0)
    return 2 * ((m - 6) // 3) + (m - 6) % 3 + 4


def branching_limit(m: int) -> int:
    """The most fully branched modules a body of m modules could have; 0 for m < 5."""
    return 0 if m < 5 else (m - 2) // 3


def mirror_symmetry(cells: set[Cell], axis: int, no_off_axis: float = NO_OFF_AXIS_SYMMETRY
                    ) -> float:
    """Fraction of the cells with coordinate ``axis`` != 0 whose mirror (that coordinate
    negated) is also in ``cells``; ``no_off_axis`` when no cell is off the mirror's axis."""
    off_axis = [c for c in cells if c[axis] != 0]
    if not off_axis:
        return float(no_off_axis)
    mirrored = sum(1 for c in off_axis if c[:axis] + (-c[axis],) + c[axis + 1:] in cells)
    return mirrored / len(off_axis)


def _extent(cells: set[Cell], axis: int) -> int:
    values = [c[axis] for c in cells]
    return max(values) - min(values) + 1


def describe(body: Body, *, no_off_axis_symmetry: float = NO_OFF_AXIS_SYMMETRY
             ) -> dict[str, float | int]:
    """The descriptors of ``body`` (see the module doc): size, bricks, hinges, proportion,
    limbs, symmetry, branching, then the extras. ``no_off_axis_symmetry`` in [0, 1] scores a
    mirror with no module off its axis."""
    if not 0.0 <= no_off_axis_symmetry <= 1.0:
        raise ValueError(f"no_off_axis_symmetry must be in [0, 1], got {no_off_axis_symmetry}")
    modules = body.modules
    m = len(modules)
    origin = modules[0].cell
    cells = {tuple(c - o for c, o in zip(mod.cell, origin)) for mod in modules}
    types = Counter(mod.type for mod in modules)
    children = Counter(mod.parent for mod in modules if mod.parent >= 0)

    width, length, height = (_extent(cells, axis) for axis in range(3))
    leaves = sum(1 for mod in modules if mod.type != CORE and children[mod.index] == 0)
    l_max = limb_limit(m)
    full = sum(1 for mod in modules
               if mod.type in (CORE, BRICK) and children[mod.index] == len(FACES[mod.type]))
    b_max = branching_limit(m)
    mirror_x = mirror_symmetry(cells, 0, no_off_axis_symmetry)
    mirror_y = mirror_symmetry(cells, 1, no_off_axis_symmetry)
    return {
        "size": m,
        "bricks": types[BRICK],
        "hinges": types[HINGE],
        "proportion": min(width, length) / max(width, length),
        "limbs": leaves / l_max if l_max > 0 else 0.0,
        "symmetry": max(mirror_x, mirror_y),
        "branching": full / b_max if b_max > 0 else 0.0,
        "width": width,
        "length": length,
        "height": height,
        "leaves": leaves,
        "branching_modules": full,
        "joints_vertical": sum(1 for j in body.joints if j.vertical_axis),
        "mirror_x": mirror_x,
        "mirror_y": mirror_y,
    }
