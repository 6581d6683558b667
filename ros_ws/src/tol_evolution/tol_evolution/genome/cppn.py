"""NEAT-style CPPN genomes: structure, mutation, crossover, lossless files and evaluation
(the genes and NEAT settings they are made of: genome/genes.py).

A genome is a feed-forward network of node genes and connection genes. Node ids: 0 is the bias
(its value is always 1.0), 1..n_inputs the inputs, then n_outputs outputs, then hidden nodes.
Callers pass only the n_inputs real inputs; ``activate`` prepends the bias.

Innovation numbers are structural, so there is no global registry (which would make a run
depend on the order in which workers create genes): a connection's key is its
(source, destination) pair, and the hidden node made by splitting connection (a, b) has the id
``split_node_id(a, b)``, a 62-bit hash of "a>b" placed above 2**62. Two genomes that made the
same structural change share the gene, so crossover aligns them.

All randomness comes from the ``np.random.Generator`` passed in; genomes are immutable and every
operation returns a new one.
"""

from __future__ import annotations

import heapq
import json
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from operator import attrgetter
from typing import Any

import numpy as np

from tol_evolution.genome.genes import (
    ACTIVATIONS,
    BIAS,
    FORMAT_VERSION,
    HIDDEN,
    INPUT,
    INPUT_ACTIVATION,
    MUTATION_KINDS,
    OUTPUT,
    ConnectionGene,
    GenomeError,
    NeatParams,
    NodeGene,
    _is_int,
    split_node_id,
)


@dataclass(frozen=True)
class _Plan:
    """Evaluation order: value slots of the bias and inputs, then (slot, activation,
    ((source slot, weight), ...)) per hidden/output node in topological order."""

    size: int
    inputs: tuple[int, ...]
    steps: tuple[tuple[int, Callable[[float], float], tuple[tuple[int, float], ...]], ...]
    outputs: tuple[int, ...]


_GENOME_KEYS = ("version", "n_inputs", "n_outputs", "nodes", "connections")
_NODE_KEYS = ("id", "kind", "activation")
_CONNECTION_KEYS = ("source", "destination", "weight", "enabled")


def _read_only(attribute: str, doc: str) -> property:
    """A read-only property giving ``self.<attribute>``: the genome's structure, which no one
    may set (the genome is immutable; its caches depend on it)."""
    return property(attrgetter(attribute), doc=doc)


