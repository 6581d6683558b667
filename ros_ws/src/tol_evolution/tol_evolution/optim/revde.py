"""RevDEknn: reversible differential evolution with a K-nearest-neighbour surrogate (the paper's
learning algorithm), as an ask/tell optimiser that maximises a fitness.

    learner = RevDEkNN(inherited_weights, np.random.default_rng(seed))
    while not learner.done:
        candidates = learner.ask()
        learner.tell([assess(x) for x in candidates])
    learner.best_x, learner.best_f, learner.best_f - learner.inherited_f

The schedule, with X = population, g = iterations (defaults: 10 + 10 x 10 = 110 assessments):

1. First ask: X candidates, x0 itself (candidate 0, unperturbed and unclipped, so the learning
   delta is measured against the inherited brain) and X - 1 Gaussian perturbations
   x0 + N(0, sigma^2), not clipped (the authors' code; about a quarter of them leave the
   bounds) unless ``clip_initial``. Their fitness is the initial population.
2. Each of g iterations: triplet n (n = 0..X-1) is (x_n, x_j, x_k) with j != k drawn uniformly
   without replacement from the other X - 1 members, so every member is the base of one triplet
   (as in the authors' code) and no triplet uses a member twice. R maps it to (y1, y2, y3);
   each y_m is crossed over with the triplet member it came from (y1 with x_n, y2 with x_j,
   y3 with x_k, as the authors' code does) by v = m * y + (1 - m) * x, m ~ Bernoulli(p) per
   dimension, then clipped. That makes 3X candidates, in triplet order.
3. A KNeighborsRegressor(K) fitted on every (x, f) assessed so far predicts the fitness of the
   X + 3X points (population, then candidates). In order of decreasing prediction (ties: that
   order), the first X points that have not been assessed and are not already in this ask are
   asked; population members are assessed, so in effect the X most promising new candidates
   (the code predicts only the unassessed points, which gives the same ranking). Fewer than X
   new points: all of them are asked; none at all (degenerate cases only): the iteration
   passes with no assessment.
4. The next population is the X best by true fitness of the old population and the new points
   (elitist; ties keep the incumbent), hence always the X best of everything assessed.

A body without joints (D = 0) has one possible brain, the empty vector: the population is X
copies of it, only x0 is asked (one assessment) and the learner is done after that tell (its
iterations pass with nothing new to assess, so ``iteration`` ends at g as usual).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from sklearn.neighbors import KNeighborsRegressor

from tol_controller.checks import (
    require_bool,
    require_finite_vector,
    require_int,
    require_number,
    require_probability,
)

# Brains per learning iteration, and iterations, at most (a robot learns from at most
# MAX_BRAINS x (MAX_BRAINS + 1) brains; the paper's: 10 x 11).
MAX_BRAINS = 10_000


@dataclass(frozen=True)
class RevDEParams:
    """RevDEknn settings (paper's Table "Parameters"; sigma and the bounds from the authors' code).

    population: X, points per population and assessments per iteration; >= 3 for triplets.
    scaling: F > 0, the scale of the differences in the reversible mutation.
    crossover: p in (0, 1], probability that a dimension comes from the mutant y.
    neighbours: K of the KNN surrogate (capped at the number of points assessed so far).
    iterations: g >= 0 RevDE iterations after the initial population.
    init_sigma: > 0, standard deviation of the perturbations of x0 in the first population,
        in weight units (the authors' sigma = 1 in CPPN-output units is 2 after w = 2o - 1).
    lower, upper: weight bounds, lower < upper; every RevDE candidate is clipped into them.
    clip_initial: clip the first population's perturbations too (the authors did not).

    In an experiment, lower, upper and init_sigma derive from the genome's gait scale
    (tol_evolution.genome.decode.GaitScale; the config refuses values set apart from it). The
    defaults are those of the authors' scale, w = 2o - 1 in [-3, 1].
    """

    population: int = 10
    scaling: float = 0.5
    crossover: float = 0.9
    neighbours: int = 3
    iterations: int = 10
    init_sigma: float = 2.0
    lower: float = -3.0
    upper: float = 1.0
    clip_initial: bool = False

    def __post_init__(self) -> None:
        """Validate every field; the ValueError starts with the field's name (the experiment
        config prefixes it with ``learning.``)."""
        for name, minimum in (("population", 3), ("neighbours", 1), ("iterations", 0)):
            # population >= 3: one triplet at least; at most MAX_BRAINS brains per iteration
            # and iterations (the paper: 10 x 10 after the first 10)
            object.__setattr__(self, name, require_int(name, getattr(self, name), minimum,
                                                       MAX_BRAINS))
        object.__setattr__(self, "scaling",
                           require_number("scaling", self.scaling, 0, strict=True))
        object.__setattr__(self, "crossover", require_probability("crossover", self.crossover))
        if self.crossover == 0.0:
            raise ValueError("crossover: must be in (0, 1] (0 would never use the mutant), "
                             "got 0.0")
        object.__setattr__(self, "init_sigma",
                           require_number("init_sigma", self.init_sigma, 0, strict=True))
        object.__setattr__(self, "lower", require_number("lower", self.lower))
        object.__setattr__(self, "upper", require_number("upper", self.upper))
        if not self.lower < self.upper:
            raise ValueError(f"upper: must be > lower ({self.lower:g}), got {self.upper:g}")
        require_bool("clip_initial", self.clip_initial)

    @property
    def assessments(self) -> int:
        """Assessments of a full run with D > 0 when every ask is full: X + g X."""
        return self.population * (1 + self.iterations)


def reversible_matrix(f: float) -> np.ndarray:
    """The paper's 3 x 3 matrix R with [y1; y2; y3] = R [x1; x2; x3]. Each step of equation
    de3 is a shear (det 1), so det R = 1 for every F: R is invertible, the map reversible."""
    f = require_number("f", f)
    return np.array([
        [1.0, f, -f],
        [-f, 1.0 - f**2, f + f**2],
        [f + f**2, -f + f**2 + f**3, 1.0 - 2.0 * f**2 - f**3],
    ])


def reversible_mutation(triplet: np.ndarray, f: float) -> np.ndarray:
    """(3, D) -> (3, D) by equation de3 step by step: y1 = x1 + F(x2 - x3),
    y2 = x2 + F(x3 - y1), y3 = x3 + F(y1 - y2). Equal to reversible_matrix(f) @ triplet."""
    x = np.asarray(triplet, dtype=float)
    if x.ndim != 2 or x.shape[0] != 3:
        raise ValueError(f"triplet must have shape (3, D), got {x.shape}")
    f = require_number("f", f)
    y1 = x[0] + f * (x[1] - x[2])
    y2 = x[1] + f * (x[2] - y1)
    y3 = x[2] + f * (y1 - y2)
    return np.stack([y1, y2, y3])


def uniform_crossover(y: np.ndarray, x: np.ndarray, p: float,
                      rng: np.random.Generator) -> np.ndarray:
    """v = m * y + (1 - m) * x with m ~ Bernoulli(p) drawn per element (Storn and Price)."""
    y = np.asarray(y, dtype=float)
    x = np.asarray(x, dtype=float)
    if y.shape != x.shape:
        raise ValueError(f"y and x must have the same shape, got {y.shape} and {x.shape}")
    mask = rng.random(y.shape) < p
    return np.where(mask, y, x)


def _key(x: np.ndarray) -> bytes:
    """Identity of a point for 'already assessed' (+0.0 folds -0.0 into 0.0)."""
    return np.ascontiguousarray(x + 0.0, dtype=float).tobytes()


class RevDEkNN:
    """Ask/tell RevDEknn maximising a fitness from the inherited weights x0 (see module doc).

    Attributes: done; evaluations (assessments told so far); iteration (RevDE iterations
    completed, 0 until the initial population is told, params.iterations when done); history
    (every assessed (x, f), in order); surrogate (the KNN fitted for the latest iteration's
    ask, None before the first). Properties raising RuntimeError before the first tell: best_x,
    best_f, inherited_f, population, population_fitness.
    """

    def __init__(self, x0: np.ndarray, rng: np.random.Generator,
                 params: RevDEParams = RevDEParams()) -> None:
        x = require_finite_vector("x0", x0).copy()
        if not isinstance(rng, np.random.Generator):
            raise TypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
        if not isinstance(params, RevDEParams):
            raise TypeError(f"params must be RevDEParams, got {type(params).__name__}")
        self.params = params
        self.x0 = x
        self.dim = x.size
        self.done = False
        self.evaluations = 0
        self.iteration = 0
        self.history: list[tuple[np.ndarray, float]] = []
        self.surrogate: KNeighborsRegressor | None = None
        self._rng = rng
        self._assessed: set[bytes] = set()
        self._pending: np.ndarray | None = None
        self._next: np.ndarray | None = self._initial_candidates()
        self._pop_x: np.ndarray | None = None
        self._pop_f: np.ndarray | None = None
        self._best: int | None = None

    # --- ask / tell --------------------------------------------------------------------------

    def ask(self) -> np.ndarray:
        """The (k, D) candidates to assess now (k = X except for D = 0 or degenerate asks)."""
        if self.done:
            raise RuntimeError("learning is done: no more candidates to ask")
        if self._pending is not None:
            raise RuntimeError("ask() called twice: tell() the fitness of the last ask first")
        assert self._next is not None
        self._pending = self._next
        self._next = None
        return self._pending.copy()

    def tell(self, fitness: Sequence[float]) -> None:
        """Fitness of the last ask, same order, higher is better. NaN or infinite fitness is an
        error (ValueError): a failed assessment must be scored by the caller, e.g. as 0."""
        if self._pending is None:
            raise RuntimeError("tell() without a pending ask(): call ask() first")
        values = np.asarray(fitness, dtype=float)
        asked = self._pending
        if values.shape != (asked.shape[0],):
            raise ValueError(f"tell() needs {asked.shape[0]} fitness values (one per asked "
                             f"candidate), got shape {values.shape}")
        bad = np.flatnonzero(~np.isfinite(values))
        if bad.size:
            raise ValueError(f"fitness[{bad[0]}] is {values[bad[0]]}: fitness must be finite "
                             f"(score a failed assessment explicitly)")
        self._pending = None
        for x, f in zip(asked, values):
            self.history.append((x.copy(), float(f)))
            self._assessed.add(_key(x))
            if self._best is None or f > self.history[self._best][1]:
                self._best = len(self.history) - 1
        self.evaluations += asked.shape[0]
        if self._pop_x is None:
            self._start_population(asked, values)
        else:
            self._select(asked, values)
            self.iteration += 1
        self._prepare_next()

    # --- results -----------------------------------------------------------------------------

    @property
    def best_x(self) -> np.ndarray:
        """The best assessed point (the earliest among equals)."""
        return self.history[self._checked_best()][0].copy()

    @property
    def best_f(self) -> float:
        """Fitness of best_x; never decreases."""
        return self.history[self._checked_best()][1]

    @property
    def inherited_f(self) -> float:
        """Fitness of x0 itself (candidate 0 of the first ask)."""
        self._checked_best()
        return self.history[0][1]

    @property
    def population(self) -> np.ndarray:
        """The current (X, D) population, best first."""
        self._checked_best()
        assert self._pop_x is not None
        return self._pop_x.copy()

    @property
    def population_fitness(self) -> np.ndarray:
        """True fitness of ``population``, in the same order (non-increasing)."""
        self._checked_best()
        assert self._pop_f is not None
        return self._pop_f.copy()

    def _checked_best(self) -> int:
        if self._best is None:
            raise RuntimeError("nothing assessed yet: ask() and tell() first")
        return self._best

    # --- internals ---------------------------------------------------------------------------

    def _clip(self, x: np.ndarray) -> np.ndarray:
        return np.clip(x, self.params.lower, self.params.upper)

    def _initial_candidates(self) -> np.ndarray:
        if self.dim == 0:
            return self.x0[np.newaxis, :].copy()
        n = self.params.population - 1
        noise = self._rng.normal(0.0, self.params.init_sigma, size=(n, self.dim))
        perturbed = self.x0 + noise
        if self.params.clip_initial:
            perturbed = self._clip(perturbed)
        return np.vstack([self.x0, perturbed])

    def _start_population(self, x: np.ndarray, f: np.ndarray) -> None:
        size = self.params.population
        if x.shape[0] < size:  # D = 0: X copies of the one (empty) brain
            x = np.repeat(x[:1], size, axis=0)
            f = np.repeat(f[:1], size)
        order = np.argsort(-f, kind="stable")
        self._pop_x, self._pop_f = x[order].copy(), f[order].copy()

    def _select(self, x: np.ndarray, f: np.ndarray) -> None:
        assert self._pop_x is not None and self._pop_f is not None
        all_x = np.vstack([self._pop_x, x])
        all_f = np.concatenate([self._pop_f, f])
        keep = np.argsort(-all_f, kind="stable")[: self.params.population]
        self._pop_x, self._pop_f = all_x[keep], all_f[keep]

    def _prepare_next(self) -> None:
        """Make the next ask now, so ``done`` is exact right after each tell."""
        while self.iteration < self.params.iterations:
            batch = self._iteration_candidates()
            if batch.shape[0] > 0:
                self._next = batch
                return
            self.iteration += 1
        self.done = True

    def _offspring(self) -> np.ndarray:
        """3X clipped candidates: triplet n's y1, y2, y3 for n = 0..X-1."""
        assert self._pop_x is not None
        p = self.params
        r = reversible_matrix(p.scaling)
        parents = []
        for n in range(p.population):
            others = self._rng.choice(p.population - 1, size=2, replace=False)
            others = others + (others >= n)
            parents.append(self._pop_x[[n, others[0], others[1]]])
        triplets = np.stack(parents)  # (X, 3, D)
        shape = (3 * p.population, self.dim)
        mutants = np.einsum("ij,njd->nid", r, triplets).reshape(shape)
        bases = triplets.reshape(shape)
        return self._clip(uniform_crossover(mutants, bases, p.crossover, self._rng))

    def _iteration_candidates(self) -> np.ndarray:
        assert self._pop_x is not None
        points = np.vstack([self._pop_x, self._offspring()])
        fresh = []
        seen = set(self._assessed)
        for i, x in enumerate(points):
            key = _key(x)
            if key not in seen:
                seen.add(key)
                fresh.append(i)
        if not fresh:
            return np.empty((0, self.dim))
        xs = np.array([x for x, _ in self.history])
        fs = np.array([f for _, f in self.history])
        self.surrogate = KNeighborsRegressor(n_neighbors=min(self.params.neighbours, len(fs)))
        self.surrogate.fit(xs, fs)
        predicted = self.surrogate.predict(points[fresh])
        order = np.argsort(-predicted, kind="stable")[: self.params.population]
        return points[np.asarray(fresh)[order]].copy()
