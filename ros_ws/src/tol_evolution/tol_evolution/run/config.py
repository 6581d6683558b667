"""Experiment configuration: presets and YAML files, validated before any trial runs.

A configuration is a preset (``paper``, ``quick``, ``steer``: the files in ``presets/``) or a
YAML file.
A file may be partial: ``base: paper`` (the default) or ``base: quick`` names the preset it
starts from, and every key it sets replaces the base's value (mappings merge key by key, lists
are replaced whole). Every error names the offending key path, e.g.
``learning.population: must be an integer >= 3, got 2`` or
``unknown key evoluton (did you mean evolution?)``.

The run mode is a command-line choice, not part of the file: see ``RUN_MODES``,
``validate_mode`` and ``validate_run`` (the Lamarckian mode needs ``brain.encoding: grid``).
``config_to_dict`` gives the full resolved configuration as plain JSON data
(it is recorded at the start of a run) and ``load_config`` accepts that dict back.

The physics, controller and fitness sections are checked by the classes that use them
(``tol_sim.world.PhysicsSettings``, ``tol_controller.controller.ControllerSettings``,
``tol_evolution.run.fitness.FitnessParams``), so there is one definition of each setting. The
simulator's classes are imported on first load, not with this module, because ``tol_sim.world``
imports pybullet.
"""

from __future__ import annotations

import dataclasses
import difflib
import json
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

from tol_controller.body import MAX_MODULES as BODY_MAX_MODULES
from tol_controller.checks import (
    is_real,
    require_bool,
    require_choice,
    require_int,
    require_number,
    require_probability,
)
from tol_controller.controller import ControllerSettings
from tol_controller.yaml_files import read_yaml_file
from tol_evolution.genome.cppn import NeatParams
from tol_evolution.genome.decode import CHOICES, DEFAULT_GAIT_SCALE, GaitScale
from tol_evolution.genome.grid import GENE_PROBABILITY, MUTATION_SIGMA, GridParams
from tol_evolution.genome.grid import HALF as GRID_HALF
from tol_evolution.optim.ea import EAParams
from tol_evolution.optim.revde import RevDEParams
from tol_evolution.run.fitness import TARGET_DIRECTIONS_DEG, TARGET_DISTANCE, FitnessParams
from tol_sim.outcome import MAX_DURATION

if TYPE_CHECKING:
    from tol_sim.world import PhysicsSettings

PRESETS_DIR = Path(__file__).parent / "presets"
PRESETS: tuple[str, ...] = ("paper", "quick", "steer")
# The paper's two methods (the analysis compares these), and every mode a run may have: the
# follow-up's Lamarckian mode as well (learned weights written back into the genotype).
MODES: tuple[str, ...] = ("evolution_only", "evolution_learning")
LAMARCKIAN = "lamarckian"
RUN_MODES: tuple[str, ...] = (*MODES, LAMARCKIAN)
LEARNING_MODES: tuple[str, ...] = ("evolution_learning", LAMARCKIAN)
# Brain genotypes: the paper's CPPN, the follow-up's grid (tol_evolution.genome.grid).
ENCODINGS: tuple[str, ...] = ("cppn", "grid")
CHOOSE_RULES: tuple[str, ...] = CHOICES

# The NEAT mutation parameters a config sets (genome.neat); their defaults are cppn.NeatParams's
# (docs/evolution.md "Genotypes"; weight_sigma 0.2 as the authors' MultiNEAT perturbation,
# uniform in +-0.2: docs/decisions.md).
NEAT_PROBABILITIES: tuple[str, ...] = ("add_connection", "add_node", "weight_mutation",
                                       "activation_mutation", "weight_replace")
NEAT_KEYS: tuple[str, ...] = (*NEAT_PROBABILITIES, "weight_sigma", "max_weight",
                              "start_mutations")
NEAT_DEFAULTS: Mapping[str, float | int] = MappingProxyType(
    {key: getattr(NeatParams(), key) for key in NEAT_KEYS})


class ConfigError(ValueError):
    """A configuration key or value is wrong; the message names its key path."""


@dataclass(frozen=True)
class TrialParams:
    """One assessment: a trial of ``duration`` seconds toward each target direction."""

    duration: float = 50.0
    target_directions_deg: tuple[float, ...] = TARGET_DIRECTIONS_DEG
    target_distance: float = TARGET_DISTANCE

    def __post_init__(self) -> None:
        """Validate every field; the ValueError starts with the field's name."""
        object.__setattr__(self, "duration", require_number(
            "duration", self.duration, 0, strict=True, maximum=MAX_DURATION))
        object.__setattr__(self, "target_distance", require_number(
            "target_distance", self.target_distance, 0, strict=True))
        directions = self.target_directions_deg
        if not (isinstance(directions, (list, tuple)) and directions):
            raise ValueError(f"target_directions_deg: must be a non-empty list of angles in "
                             f"degrees, got {directions!r}")
        object.__setattr__(self, "target_directions_deg", tuple(
            require_number(f"target_directions_deg[{i}]", d) for i, d in enumerate(directions)))