class Genome:
    """An immutable feed-forward CPPN genome. The constructor validates (GenomeError)."""

    __slots__ = ("_connection_index", "_connections", "_n_inputs", "_n_outputs", "_node_index",
                 "_nodes", "_order", "_plan")

    def __init__(self, n_inputs: int, n_outputs: int, nodes: Iterable[NodeGene],
                 connections: Iterable[ConnectionGene]) -> None:
        for name, value, low in (("n_inputs", n_inputs, 0), ("n_outputs", n_outputs, 1)):
            if isinstance(value, bool) or not isinstance(value, int) or value < low:
                raise GenomeError(f"genome: {name} must be an integer >= {low}, got {value!r}")
        self._n_inputs = n_inputs
        self._n_outputs = n_outputs
        nodes, connections = tuple(nodes), tuple(connections)
        _check_gene_types(nodes, connections)
        self._nodes = tuple(sorted(nodes, key=lambda n: n.id))
        self._connections = tuple(sorted(connections, key=lambda c: c.key))
        self._node_index = {n.id: n for n in self._nodes}
        self._connection_index = {c.key: c for c in self._connections}
        self._plan: _Plan | None = None
        self._validate()
        self._order = self._topological_order()

    # --- structure -------------------------------------------------------------------------

    n_inputs = _read_only("_n_inputs", "Inputs the caller passes (the bias not counted): int.")
    n_outputs = _read_only("_n_outputs", "Outputs the CPPN computes: int.")
    nodes = _read_only("_nodes", "Node genes sorted by id: tuple[NodeGene, ...].")
    connections = _read_only("_connections",
                             "Connection genes sorted by key: tuple[ConnectionGene, ...].")

    @property
    def output_ids(self) -> range:
        return range(self.n_inputs + 1, self.n_inputs + 1 + self.n_outputs)

    def node(self, node_id: int) -> NodeGene:
        return self._node_index[node_id]

    def connection(self, source: int, destination: int) -> ConnectionGene:
        return self._connection_index[(source, destination)]

    def has_node(self, node_id: int) -> bool:
        return node_id in self._node_index

    def has_connection(self, source: int, destination: int) -> bool:
        return (source, destination) in self._connection_index

    def _expected_kind(self, node_id: int) -> str:
        if node_id == 0:
            return BIAS
        if node_id <= self.n_inputs:
            return INPUT
        if node_id <= self.n_inputs + self.n_outputs:
            return OUTPUT
        return HIDDEN

    def _validate(self) -> None:
        seen: set[int] = set()
        for node in self._nodes:
            nid = node.id
            if nid in seen:
                raise GenomeError(f"genome: duplicate node id {nid}")
            seen.add(nid)
            want = self._expected_kind(nid)
            if node.kind != want:
                raise GenomeError(f"genome: node {nid} must be of kind {want!r} (with "
                                  f"{self.n_inputs} inputs and {self.n_outputs} outputs), got "
                                  f"{node.kind!r}")
            if node.activation not in ACTIVATIONS:
                raise GenomeError(f"genome: node {nid} has unknown activation "
                                  f"{node.activation!r} (known: {', '.join(ACTIVATIONS)})")
            if node.kind in (BIAS, INPUT) and node.activation != INPUT_ACTIVATION:
                raise GenomeError(f"genome: {node.kind} node {nid} must be "
                                  f"{INPUT_ACTIVATION!r}, got {node.activation!r}")
        for nid in range(self.n_inputs + 1 + self.n_outputs):
            if nid not in seen:
                raise GenomeError(f"genome: missing {self._expected_kind(nid)} node {nid}")
        keys: set[tuple[int, int]] = set()
        for c in self._connections:
            if c.key in keys:
                raise GenomeError(f"genome: duplicate connection {c.source}->{c.destination}")
            keys.add(c.key)
            for end, nid in (("source", c.source), ("destination", c.destination)):
                if nid not in self._node_index:
                    raise GenomeError(f"genome: connection {c.source}->{c.destination}: "
                                      f"dangling {end}, no node {nid!r}")
            if self._node_index[c.destination].kind in (BIAS, INPUT):
                raise GenomeError(f"genome: connection {c.source}->{c.destination} goes into "
                                  f"{self._node_index[c.destination].kind} node")
            if self._node_index[c.source].kind == OUTPUT:
                raise GenomeError(f"genome: connection {c.source}->{c.destination} leaves an "
                                  f"output node (outputs are sinks)")
            if c.source == c.destination:
                raise GenomeError(f"genome: connection {c.source}->{c.destination} is a loop")

    def _topological_order(self) -> tuple[int, ...]:
        """Node ids, every source before its destinations (smallest id first among ready
        nodes, so the order is unique). Counts disabled connections too, so re-enabling one
        can never close a cycle."""
        indegree = {n.id: 0 for n in self._nodes}
        out: dict[int, list[int]] = {n.id: [] for n in self._nodes}
        for c in self._connections:
            indegree[c.destination] += 1
            out[c.source].append(c.destination)
        ready = [nid for nid, d in indegree.items() if d == 0]
        heapq.heapify(ready)
        order = []
        while ready:
            nid = heapq.heappop(ready)
            order.append(nid)
            for dst in out[nid]:
                indegree[dst] -= 1
                if indegree[dst] == 0:
                    heapq.heappush(ready, dst)
        if len(order) != len(self._nodes):
            stuck = sorted(nid for nid, d in indegree.items() if d > 0)
            raise GenomeError(f"genome: the connections form a cycle (through node {stuck[0]}); "
                              f"a CPPN is feed-forward")
        return tuple(order)

    # --- evaluation ------------------------------------------------------------------------

    def _build_plan(self) -> _Plan:
        position = {nid: k for k, nid in enumerate(self._order)}
        incoming: dict[int, list[tuple[int, float]]] = {nid: [] for nid in self._order}
        for c in self._connections:
            if c.enabled:
                incoming[c.destination].append((position[c.source], c.weight))
        steps = tuple((position[nid], ACTIVATIONS[self._node_index[nid].activation],
                       tuple(incoming[nid]))
                      for nid in self._order if self._node_index[nid].kind in (HIDDEN, OUTPUT))
        return _Plan(size=len(self._order),
                     inputs=tuple(position[nid] for nid in range(self.n_inputs + 1)),
                     steps=steps,
                     outputs=tuple(position[nid] for nid in self.output_ids))

    def activate(self, inputs: Sequence[float] | np.ndarray) -> np.ndarray:
        """Output values (output id order) for the n_inputs inputs; the bias 1.0 is prepended
        here. A node's value is its activation of the weighted sum of its enabled incoming
        connections, summed in source-id order (the same bits on every call)."""
        values_in = [float(v) for v in np.asarray(inputs, dtype=float).reshape(-1)]
        if len(values_in) != self.n_inputs:
            raise ValueError(f"activate: expected {self.n_inputs} inputs (the bias is added "
                             f"automatically), got {len(values_in)}")
        if not all(math.isfinite(v) for v in values_in):
            raise ValueError(f"activate: inputs must be finite, got {values_in}")
        if self._plan is None:
            self._plan = self._build_plan()
        plan = self._plan
        values = [0.0] * plan.size
        for slot, v in zip(plan.inputs, [1.0, *values_in]):
            values[slot] = v
        for slot, fn, terms in plan.steps:
            total = 0.0
            for src, w in terms:
                total += w * values[src]
            values[slot] = fn(total)
        return np.array([values[slot] for slot in plan.outputs])

    # --- construction ----------------------------------------------------------------------

    @classmethod
    def initial(cls, n_inputs: int, n_outputs: int, rng: np.random.Generator,
                params: NeatParams | None = None) -> Genome:
        """Bias and every input connected to every output (weights uniform in
        +-initial_weight_range), then ``params.start_mutations`` mutations."""
        params = params or NeatParams()
        nodes = [NodeGene(0, BIAS, INPUT_ACTIVATION)]
        nodes += [NodeGene(i, INPUT, INPUT_ACTIVATION) for i in range(1, n_inputs + 1)]
        outputs = range(n_inputs + 1, n_inputs + 1 + n_outputs)
        nodes += [NodeGene(o, OUTPUT, params.output_activation) for o in outputs]
        r = params.initial_weight_range
        connections = [ConnectionGene(s, o, float(rng.uniform(-r, r)))
                       for s in range(n_inputs + 1) for o in outputs]
        genome = cls(n_inputs, n_outputs, nodes, connections)
        for _ in range(params.start_mutations):
            genome = genome.mutate(rng, params)
        return genome

    def _replace(self, nodes: Iterable[NodeGene] | None = None,
                 connections: Iterable[ConnectionGene] | None = None) -> Genome:
        return Genome(self.n_inputs, self.n_outputs,
                      self._nodes if nodes is None else nodes,
                      self._connections if connections is None else connections)

    # --- mutation --------------------------------------------------------------------------

    def mutate(self, rng: np.random.Generator, params: NeatParams | None = None) -> Genome:
        """A child with exactly one mutation, its kind drawn with probabilities proportional to
        params.add_connection, add_node, weight_mutation, activation_mutation."""
        params = params or NeatParams()
        weights = params.mutation_weights
        kind = MUTATION_KINDS[int(rng.choice(len(MUTATION_KINDS), p=weights / weights.sum()))]
        if kind == "add_connection":
            return self._add_connection(rng, params)
        if kind == "add_node":
            return self._add_node(rng, params)
        if kind == "weight":
            return self._mutate_weights(rng, params)
        return self._mutate_activation(rng, params)

    def _descendants(self) -> dict[int, int]:
        """Bit set (bit k = k-th node in id order) of the nodes reachable from each node."""
        bit = {n.id: 1 << k for k, n in enumerate(self._nodes)}
        out: dict[int, list[int]] = {n.id: [] for n in self._nodes}
        for c in self._connections:
            out[c.source].append(c.destination)
        reach: dict[int, int] = {}
        for nid in reversed(self._order):
            r = 0
            for dst in out[nid]:
                r |= bit[dst] | reach[dst]
            reach[nid] = r
        return reach

    def _add_connection(self, rng: np.random.Generator, params: NeatParams) -> Genome:
        """A new connection, uniform over every (source, destination) pair that is not yet a
        gene, does not enter an input or leave an output, and closes no cycle."""
        reach = self._descendants()
        bit = {n.id: 1 << k for k, n in enumerate(self._nodes)}
        sources = [n.id for n in self._nodes if n.kind != OUTPUT]
        targets = [n.id for n in self._nodes if n.kind in (HIDDEN, OUTPUT)]
        candidates = [(s, d) for s in sources for d in targets
                      if s != d and (s, d) not in self._connection_index
                      and not reach[d] & bit[s]]
        if not candidates:
            return self
        s, d = candidates[int(rng.integers(len(candidates)))]
        r = params.initial_weight_range
        new = ConnectionGene(s, d, float(rng.uniform(-r, r)))
        return self._replace(connections=self._connections + (new,))

    def _add_node(self, rng: np.random.Generator, params: NeatParams) -> Genome:
        """Split an enabled connection (a, b) with weight w (NEAT): disable it, add node
        h = split_node_id(a, b), a->h with weight 1 and h->b with weight w. Connections whose
        node this genome already has are not candidates."""
        candidates = [c for c in self._connections
                      if c.enabled and split_node_id(c.source, c.destination)
                      not in self._node_index]
        if not candidates:
            return self
        old = candidates[int(rng.integers(len(candidates)))]
        h = split_node_id(old.source, old.destination)
        activation = params.activations[int(rng.integers(len(params.activations)))]
        connections = [ConnectionGene(c.source, c.destination, c.weight, False) if c is old
                       else c for c in self._connections]
        connections.append(ConnectionGene(old.source, h, min(1.0, params.max_weight)))
        connections.append(ConnectionGene(h, old.destination, old.weight))
        return self._replace(nodes=self._nodes + (NodeGene(h, HIDDEN, activation),),
                             connections=connections)

    def _mutate_weights(self, rng: np.random.Generator, params: NeatParams) -> Genome:
        """Every connection: redrawn with probability weight_replace, else perturbed by
        N(0, weight_sigma); clipped to +-max_weight."""
        r, m = params.initial_weight_range, params.max_weight
        connections = []
        for c in self._connections:
            if rng.random() < params.weight_replace:
                w = float(rng.uniform(-r, r))
            else:
                w = c.weight + float(rng.normal(0.0, params.weight_sigma))
            connections.append(ConnectionGene(c.source, c.destination,
                                              float(min(max(w, -m), m)), c.enabled))
        return self._replace(connections=connections)

    def _mutate_activation(self, rng: np.random.Generator, params: NeatParams) -> Genome:
        """One hidden node (uniform) gets another activation from params.activations. Outputs
        keep theirs."""
        hidden = [n for n in self._nodes if n.kind == HIDDEN]
        if not hidden:
            return self
        node = hidden[int(rng.integers(len(hidden)))]
        choices = [a for a in params.activations if a != node.activation]
        if not choices:
            return self
        new = NodeGene(node.id, HIDDEN, choices[int(rng.integers(len(choices)))])
        return self._replace(nodes=[new if n is node else n for n in self._nodes])

    # --- crossover -------------------------------------------------------------------------

    def crossover(self, other: Genome, rng: np.random.Generator, self_is_fitter: bool,
                  params: NeatParams | None = None) -> Genome:
        """NEAT crossover. The child has the fitter parent's genes (so its structure, always
        valid); each gene both parents have (same key) takes its weight, or activation, from
        either parent at random. A connection disabled in either parent that has it stays
        disabled with probability params.keep_disabled, else it is re-enabled."""
        params = params or NeatParams()
        if (self.n_inputs, self.n_outputs) != (other.n_inputs, other.n_outputs):
            raise ValueError(f"crossover: genomes with {self.n_inputs}/{self.n_outputs} and "
                             f"{other.n_inputs}/{other.n_outputs} inputs/outputs")
        fitter, weaker = (self, other) if self_is_fitter else (other, self)
        nodes = []
        for n in fitter._nodes:
            match = weaker._node_index.get(n.id)
            if n.kind in (HIDDEN, OUTPUT) and match is not None and rng.random() < 0.5:
                n = NodeGene(n.id, n.kind, match.activation)
            nodes.append(n)
        connections = []
        for c in fitter._connections:
            match = weaker._connection_index.get(c.key)
            weight, enabled = c.weight, c.enabled
            if match is not None:
                if rng.random() < 0.5:
                    weight = match.weight
                enabled = c.enabled and match.enabled
            if not enabled:
                enabled = rng.random() >= params.keep_disabled
            connections.append(ConnectionGene(c.source, c.destination, weight, enabled))
        return Genome(self.n_inputs, self.n_outputs, nodes, connections)

    # --- files -----------------------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        """Plain data (genes sorted by id / key), for JSON."""
        return {
            "version": FORMAT_VERSION,
            "n_inputs": self.n_inputs,
            "n_outputs": self.n_outputs,
            "nodes": [{"id": n.id, "kind": n.kind, "activation": n.activation}
                      for n in self._nodes],
            "connections": [{"source": c.source, "destination": c.destination,
                             "weight": c.weight, "enabled": c.enabled}
                            for c in self._connections],
        }

    @classmethod
    def from_dict(cls, data: Any) -> Genome:
        """Build a genome from ``to_dict`` data. GenomeError (a ValueError) names the problem."""
        if not isinstance(data, Mapping):
            raise GenomeError(f"genome: expected a mapping, got {type(data).__name__}")
        _check_keys(data, _GENOME_KEYS, "genome")
        if data["version"] != FORMAT_VERSION:
            raise GenomeError(f"genome: unsupported version {data['version']!r} (this code "
                              f"reads {FORMAT_VERSION})")
        for key in ("nodes", "connections"):
            if not isinstance(data[key], list):
                raise GenomeError(f"genome: {key} must be a list")
        nodes = _genes(data, "nodes", _NODE_KEYS,
                       lambda raw: NodeGene(raw["id"], raw["kind"], raw["activation"]))
        connections = _genes(data, "connections", _CONNECTION_KEYS,
                             lambda raw: ConnectionGene(raw["source"], raw["destination"],
                                                        raw["weight"], raw["enabled"]))
        return cls(data["n_inputs"], data["n_outputs"], nodes, connections)

    def to_json(self, indent: int | None = None) -> str:
        """Lossless JSON (floats written with repr, so they read back bit for bit); equal
        genomes give equal text."""
        return json.dumps(self.to_dict(), indent=indent, allow_nan=False)

    @classmethod
    def from_json(cls, text: str) -> Genome:
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise GenomeError(f"genome: invalid JSON at line {exc.lineno} column {exc.colno}: "
                              f"{exc.msg}") from None
        return cls.from_dict(data)

    # --- identity --------------------------------------------------------------------------

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Genome):
            return NotImplemented
        return (self.n_inputs == other.n_inputs and self.n_outputs == other.n_outputs
                and self._nodes == other._nodes and self._connections == other._connections)

    def __hash__(self) -> int:
        return hash((self.n_inputs, self.n_outputs, self._nodes, self._connections))

    def __repr__(self) -> str:
        enabled = sum(c.enabled for c in self._connections)
        hidden = len(self._nodes) - 1 - self.n_inputs - self.n_outputs
        return (f"Genome({self.n_inputs} inputs, {self.n_outputs} outputs, {hidden} hidden, "
                f"{enabled}/{len(self._connections)} connections enabled)")


