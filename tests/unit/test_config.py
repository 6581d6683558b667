"""Unit tests for tol_evolution.run.config: presets, partial files, and errors naming the key."""

import json
from pathlib import Path

import pytest

from tol_controller.controller import ControllerSettings
from tol_evolution.optim.ea import EAParams
from tol_evolution.optim.revde import RevDEParams
from tol_evolution.run.config import (
    MODES,
    NEAT_DEFAULTS,
    RUN_MODES,
    BrainParams,
    ConfigError,
    ExperimentConfig,
    GenomeParams,
    TrialParams,
    config_to_dict,
    load_config,
    validate_mode,
    validate_run,
)
from tol_evolution.run.fitness import FitnessParams
from tol_sim.world import PhysicsSettings


def test_paper_preset_has_the_papers_values():
    cfg = load_config("paper")
    assert cfg.name == "paper"
    assert cfg.evolution == EAParams(population=100, offspring=50, generations=30, tournament=2,
                                     crossover_prob=0.8, mutation_prob=0.8, survivors="paper")
    assert cfg.learning == RevDEParams(population=10, scaling=0.5, crossover=0.9,
                                          neighbours=3, iterations=10, init_sigma=2.0,
                                          lower=-3.0, upper=1.0, clip_initial=False)
    assert cfg.trial == TrialParams(duration=50.0, target_directions_deg=(0.0, 120.0, 240.0),
                                    target_distance=10.0)
    assert cfg.physics_settings() == PhysicsSettings(physics_rate=120.0, solver_iterations=30,
                                                     solver_residual=1e-3,
                                                     contact_threshold=0.002, friction=1.0,
                                                     servo_gain=0.9 / 0.125, start_heading=90.0)
    assert cfg.controller_settings() == ControllerSettings(control_rate=8.0, integrator="rk4",
                                                           steering_exponent=7.0)
    assert cfg.fitness_params() == FitnessParams(omega=0.01, epsilon=1e-10, min_progress=0.10)
    assert cfg.genome == GenomeParams(max_modules=10, choose="highest",
                                      gait_scale="authors", neat=NEAT_DEFAULTS)
    assert dict(cfg.genome.neat) == {
        "add_connection": 0.08, "add_node": 0.01, "weight_mutation": 0.90,
        "activation_mutation": 0.03, "weight_sigma": 0.2, "weight_replace": 0.1,
        "max_weight": 8.0, "start_mutations": 10}


def test_paper_preset_equals_the_code_defaults():
    from tol_evolution.genome.cppn import NeatParams

    cfg = load_config("paper")
    assert cfg.evolution == EAParams()
    assert cfg.learning == RevDEParams()
    assert cfg.trial == TrialParams()
    assert cfg.fitness_params() == FitnessParams()
    assert cfg.genome == GenomeParams()
    assert NeatParams(**cfg.genome.neat) == NeatParams()


@pytest.mark.parametrize(("scale", "bounds", "sigma"), [
    ("authors", (-3.0, 1.0), 2.0), ("symmetric", (-3.0, 3.0), 3.0), ("unit", (-1.0, 1.0), 1.0),
    ([-2, 4], (-2.0, 4.0), 3.0)])
def test_learning_bounds_and_perturbations_derive_from_the_gait_scale(scale, bounds, sigma):
    cfg = load_config("paper", {"genome": {"gait_scale": scale}})
    assert (cfg.learning.lower, cfg.learning.upper) == bounds == (cfg.genome.scale.low,
                                                                  cfg.genome.scale.high)
    assert cfg.learning.init_sigma == sigma  # N(0, 1) in CPPN-output units, in weights
    assert load_config(config_to_dict(cfg)) == cfg  # the recorded config loads back


def test_learning_values_equal_to_the_derived_ones_are_accepted():
    cfg = load_config("paper", {"learning": {"lower": -3, "upper": 1.0, "init_sigma": 2}})
    assert cfg == load_config("paper")


def test_clipping_the_initial_perturbations_is_an_option():
    assert load_config("paper").learning.clip_initial is False
    assert load_config("paper", {"learning": {"clip_initial": True}}).learning.clip_initial