@dataclass(frozen=True)
class GenomeParams:
    """Body decoding and CPPN genome parameters (docs/evolution.md "Genotypes")."""

    max_modules: int = 10                      # including the core
    choose: str = "highest"                    # which CPPN output score wins
    # Brain CPPN output -> CPG weight: a name of decode.GAIT_SCALES or a range [low, high].
    gait_scale: str | tuple[float, float] = DEFAULT_GAIT_SCALE
    neat: Mapping[str, float | int] = field(default_factory=lambda: NEAT_DEFAULTS)

    def __post_init__(self) -> None:
        """Validate every field; the ValueError starts with the field's name."""
        require_int("max_modules", self.max_modules, 1, BODY_MAX_MODULES)
        require_choice("choose", self.choose, CHOOSE_RULES)
        try:
            scale = GaitScale.of(self.gait_scale)
        except ValueError as exc:
            raise ValueError(f"gait_scale: {exc}") from None
        if not isinstance(self.gait_scale, str):
            object.__setattr__(self, "gait_scale", (scale.low, scale.high))
        object.__setattr__(self, "neat", MappingProxyType(_check_neat(self.neat)))

    @property
    def scale(self) -> GaitScale:
        """The gait scale: how a brain CPPN output becomes a weight, and learning's box."""
        return GaitScale.of(self.gait_scale)


# Learning's initial perturbations: the authors' N(0, 1) in CPPN-output units, which the gait
# scale turns into weight units (sigma 2 for w = 2o - 1).
INIT_SIGMA_OUTPUT = 1.0
# RevDEknn keys that derive from genome.gait_scale (never set apart from it).
DERIVED_LEARNING_KEYS: tuple[str, ...] = ("lower", "upper", "init_sigma")


def learning_params(raw: Mapping[str, Any], scale: GaitScale) -> RevDEParams:
    """The RevDEknn settings of a config: ``raw`` with the bounds and the perturbation scale
    derived from the gait scale. A config that sets them to anything else is refused, naming
    the keys: inherited and learned brains must live in the same box."""
    derived = {"lower": scale.low, "upper": scale.high,
               "init_sigma": scale.sigma(INIT_SIGMA_OUTPUT)}
    apart = [k for k in DERIVED_LEARNING_KEYS
             if k in raw and not (is_real(raw[k]) and float(raw[k]) == derived[k])]
    if apart:
        given = ", ".join(f"learning.{k} = {raw[k]!r}" for k in apart)
        want = ", ".join(f"{k} = {derived[k]:g}" for k in apart)
        raise ConfigError(
            f"{given}: set apart from genome.gait_scale ({scale.name}: weights in "
            f"[{scale.low:g}, {scale.high:g}], which gives {want}); learning's bounds and "
            f"perturbation scale derive from the gait scale: change genome.gait_scale instead")
    return _params(RevDEParams, {**raw, **derived}, "learning")


def _check_neat(neat: Any) -> dict[str, float | int]:
    if not isinstance(neat, Mapping):
        raise ValueError(f"neat: must be a mapping, got {type(neat).__name__}")
    _check_keys(neat, tuple(NEAT_DEFAULTS), "neat")
    missing = [k for k in NEAT_DEFAULTS if k not in neat]
    if missing:
        raise ValueError(f"neat: missing {', '.join(missing)}")
    out: dict[str, float | int] = {}
    for key in NEAT_DEFAULTS:
        path = f"neat.{key}"
        if key in NEAT_PROBABILITIES:
            out[key] = require_probability(path, neat[key])
        elif key == "start_mutations":
            out[key] = require_int(path, neat[key], 0)
        else:
            out[key] = require_number(path, neat[key], 0, strict=True)
    return out