def _check_gene_types(nodes: tuple[Any, ...], connections: tuple[Any, ...]) -> None:
    """Field types, checked before genes are sorted or looked up (so a bad file gives a
    GenomeError, not a TypeError)."""
    for node in nodes:
        if not isinstance(node, NodeGene):
            raise GenomeError(f"genome: expected a NodeGene, got {node!r}")
        if not _is_int(node.id) or not 0 <= node.id < 1 << 63:
            raise GenomeError(f"genome: node id {node.id!r} must be an integer in [0, 2**63)")
        for name in ("kind", "activation"):
            if not isinstance(getattr(node, name), str):
                raise GenomeError(f"genome: node {node.id} {name} must be a string, got "
                                  f"{getattr(node, name)!r}")
    for c in connections:
        if not isinstance(c, ConnectionGene):
            raise GenomeError(f"genome: expected a ConnectionGene, got {c!r}")
        for name in ("source", "destination"):
            if not _is_int(getattr(c, name)):
                raise GenomeError(f"genome: connection {name} must be a node id, got "
                                  f"{getattr(c, name)!r}")
        w = c.weight
        if not isinstance(w, float) or not math.isfinite(w):
            raise GenomeError(f"genome: connection {c.source}->{c.destination} weight must be "
                              f"a finite number, got {w!r}")
        if not isinstance(c.enabled, bool):
            raise GenomeError(f"genome: connection {c.source}->{c.destination} enabled must be "
                              f"true or false, got {c.enabled!r}")


def _genes(data: Mapping[str, Any], key: str, keys: tuple[str, ...],
           gene: Callable[[Mapping[str, Any]], Any]) -> list[Any]:
    """The genes of ``data[key]`` (a list of mappings with exactly ``keys``), each made by
    ``gene``; GenomeError naming the first entry that is not such a mapping."""
    genes = []
    for k, raw in enumerate(data[key]):
        where = f"genome: {key}[{k}]"
        if not isinstance(raw, Mapping):
            raise GenomeError(f"{where} must be a mapping")
        _check_keys(raw, keys, where)
        genes.append(gene(raw))
    return genes


def _check_keys(raw: Mapping[str, Any], keys: tuple[str, ...], where: str) -> None:
    missing = [k for k in keys if k not in raw]
    if missing:
        raise GenomeError(f"{where}: missing key {missing[0]!r}")
    unknown = sorted(str(k) for k in raw if k not in keys)
    if unknown:
        raise GenomeError(f"{where}: unknown key {unknown[0]!r} (expected "
                          f"{', '.join(keys)})")