def test_start_heading_and_servo_are_physics_settings():
    cfg = load_config("paper", {"physics": {"start_heading": 0, "servo_gain": 72.0}})
    assert cfg.physics_settings().start_heading == 0.0
    assert cfg.physics_settings().servo_gain == 72.0


# preset: (population, offspring, generations), (learning population, iterations), robots per
# run, brains per robot with learning
PRESET_SIZES = {
    "paper": ((100, 50, 30), (10, 10), 1600, 110),
    "quick": ((12, 6, 4), (6, 4), 36, 30),
    "steer": ((24, 12, 6), (10, 5), 96, 60),
}


@pytest.mark.parametrize("preset", PRESET_SIZES)
def test_a_preset_has_its_sizes_and_its_trials_per_run(preset):
    evolution, learning, robots, brains = PRESET_SIZES[preset]
    cfg = load_config(preset)
    assert cfg.name == preset
    assert (cfg.evolution.population, cfg.evolution.offspring,
            cfg.evolution.generations) == evolution
    assert (cfg.learning.population, cfg.learning.iterations) == learning
    assert cfg.evolution.robots_per_run == robots and cfg.learning.assessments == brains
    assert cfg.trials_per_run("evolution_only") == robots * 3
    assert cfg.trials_per_run("evolution_learning") == robots * brains * 3


def test_quick_preset_is_the_paper_scaled_down():
    cfg, paper = load_config("quick"), load_config("paper")
    assert cfg.trial.duration == 30.0
    assert cfg.fitness["min_progress"] == pytest.approx(0.10 * 30 / 50)
    # Everything else (but the sizes) is the paper's.
    assert cfg.physics == paper.physics and cfg.controller == paper.controller
    assert cfg.genome == paper.genome
    assert cfg.learning.scaling == paper.learning.scaling
    # The learner's box is the genome's: the authors' gait scale, unclipped first perturbations.
    assert (cfg.learning.lower, cfg.learning.upper, cfg.learning.init_sigma) == (-3.0, 1.0, 2.0)
    assert cfg.learning.clip_initial is False


def test_steer_preset_is_the_quick_preset_at_the_steer_scale():
    cfg, quick = load_config("steer"), load_config("quick")
    # Only the sizes differ from the quick preset: the same trials, fitness, physics, genome.
    assert cfg.trial == quick.trial and cfg.fitness == quick.fitness
    assert cfg.physics == quick.physics and cfg.controller == quick.controller
    assert cfg.genome == quick.genome


def test_resolved_settings_hold_every_field():
    cfg = load_config("paper")
    assert set(cfg.physics) == set(PhysicsSettings.__dataclass_fields__)
    assert set(cfg.controller) == set(ControllerSettings.__dataclass_fields__)
    assert set(cfg.fitness) == {"omega", "epsilon", "min_progress", "aggregate"}


def test_config_to_dict_is_json_and_loads_back_equal():
    for name in ("paper", "quick", "steer"):
        cfg = load_config(name)
        data = json.loads(json.dumps(config_to_dict(cfg)))
        assert data["evolution"]["population"] == cfg.evolution.population
        assert data["trial"]["target_directions_deg"] == [0.0, 120.0, 240.0]
        assert load_config(data) == cfg


def test_a_partial_file_starts_from_its_base(tmp_path: Path):
    path = tmp_path / "tiny.yaml"
    path.write_text("base: quick\nevolution:\n  generations: 2\nphysics:\n  friction: 0.8\n")
    cfg, quick = load_config(path), load_config("quick")
    assert cfg.name == "tiny"
    assert cfg.evolution.generations == 2
    assert cfg.evolution.population == quick.evolution.population == 12
    assert cfg.physics["friction"] == 0.8
    assert cfg.physics["physics_rate"] == quick.physics["physics_rate"]
    assert cfg.trial == quick.trial


def test_a_file_without_base_starts_from_the_paper(tmp_path: Path):
    path = tmp_path / "mine.yaml"
    path.write_text("name: longer\nevolution:\n  generations: 50\n")
    cfg = load_config(str(path))
    assert cfg.name == "longer"
    assert cfg.evolution.generations == 50
    assert cfg.evolution.population == 100