@dataclass(frozen=True)
class BrainParams:
    """The brain genotype (docs/evolution.md "The grid brain genotype"): ``encoding`` cppn
    (the paper's, the default) or grid (the follow-up's); ``sigma`` and ``gene_probability``
    are the grid's mutation (sigma in CPPN-output units, x the gait scale's slope)."""

    encoding: str = "cppn"
    sigma: float = MUTATION_SIGMA
    gene_probability: float = GENE_PROBABILITY

    def __post_init__(self) -> None:
        """Validate every field; the ValueError starts with the field's name."""
        require_choice("encoding", self.encoding, ENCODINGS)
        grid = GridParams(self.sigma, self.gene_probability)
        object.__setattr__(self, "sigma", grid.sigma)
        object.__setattr__(self, "gene_probability", grid.gene_probability)


@dataclass(frozen=True)
class RecordParams:
    """What each /trials record keeps of its trial (everything by default).

    ``path_every``: every k-th 0.2 s path sample, the last one always; 0 keeps none. The
    path is most of a record (8.0 of 8.3 KB for a 50 s trial, ~27 GB for the paper's ten
    Evolution + Learning runs); the scores, distances and path length are kept whatever k."""

    path_every: int = 1

    def __post_init__(self) -> None:
        require_int("path_every", self.path_every, 0)


@dataclass(frozen=True)
class ExperimentConfig:
    """A whole experiment's parameters; build it with ``load_config``.

    ``physics``, ``controller`` and ``fitness`` hold every field of PhysicsSettings,
    ControllerSettings and FitnessParams (resolved, read-only); the methods build them.
    """

    name: str
    evolution: EAParams
    learning: RevDEParams
    trial: TrialParams
    physics: Mapping[str, Any]
    controller: Mapping[str, Any]
    fitness: Mapping[str, Any]
    genome: GenomeParams
    record: RecordParams = field(default_factory=RecordParams)
    brain: BrainParams = field(default_factory=BrainParams)

    def physics_settings(self) -> PhysicsSettings:
        """The simulator's PhysicsSettings (imports tol_sim, hence pybullet)."""
        return _simulator()[0](**self.physics)

    def controller_settings(self) -> ControllerSettings:
        """The controller's settings, as every trial of this experiment uses them."""
        return ControllerSettings(**self.controller)

    def fitness_params(self) -> FitnessParams:
        """The constants of equation 8 for this experiment."""
        return FitnessParams(**self.fitness)

    def trials_per_run(self, mode: str) -> int:
        """Trials a whole run takes in ``mode``: robots x brains per robot x targets."""
        brains = self.learning.assessments if validate_mode(mode) in LEARNING_MODES else 1
        return self.evolution.robots_per_run * brains * len(self.trial.target_directions_deg)


def validate_mode(mode: str) -> str:
    """Return ``mode`` if it is a run mode this project implements; else a ConfigError."""
    if mode in RUN_MODES:
        return mode
    expected = ", ".join(RUN_MODES)
    raise ConfigError(f"unknown mode {mode!r} (expected {expected}){_suggest(mode, RUN_MODES)}")


def validate_run(mode: str, cfg: ExperimentConfig) -> str:
    """``mode`` if a run of ``cfg`` can have it; else a ConfigError saying why in one line."""
    validate_mode(mode)
    if mode == LAMARCKIAN and cfg.brain.encoding != "grid":
        raise ConfigError(f"mode lamarckian needs brain.encoding: grid (this config's is "
                          f"{cfg.brain.encoding}; set it in the config file, or --encoding "
                          f"grid): a CPPN cannot be set to given weights, so learned brains "
                          f"have nowhere to be written back")
    return mode


def _simulator() -> tuple[type, type]:
    """PhysicsSettings and the trial Schedule, imported when first needed (pybullet)."""
    from tol_sim.trial import Schedule
    from tol_sim.world import PhysicsSettings
    return PhysicsSettings, Schedule


def _suggest(word: Any, choices: tuple[str, ...] | list[str]) -> str:
    close = difflib.get_close_matches(str(word), list(choices), n=1)
    return f" (did you mean {close[0]}?)" if close else ""


def _check_keys(raw: Mapping[str, Any], allowed: tuple[str, ...], path: str) -> None:
    for key in raw:
        if key not in allowed:
            where = f"{path}.{key}" if path else str(key)
            raise ValueError(f"unknown key {where}{_suggest(key, allowed)}")


def _read_yaml(path: Path) -> dict[str, Any]:
    # The project's one reader (tol_controller.yaml_files): YAML 1.2 numbers (1e-10 is a
    # number), keys named twice, merge keys and alias bombs refused, at most 1 MiB.
    data = read_yaml_file(path, "config", ConfigError)
    if data is None:
        raise ConfigError(f"{path}: empty; a config file sets at least one key (`base: quick` "
                          f"alone is the quick preset), it never means the paper preset "
                          f"by default")
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: must be a mapping of sections, got {type(data).__name__}")
    return data


