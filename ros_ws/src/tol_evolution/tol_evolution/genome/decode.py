"""Genotype -> phenotype: a body CPPN grows a body, a brain CPPN gives its CPG weights.

Body (paper, "Genotype of body"): the core sits at the origin; open faces are visited
breadth-first (a FIFO of (placed module, face), faces in body.FACES order); for each, the CPPN is
queried at the candidate cell (x, y, z) and tree depth (the core is depth 0); the highest of the
brick / hinge / empty scores picks the module and the higher of the 0° / 90° scores its
rotation. A candidate whose cell is taken is not placed (its branch ends); growth stops at
``max_modules`` modules, the core included (at most body.MAX_MODULES). Ties go to the first
listed (brick, hinge, empty; 0°, 90°). Past body.MAX_HINGES hinges (the simulator's limit) a
hinge is not a choice: the better of brick and empty wins.

Brain (paper, "Genotype of brain"): the CPPN's inputs are the grid cells of two joints; a joint's
internal weight is the output at (cell_i, cell_i), a neighbour pair's coupling the output at
(cell_i, cell_j) with i < j. The output o, in [-1, 1], becomes a weight by the gait scale
(``GaitScale``): the authors' 2o - 1 by default (weights in [-3, 1]).

Both decoders are deterministic functions of the genome.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Union

import numpy as np

from tol_controller.body import (
    BRICK,
    CORE,
    FACES,
    HINGE,
    MAX_HINGES,
    Body,
    child_orientation,
    face_cell,
    parse_body,
)
from tol_controller.body import MAX_MODULES as BODY_MAX_MODULES
from tol_controller.brain import Brain
from tol_controller.checks import require_choice, require_int
from tol_evolution.genome.cppn import Genome, NeatParams

# Body CPPN: inputs (after the bias) x, y, z, depth; outputs brick, hinge, empty, rot 0, rot 90.
BODY_INPUTS = 4
BODY_OUTPUTS = 5
BODY_TYPES: tuple[str | None, ...] = (BRICK, HINGE, None)
BODY_ROTATIONS = (0, 90)
# Brain CPPN: inputs (after the bias) x1, y1, z1, x2, y2, z2; output the weight.
BRAIN_INPUTS = 6
BRAIN_OUTPUTS = 1
# Paper: growth stops at ten modules, the core included.
MAX_MODULES = 10
# "highest" is the paper's rule; "lowest" is what the authors' code did.
CHOICES = ("highest", "lowest")

# Named gait scales: the weight range a brain CPPN output o in [-1, 1] is mapped onto. One CPG
# oscillates at |w| rad/s, so the range sets how fast gaits can be (docs/decisions.md, "Gait
# scale").
GAIT_SCALES: dict[str, tuple[float, float]] = {
    "authors": (-3.0, 1.0),    # the authors' code: w = 2 o - 1
    "symmetric": (-3.0, 3.0),  # the same span centred on 0: w = 3 o
    "unit": (-1.0, 1.0),       # w = o (this project's first default; gaits crawl)
}
DEFAULT_GAIT_SCALE = "authors"
GaitScaleSpec = Union[str, Sequence[float], "GaitScale"]


@dataclass(frozen=True)
class GaitScale:
    """How a brain CPPN output o in [-1, 1] becomes a CPG weight: w = offset + slope o, so o
    spans [low, high]. The one source of the weight range: decoding maps onto it, and learning
    takes its bounds (``low``, ``high``) and its perturbation scale (``slope`` x a sigma in
    CPPN-output units) from it, so inherited and learned brains live in the same box."""

    name: str
    low: float
    high: float

    @classmethod
    def of(cls, spec: GaitScaleSpec) -> GaitScale:
        """A named scale (``authors``, ``symmetric``, ``unit``) or an explicit [low, high]."""
        if isinstance(spec, GaitScale):
            return spec
        if isinstance(spec, str):
            if spec not in GAIT_SCALES:
                raise ValueError(f"unknown gait scale {spec!r} (expected "
                                 f"{', '.join(GAIT_SCALES)} or a range [low, high])")
            return cls(spec, *GAIT_SCALES[spec])
        if not (isinstance(spec, (list, tuple)) and len(spec) == 2):
            raise ValueError(f"a gait scale is a name ({', '.join(GAIT_SCALES)}) or a range "
                             f"[low, high], got {spec!r}")
        low, high = spec
        if not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                   for v in (low, high)) or not low < high:
            raise ValueError(f"a gait scale range [low, high] needs finite numbers with "
                             f"low < high, got {list(spec)!r}")
        return cls(f"[{float(low):g}, {float(high):g}]", float(low), float(high))

    @property
    def slope(self) -> float:
        """Weight units per unit of CPPN output."""
        return (self.high - self.low) / 2.0

    @property
    def offset(self) -> float:
        """The weight of a CPPN output of 0."""
        return (self.high + self.low) / 2.0

    def weight(self, output: float) -> float:
        """The weight of one CPPN output (clipped into [-1, 1] first)."""
        return self.offset + self.slope * min(max(float(output), -1.0), 1.0)

    def sigma(self, output_sigma: float) -> float:
        """A standard deviation in CPPN-output units, in weight units."""
        return self.slope * output_sigma


def initial_body_genome(rng: np.random.Generator, params: NeatParams | None = None) -> Genome:
    """A fresh body genome (4 inputs, 5 outputs) with the start mutations applied."""
    return Genome.initial(BODY_INPUTS, BODY_OUTPUTS, rng, params)


def initial_brain_genome(rng: np.random.Generator, params: NeatParams | None = None) -> Genome:
    """A fresh brain genome (6 inputs, 1 output) with the start mutations applied."""
    return Genome.initial(BRAIN_INPUTS, BRAIN_OUTPUTS, rng, params)


def _check_shape(genome: Genome, n_inputs: int, n_outputs: int, what: str) -> None:
    if (genome.n_inputs, genome.n_outputs) != (n_inputs, n_outputs):
        raise ValueError(f"{what} genome must have {n_inputs} inputs and {n_outputs} outputs, "
                         f"got {genome.n_inputs} and {genome.n_outputs}")


def _pick(scores: np.ndarray, choose: str) -> int:
    """Index of the highest (or lowest) score; the first one on ties."""
    return int(np.argmax(scores) if choose == "highest" else np.argmin(scores))


def decode_body(genome: Genome, max_modules: int = MAX_MODULES, choose: str = "highest",
                name: str = "") -> Body:
    """Grow the body a body genome encodes (see the module docstring)."""
    _check_shape(genome, BODY_INPUTS, BODY_OUTPUTS, "body")
    require_int("max_modules", max_modules, 1, BODY_MAX_MODULES)
    require_choice("choose", choose, CHOICES)
    tree: dict[str, Any] = {"type": CORE, "children": {}}
    cells = [(0, 0, 0)]
    occupied = {cells[0]}
    # (tree node, cell, orientation, depth, face) per open face.
    queue: deque[tuple[dict[str, Any], tuple[int, int, int], np.ndarray, int, str]] = deque(
        (tree, cells[0], np.eye(3), 0, face) for face in FACES[CORE])
    hinges = 0
    while queue and len(cells) < max_modules:
        node, cell, orientation, depth, face = queue.popleft()
        candidate = face_cell(cell, orientation, face)
        if candidate in occupied:
            continue
        scores = genome.activate([*candidate, depth + 1])
        kinds = scores[:3]
        if hinges == MAX_HINGES:   # the simulator's limit: the best of the other two choices
            kinds = np.array(kinds, dtype=float)
            kinds[BODY_TYPES.index(HINGE)] = -np.inf if choose == "highest" else np.inf
        module_type = BODY_TYPES[_pick(kinds, choose)]
        hinges += module_type == HINGE
        if module_type is None:
            continue
        rotation = BODY_ROTATIONS[_pick(scores[3:], choose)]
        child: dict[str, Any] = {"type": module_type, "rotation": rotation, "children": {}}
        node["children"][face] = child
        occupied.add(candidate)
        cells.append(candidate)
        child_rot = child_orientation(orientation, face, rotation)
        queue.extend((child, candidate, child_rot, depth + 1, f)
                     for f in FACES[module_type])
    body = parse_body(tree, name)
    parsed = [m.cell for m in body.modules]
    if parsed != cells:
        raise RuntimeError(f"decode_body: the parser placed the modules at {parsed}, the "
                           f"decoder at {cells} (body.face_cell and parse_body disagree)")
    return body


def decode_brain(genome: Genome, body: Body,
                 gait_scale: GaitScaleSpec = DEFAULT_GAIT_SCALE) -> Brain:
    """The CPG weights a brain genome gives ``body``: each output o in [-1, 1] (clipped there,
    which only matters for a linear output) mapped by the gait scale (default the authors'
    2o - 1; ``unit`` keeps o exactly)."""
    _check_shape(genome, BRAIN_INPUTS, BRAIN_OUTPUTS, "brain")
    scale = GaitScale.of(gait_scale)
    cells = [j.cell for j in body.joints]
    queries = [(i, i) for i in range(len(cells))] + list(body.pairs)
    weights = [scale.weight(genome.activate([*cells[i], *cells[j]])[0]) for i, j in queries]
    return Brain.from_weights(body, weights)