def test_an_empty_file_is_refused_not_taken_for_the_paper_preset(tmp_path: Path):
    """A truncated or forgotten file must not silently start a days-long paper run."""
    path = tmp_path / "empty.yaml"
    path.write_text("# nothing set yet\n")
    with pytest.raises(ConfigError, match=r"empty\.yaml: empty; a config file sets at least"):
        load_config(path)
    path.write_text("base: paper\n")
    assert load_config(path).evolution == load_config("paper").evolution


def test_lists_are_replaced_whole(tmp_path: Path):
    cfg = load_config("paper", {"trial": {"target_directions_deg": [90]}})
    assert cfg.trial.target_directions_deg == (90.0,)
    assert cfg.trials_per_run("evolution_only") == 1600


def test_overrides_apply_on_top():
    cfg = load_config("quick", {"learning": {"iterations": 2}, "name": "test"})
    assert cfg.learning.iterations == 2 and cfg.learning.population == 6
    assert cfg.name == "test"


def test_exponent_notation_reads_as_a_number(tmp_path: Path):
    path = tmp_path / "eps.yaml"
    path.write_text("fitness:\n  epsilon: 1e-9\n")
    assert load_config(path).fitness["epsilon"] == 1e-9


@pytest.mark.parametrize(("overrides", "message"), [
    ({"evoluton": {}}, "unknown key evoluton (did you mean evolution?)"),
    ({"evolution": {"populaton": 5}}, "unknown key evolution.populaton (did you mean "
                                      "population?)"),
    ({"genome": {"neat": {"add_nod": 0.1}}}, "unknown key genome.neat.add_nod (did you mean "
                                             "add_node?)"),
    ({"physics": {"frction": 0.5}}, "unknown key physics.frction (did you mean friction?)"),
    ({"physics": {"gravity_vector": [0, 0, -9.81]}}, "unknown key physics.gravity_vector"),
    ({"controller": {"rate": 8}}, "unknown key controller.rate"),
    ({"learning": {"population": 2}}, "learning.population: must be an integer >= 3 and <= "
                                      "10000, got 2"),
    # Sizes that would exhaust memory or build what the simulator cannot (10**9 robots hung
    # the run at its start; 100000 modules raised a BodyError traceback from the run).
    ({"evolution": {"population": 10**9}}, "evolution.population: must be an integer >= 2 "
                                           "and <= 10000, got 1000000000"),
    ({"evolution": {"offspring": 10001}}, "evolution.offspring: must be an integer >= 1 and "
                                          "<= 10000"),
    ({"learning": {"iterations": 10**6}}, "learning.iterations: must be an integer >= 0 and "
                                          "<= 10000"),
    ({"genome": {"max_modules": 100000}}, "genome.max_modules: must be an integer >= 1 and <= "
                                          "200, got 100000"),
    # The servo model updates every whole number of physics steps (a traceback from the run).
    ({"physics": {"physics_rate": 1e6}}, "physics.physics_rate: the servo period of 0.00833333 "
                                         "s is not a whole number of physics steps at 1e+06 Hz"),
    ({"physics": {"servo_rate": 7.0}}, "physics.servo_rate: the servo period of 0.142857 s"),
    ({"evolution": {"population": 10.5}}, "evolution.population: must be an integer"),
    ({"evolution": {"mutation_prob": "high"}}, "evolution.mutation_prob: must be a probability"),
    ({"evolution": {"crossover_prob": 1.2}}, "evolution.crossover_prob: must be a probability"),
    ({"evolution": {"survivors": "best"}}, "evolution.survivors: must be one of paper, "
                                           "tournament, got 'best'"),
    ({"evolution": {"offspring": 150}}, "evolution.offspring: must be <= population (100)"),
    ({"evolution": [1, 2]}, "evolution: must be a mapping, got list"),
    ({"learning": {"neighbours": 0}}, "learning.neighbours: must be an integer >= 1"),
    ({"learning": {"crossover": 0.0}}, "learning.crossover: must be in (0, 1]"),
    ({"learning": {"iterations": -1}}, "learning.iterations: must be an integer >= 0"),
    ({"learning": {"upper": -2.0}}, "learning.upper = -2.0: set apart from genome.gait_scale "
                                    "(authors: weights in [-3, 1], which gives upper = 1)"),
    ({"learning": {"lower": -1.0, "init_sigma": 1.0}},
     "learning.lower = -1.0, learning.init_sigma = 1.0: set apart from genome.gait_scale"),
    ({"learning": {"clip_initial": "no"}}, "learning.clip_initial: must be true or false"),
    ({"physics": {"start_heading": "north"}}, "physics.start_heading: must be a finite number"),
    ({"physics": {"servo_gain": 0}}, "physics.servo_gain: must be a finite number > 0, got 0.0"),
    ({"learning": {"scaling": 0}}, "learning.scaling: must be a finite number > 0"),
    ({"trial": {"duration": -5}}, "trial.duration: must be a finite number > 0 and <= 3600, "
                                  "got -5"),
    ({"trial": {"duration": 1e307}}, "trial.duration: must be a finite number > 0 and <= 3600"),
    ({"trial": {"target_directions_deg": []}}, "trial.target_directions_deg: must be a "
                                               "non-empty list"),
    ({"trial": {"target_directions_deg": [0, "north"]}}, "trial.target_directions_deg[1]: "),
    ({"physics": {"friction": -1.0}},
     "physics.friction: must be a finite number >= 0, got -1.0"),
    ({"physics": {"solver_iterations": 2.5}}, "physics.solver_iterations: must be an integer"),
    ({"physics": {"physics_rate": True}}, "physics.physics_rate: must be a finite number"),
    ({"controller": {"integrator": "rk5"}},
    "controller.integrator: must be one of rk4, euler, exact"),
    ({"controller": {"control_rate": 7.0}}, "physics.physics_rate, controller.control_rate: "
                                            "the control period of 0.142857 s"),
    ({"fitness": {"epsilon": 0}}, "fitness.epsilon: must be a finite number > 0, got 0"),
    ({"fitness": {"omega": "small"}}, "fitness.omega: must be a finite number"),
    ({"genome": {"choose": "middle"}},
     "genome.choose: must be one of highest, lowest, got 'middle'"),
    ({"genome": {"max_modules": 0}}, "genome.max_modules: must be an integer >= 1"),
    ({"genome": {"gait_scale": [1, -1]}}, "genome.gait_scale: a gait scale range [low, high] "
                                          "needs finite numbers with low < high"),
    ({"genome": {"gait_scale": "fast"}}, "genome.gait_scale: unknown gait scale 'fast' "
                                         "(expected authors, symmetric, unit or a range"),
    ({"genome": {"weight_range": [-1, 1]}}, "unknown key genome.weight_range"),
    ({"genome": {"neat": {"add_node": 1.5}}}, "genome.neat.add_node: must be a probability"),
    ({"genome": {"neat": {"start_mutations": 2.5}}}, "genome.neat.start_mutations: must be an "
                                                     "integer >= 0"),
    ({"genome": {"neat": {"max_weight": -8}}}, "genome.neat.max_weight: must be a finite "
                                               "number > 0"),
    ({"name": ""}, "name: must be a non-empty string"),
    # The brain genotype (issue 26).
    ({"brain": {"encoding": "neat"}}, "brain.encoding: must be one of cppn, grid, got 'neat'"),
    ({"brain": {"encodng": "grid"}}, "unknown key brain.encodng (did you mean encoding?)"),
    ({"brain": "grid"}, "brain: must be a mapping, got str"),
    ({"brain": {"sigma": -0.5}}, "brain.sigma: must be a finite number >= 0 and <= 100"),
    ({"brain": {"sigma": 1e300}}, "brain.sigma: must be a finite number >= 0 and <= 100"),
    ({"brain": {"sigma": "wide"}}, "brain.sigma: must be a finite number"),
    ({"brain": {"gene_probability": 1.5}}, "brain.gene_probability: must be a probability"),
    ({"brain": {"encoding": "grid"}, "genome": {"max_modules": 12}},
     "genome.max_modules: at most 11 with brain.encoding grid"),
])
def test_bad_values_are_refused_naming_the_key_path(overrides: dict, message: str):
    with pytest.raises(ConfigError) as err:
        load_config("paper", overrides)
    assert str(err.value).startswith(message)