def _merge(base: Mapping[str, Any], top: Mapping[str, Any]) -> dict[str, Any]:
    """``top`` over ``base``: mappings merge key by key, anything else is replaced."""
    out = dict(base)
    for key, value in top.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), Mapping):
            out[key] = _merge(out[key], value)
        else:
            out[key] = value
    return out


def _based(raw: Mapping[str, Any], seen: tuple[str, ...]) -> dict[str, Any]:
    """``raw`` merged over its base preset (default paper; the paper preset is the root)."""
    raw = dict(raw)
    base = raw.pop("base", None if seen[-1:] == ("paper",) else "paper")
    if base is None:
        return raw
    if base not in PRESETS:
        raise ConfigError(f"base: unknown preset {base!r} (expected {' or '.join(PRESETS)})"
                          f"{_suggest(base, PRESETS)}")
    if base in seen:
        raise ConfigError(f"base: preset {base!r} is its own base ({' -> '.join(seen)})")
    return _merge(_based(_read_yaml(PRESETS_DIR / f"{base}.yaml"), (*seen, base)), raw)


def _source_tree(source: str | os.PathLike | Mapping[str, Any]) -> dict[str, Any]:
    if isinstance(source, Mapping):
        return _based(source, ())
    if isinstance(source, str) and source in PRESETS:
        return _based(_read_yaml(PRESETS_DIR / f"{source}.yaml"), (source,))
    path = Path(source)
    if not path.is_file():
        hint = _suggest(source, PRESETS) if isinstance(source, str) else ""
        raise ConfigError(f"no preset or file {str(source)!r} (presets: {', '.join(PRESETS)})"
                          f"{hint}")
    raw = _read_yaml(path)
    raw.setdefault("name", path.stem)
    return _based(raw, ())


_SECTIONS: tuple[str, ...] = ("name", "evolution", "learning", "trial", "physics", "controller",
                              "fitness", "genome", "record", "brain")


def _mapping(tree: Mapping[str, Any], key: str) -> Mapping[str, Any]:
    value = tree.get(key)
    if not isinstance(value, Mapping):
        raise ConfigError(f"{key}: must be a mapping, got {type(value).__name__}")
    return value


def _params(cls: type, raw: Mapping[str, Any], path: str) -> Any:
    """Build one of this package's dataclasses; their errors start with the field name."""
    unknown = "unknown key "
    try:
        _check_keys(raw, tuple(f.name for f in dataclasses.fields(cls)), "")
        return cls(**raw)
    except ValueError as exc:
        message = str(exc)
        if message.startswith(unknown):
            raise ConfigError(f"{unknown}{path}.{message[len(unknown):]}") from None
        raise ConfigError(f"{path}.{message}") from None


def _settings(cls: type, raw: Mapping[str, Any], path: str) -> dict[str, Any]:
    """Every field of a settings class, resolved; the class itself checks the values.

    Types follow each field's annotation (an int field takes integers only, a float field any
    number); a value the class refuses is blamed on its key by trying it alone.
    """
    types = {f.name: f.type if isinstance(f.type, str) else f.type.__name__
             for f in dataclasses.fields(cls)}
    try:
        _check_keys(raw, tuple(types), path)
    except ValueError as exc:
        raise ConfigError(str(exc)) from None
    values: dict[str, Any] = {}
    for key, value in raw.items():
        where = f"{path}.{key}"
        try:
            if types[key] == "bool":
                require_bool(where, value)
            if types[key] == "int":
                value = require_int(where, value)
            elif types[key] == "float":
                value = require_number(where, value)
            elif types[key] == "str" and not isinstance(value, str):
                raise ValueError(f"{where}: must be a string, got {value!r}")
            cls(**{key: value})
        except ValueError as exc:
            message = str(exc)
            if message.startswith(f"{key}:"):        # the class names the field: the path
                message = where + message[len(key):]
            raise ConfigError(message if message.startswith(where) else f"{where}: {message}"
                              ) from None
        values[key] = value
    try:
        return dataclasses.asdict(cls(**values))
    except ValueError as exc:
        raise ConfigError(f"{path}: {exc}") from None


