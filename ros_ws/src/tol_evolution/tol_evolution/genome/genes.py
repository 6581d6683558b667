"""The parts of a CPPN genome: node kinds and activations, node and connection genes, the
structural innovation ids, and the NEAT mutation settings (tol_evolution.genome.cppn builds
genomes from them)."""

from __future__ import annotations

import hashlib
import math
from collections.abc import Callable
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from tol_controller.checks import require_int, require_number, require_probability

BIAS, INPUT, OUTPUT, HIDDEN = "bias", "input", "output", "hidden"
NODE_KINDS = (BIAS, INPUT, OUTPUT, HIDDEN)
# Bound on the linear activation: a numeric guard that keeps every value finite (a node's input
# is a sum of at most a few hundred terms |w| <= max_weight times a bounded value); never reached
# by the integer grid inputs the decoders use.
LINEAR_LIMIT = 1e6
# Hidden node ids live in [2**62, 2**63): above every input/output id, inside a signed int64.
HIDDEN_ID_BASE = 1 << 62
FORMAT_VERSION = 1


def _tanh(x: float) -> float:
    return math.tanh(x)


def _signed_step(x: float) -> float:
    return 1.0 if x > 0.0 else -1.0


def _signed_gauss(x: float) -> float:
    return 2.0 * math.exp(-x * x) - 1.0


def _signed_sine(x: float) -> float:
    return math.sin(math.pi * x)


def _linear(x: float) -> float:
    return min(max(x, -LINEAR_LIMIT), LINEAR_LIMIT)


# MultiNEAT's names. All but linear map onto [-1, 1]; see docs/decisions.md for the formulas.
ACTIVATIONS: dict[str, Callable[[float], float]] = {
    "tanh": _tanh,
    "signed_step": _signed_step,
    "signed_gauss": _signed_gauss,
    "signed_sine": _signed_sine,
    "linear": _linear,
}
# Bias and input nodes pass their value through.
INPUT_ACTIVATION = "linear"
MUTATION_KINDS = ("add_connection", "add_node", "weight", "activation")


class GenomeError(ValueError):
    """A genome description that is not a valid feed-forward CPPN."""


def split_node_id(source: int, destination: int) -> int:
    """Id of the hidden node made by splitting connection (source, destination): the same in
    every genome and every process (blake2b, not Python's salted hash)."""
    digest = hashlib.blake2b(f"{source}>{destination}".encode(), digest_size=8).digest()
    return HIDDEN_ID_BASE + (int.from_bytes(digest, "big") >> 2)


@dataclass(frozen=True)
class NeatParams:
    """Mutation and crossover settings; defaults are the authors' MultiNEAT values where they
    exist.

    One mutation per call: ``mutate`` picks exactly one of add_connection, add_node,
    weight_mutation and activation_mutation with probability proportional to these numbers
    (they need not sum to 1). A picked mutation with nothing to act on (no connection left to
    add, no connection to split, no hidden node) leaves the genome unchanged.

    weight_sigma: std of the Gaussian added to every weight by a weight mutation (the authors'
        MultiNEAT perturbation was uniform in +-0.2).
    weight_replace: probability that a weight is redrawn uniformly in +-initial_weight_range
        instead of perturbed.
    max_weight: weights are clipped to +-max_weight.
    initial_weight_range: initial, new-connection and redrawn weights are uniform in +- this.
    start_mutations: mutations applied to a fresh fully connected genome.
    activations: what hidden nodes may use (a new node draws one uniformly).
    output_activation: the fixed activation of output nodes (never mutated).
    keep_disabled: in crossover, probability that a gene disabled in a parent stays disabled.
    """

    add_connection: float = 0.08
    add_node: float = 0.01
    weight_mutation: float = 0.90
    activation_mutation: float = 0.03
    weight_sigma: float = 0.2
    weight_replace: float = 0.1
    max_weight: float = 8.0
    initial_weight_range: float = 1.0
    start_mutations: int = 10
    activations: tuple[str, ...] = field(default=tuple(ACTIVATIONS))
    output_activation: str = "tanh"
    keep_disabled: float = 0.75

    def __post_init__(self) -> None:
        """Validate every field; the ValueError starts with the field's name."""
        for f in fields(self):
            if f.name not in ("activations", "output_activation", "start_mutations"):
                require_number(f.name, getattr(self, f.name), 0)
        if self.mutation_weights.sum() <= 0:
            raise ValueError("add_connection: add_connection, add_node, weight_mutation and "
                             "activation_mutation are all 0, so no mutation can be picked")
        for name in ("weight_replace", "keep_disabled"):
            require_probability(name, getattr(self, name))
        require_number("max_weight", self.max_weight, 0, strict=True)
        require_number("initial_weight_range", self.initial_weight_range, 0,
                       maximum=self.max_weight)
        require_int("start_mutations", self.start_mutations, 0)
        acts = tuple(self.activations)
        if not acts:
            raise ValueError("NeatParams.activations is empty")
        for name in acts:
            if not isinstance(name, str) or name not in ACTIVATIONS:
                raise ValueError(f"NeatParams.activations: unknown activation {name!r} "
                                 f"(known: {', '.join(ACTIVATIONS)})")
        if len(set(acts)) != len(acts):
            raise ValueError("NeatParams.activations has duplicates")
        object.__setattr__(self, "activations", acts)
        if not isinstance(self.output_activation, str) \
                or self.output_activation not in ACTIVATIONS:
            raise ValueError(f"NeatParams.output_activation: unknown activation "
                             f"{self.output_activation!r} (known: {', '.join(ACTIVATIONS)})")

    @property
    def mutation_weights(self) -> np.ndarray:
        """Relative probabilities of MUTATION_KINDS, in that order."""
        return np.array([self.add_connection, self.add_node, self.weight_mutation,
                         self.activation_mutation], dtype=float)


@dataclass(frozen=True)
class NodeGene:
    """A node: its id (the innovation key), kind (bias, input, output, hidden), activation."""

    id: int
    kind: str
    activation: str


@dataclass(frozen=True)
class ConnectionGene:
    """A weighted link source -> destination; a disabled one is kept (NEAT) but not used."""

    source: int
    destination: int
    weight: float
    enabled: bool = True

    def __post_init__(self) -> None:
        # Plain float (ints and numpy floats too); + 0.0 turns -0.0 into 0.0, so equal genomes
        # always write equal JSON.
        if _is_int(self.weight) or isinstance(self.weight, float):
            object.__setattr__(self, "weight", float(self.weight) + 0.0)

    @property
    def key(self) -> tuple[int, int]:
        """The structural innovation key: (source, destination)."""
        return (self.source, self.destination)


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)