def test_a_bad_value_in_a_file_is_refused_before_anything_runs(tmp_path: Path):
    path = tmp_path / "bad.yaml"
    path.write_text("base: quick\nlearning:\n  population: 2\n")
    with pytest.raises(ConfigError, match=r"^learning\.population: must be an integer >= 3"):
        load_config(path)


def test_an_unknown_base_is_refused_with_a_suggestion(tmp_path: Path):
    path = tmp_path / "based.yaml"
    path.write_text("base: quik\n")
    with pytest.raises(ConfigError, match=r"base: unknown preset 'quik'.*did you mean quick"):
        load_config(path)


def test_an_unknown_preset_or_missing_file_is_refused():
    with pytest.raises(ConfigError, match=r"no preset or file 'papr'.*did you mean paper"):
        load_config("papr")
    with pytest.raises(ConfigError, match="no preset or file"):
        load_config("/nonexistent/experiment.yaml")


def test_a_file_that_is_not_a_mapping_is_refused(tmp_path: Path):
    path = tmp_path / "list.yaml"
    path.write_text("- 1\n- 2\n")
    with pytest.raises(ConfigError, match="must be a mapping of sections"):
        load_config(path)
    path.write_text("evolution: [unclosed\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_config(path)


def test_config_errors_are_value_errors():
    assert issubclass(ConfigError, ValueError)


def test_modes_are_evolution_only_and_evolution_learning():
    assert MODES == ("evolution_only", "evolution_learning")
    for mode in MODES:
        assert validate_mode(mode) == mode


def test_a_bad_mode_is_refused_naming_the_valid_ones():
    with pytest.raises(ConfigError, match="unknown mode 'learning' "
                                          r"\(expected evolution_only, evolution_learning, "
                                          r"lamarckian\)"):
        validate_mode("learning")
    with pytest.raises(ConfigError, match="unknown mode 'lamarck' "
                                          r"\(expected evolution_only, evolution_learning, "
                                          r"lamarckian\) \(did you mean lamarckian\?\)"):
        validate_mode("lamarck")
    with pytest.raises(ConfigError, match="unknown mode"):
        load_config("quick").trials_per_run("darwinian")


def test_the_lamarckian_mode_needs_the_grid_encoding():
    assert RUN_MODES == (*MODES, "lamarckian")
    cppn, grid = load_config("quick"), load_config("quick", {"brain": {"encoding": "grid"}})
    with pytest.raises(ConfigError) as err:
        validate_run("lamarckian", cppn)
    assert str(err.value) == ("mode lamarckian needs brain.encoding: grid (this config's is "
                              "cppn; set it in the config file, or --encoding grid): a CPPN "
                              "cannot be set to given weights, so learned brains have nowhere "
                              "to be written back")
    assert "\n" not in str(err.value)
    for mode in RUN_MODES:
        assert validate_run(mode, grid) == mode
    assert grid.trials_per_run("lamarckian") == grid.trials_per_run("evolution_learning")


def test_the_brain_section_is_recorded_only_when_it_is_not_the_papers_cppn():
    cppn = load_config("quick")
    assert cppn.brain == BrainParams() and cppn.brain.encoding == "cppn"
    assert "brain" not in config_to_dict(cppn)       # a CPPN run's /config as before
    assert load_config(config_to_dict(cppn)) == cppn
    grid = load_config("quick", {"brain": {"encoding": "grid", "sigma": 0.25}})
    recorded = config_to_dict(grid)
    assert recorded["brain"] == {"encoding": "grid", "sigma": 0.25, "gene_probability": 0.8}
    assert load_config(json.loads(json.dumps(recorded))) == grid


def test_experiment_config_is_immutable():
    cfg = load_config("quick")
    assert isinstance(cfg, ExperimentConfig)
    with pytest.raises(AttributeError):
        cfg.name = "other"
    with pytest.raises(TypeError):
        cfg.physics["friction"] = 0.1