def _build(tree: Mapping[str, Any]) -> ExperimentConfig:
    try:
        _check_keys(tree, _SECTIONS, "")
    except ValueError as exc:
        raise ConfigError(str(exc)) from None
    name = tree.get("name")
    if not (isinstance(name, str) and name.strip()):
        raise ConfigError(f"name: must be a non-empty string, got {name!r}")
    physics_class, schedule = _simulator()
    physics = _settings(physics_class, _mapping(tree, "physics"), "physics")
    controller = _settings(ControllerSettings, _mapping(tree, "controller"), "controller")
    try:
        schedule.of(physics_class(**physics), ControllerSettings(**controller))
    except ValueError as exc:
        raise ConfigError(f"physics.physics_rate, controller.control_rate: {exc}") from None
    genome = _params(GenomeParams, _mapping(tree, "genome"), "genome")
    brain = _params(BrainParams, _mapping(tree, "brain") if "brain" in tree else {}, "brain")
    if brain.encoding == "grid" and genome.max_modules > GRID_HALF:
        raise ConfigError(f"genome.max_modules: at most {GRID_HALF} with brain.encoding grid "
                          f"(every hinge must have a cell of the grid), got "
                          f"{genome.max_modules}")
    return ExperimentConfig(
        name=name,
        evolution=_params(EAParams, _mapping(tree, "evolution"), "evolution"),
        learning=learning_params(_mapping(tree, "learning"), genome.scale),
        trial=_params(TrialParams, _mapping(tree, "trial"), "trial"),
        physics=MappingProxyType(physics),
        controller=MappingProxyType(controller),
        fitness=MappingProxyType(_settings(FitnessParams, _mapping(tree, "fitness"), "fitness")),
        genome=genome,
        record=_params(RecordParams, tree.get("record") or {}, "record"),
        brain=brain,
    )


def load_config(source: str | os.PathLike | Mapping[str, Any],
                overrides: Mapping[str, Any] | None = None) -> ExperimentConfig:
    """Load and validate a preset name, a YAML file path or a mapping (e.g. config_to_dict).

    ``overrides`` are nested mappings applied last (tests, command-line options). A file that
    sets no ``name`` is named after its file. Raises ConfigError naming the key path.
    """
    tree = _source_tree(source)
    if overrides:
        tree = _merge(tree, overrides)
    return _build(tree)


def _plain(value: Any) -> Any:
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: _plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, Mapping):
        return {key: _plain(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(item) for item in value]
    return value


def config_to_dict(cfg: ExperimentConfig) -> dict[str, Any]:
    """The full resolved configuration as plain JSON data; ``load_config`` accepts it back.
    The ``brain`` section is left out when it is the default (the paper's CPPN), so a CPPN
    run records the config it recorded before the section existed, bit for bit."""
    out = _plain(cfg)
    if cfg.brain == BrainParams():
        del out["brain"]
    return out


def same_run_file(recorded: Any, expected: Mapping[str, Any], cfg: ExperimentConfig) -> bool:
    """Whether a recorded run or campaign file (run.json, campaign.json: ``config`` and other
    keys) is the one ``expected`` (the same keys) describes, its config ``cfg``."""
    if not isinstance(recorded, Mapping):
        return False
    others = json.loads(json.dumps({k: v for k, v in expected.items() if k != "config"}))
    return ({k: v for k, v in recorded.items() if k != "config"} == others
            and same_config(recorded.get("config"), cfg))


# Settings that a run's recorded config lacks when it was recorded before they existed, with the
# value the code used then. Today's default may differ (solver_residual: PyBullet's own 1e-7
# until issue 24 made 1e-3 the default), and an old run must replay and resume as it was made.
BEFORE_THEY_EXISTED: Mapping[str, Mapping[str, Any]] = MappingProxyType(
    {"physics": MappingProxyType({"solver_residual": 1e-7})})


def load_recorded_config(recorded: Mapping[str, Any]) -> ExperimentConfig:
    """A config a run recorded (its bag's /config, its run.json), validated as load_config does;
    a setting it lacks takes the value it had before the setting existed (BEFORE_THEY_EXISTED),
    else its default."""
    if not isinstance(recorded, Mapping):
        raise ConfigError(f"the recorded config: must be a mapping, got "
                          f"{type(recorded).__name__}")
    tree = dict(recorded)
    for section, values in BEFORE_THEY_EXISTED.items():
        if isinstance(tree.get(section), Mapping):
            tree[section] = {**values, **tree[section]}
    return load_config(tree)


def same_config(recorded: Any, cfg: ExperimentConfig) -> bool:
    """Whether a config recorded by a run (its run.json) is ``cfg``: read back through
    load_recorded_config first, so a run recorded before a setting existed (it takes the value
    the setting had then) still counts as the same."""
    if recorded == config_to_dict(cfg):
        return True
    try:
        return config_to_dict(load_recorded_config(recorded)) == config_to_dict(cfg)
    except (ConfigError, TypeError, ValueError):
        return False
