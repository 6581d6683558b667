"""A node's parameters as a settings dataclass (tol_controller.parameters): the parameters a
class declares, how values are read and checked, and every node's parameters as documented.

What rclpy does with the specs (declaring, refusing a value of another type, refusing an
unknown parameter) is node_main.declare_settings, tested through the nodes in
tests/integration.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import pytest

from tol_controller.checks import require_number
from tol_controller.parameters import (
    ANY_TYPE,
    NUMBER,
    ParameterSpec,
    command_line_problem,
    group,
    parameter_specs,
    settings_from_parameters,
)


@dataclass(frozen=True)
class Motor:
    gain: float = 2
    steps: int = 3

    def __post_init__(self) -> None:
        require_number("gain", self.gain, 0, strict=True)


@dataclass(frozen=True)
class Tail:
    mode: str = "soft"
    length: float = 0.5


@dataclass(frozen=True)
class Settings:
    name: str = "robot"
    live: bool = True
    count: int = 5
    rate: float = 8                      # an int default: still a double parameter
    target: tuple[float, ...] = (1, 2.5)
    device: Any = field(default="", metadata=ANY_TYPE)
    wait: float = field(default=60, metadata=NUMBER)
    motor: Motor = field(default_factory=Motor, metadata=group(numbers=True))
    tail: Tail = field(default_factory=Tail, metadata=group(only=("mode",)))

    def __post_init__(self) -> None:
        require_number("rate", self.rate, 0, strict=True)


def specs_by_name(cls) -> dict[str, ParameterSpec]:
    return {s.name: s for s in parameter_specs(cls)}


def test_each_field_is_a_parameter_of_its_name_default_and_ros_type():
    """Fields of a group come in its own order after the fields before it; a float field's
    default is a float (a double parameter) even when written as an integer."""
    specs = parameter_specs(Settings)
    assert [s.name for s in specs] == ["name", "live", "count", "rate", "target", "device",
                                       "wait", "gain", "steps", "mode"]
    by_name = specs_by_name(Settings)
    assert by_name["name"] == ParameterSpec("name", "robot")
    assert by_name["live"] == ParameterSpec("live", True)
    assert by_name["count"] == ParameterSpec("count", 5)
    assert by_name["rate"] == ParameterSpec("rate", 8.0)
    assert isinstance(by_name["rate"].default, float)
    assert by_name["target"] == ParameterSpec("target", [1.0, 2.5])   # a double array


def test_an_any_type_field_takes_any_value_and_a_number_field_any_number():
    by_name = specs_by_name(Settings)
    assert by_name["device"] == ParameterSpec("device", "", dynamic=True)
    assert by_name["wait"] == ParameterSpec("wait", 60.0, dynamic=True, number=True)
    assert settings_from_parameters(Settings, {"device": 0}).device == 0
    assert settings_from_parameters(Settings, {"device": "/dev/video2"}).device == "/dev/video2"
    wait = settings_from_parameters(Settings, {"wait": 90}).wait
    assert wait == 90.0 and isinstance(wait, float)


@pytest.mark.parametrize("value", ["soon", True, None, [1.0]])
def test_a_number_field_refuses_anything_but_a_number_naming_the_parameter(value):
    with pytest.raises(ValueError) as info:
        settings_from_parameters(Settings, {"wait": value})
    assert str(info.value) == f"parameter wait must be a number, got {value!r}"


def test_a_group_is_parameters_of_its_own_names_and_numbers_only_where_asked():
    by_name = specs_by_name(Settings)
    assert by_name["gain"] == ParameterSpec("gain", 2.0, dynamic=True, number=True,
                                            group="motor")
    assert by_name["steps"] == ParameterSpec("steps", 3, group="motor")   # an int stays an int
    assert by_name["mode"] == ParameterSpec("mode", "soft", group="tail")  # only the mode


def test_values_build_the_groups_and_the_class_and_the_rest_keep_their_defaults():
    s = settings_from_parameters(Settings, {"count": 7, "gain": 4, "mode": "hard"})
    assert s.count == 7 and s.name == "robot" and s.rate == 8.0
    assert s.motor == Motor(gain=4.0, steps=3)
    assert s.tail == Tail(mode="hard", length=0.5)
    assert settings_from_parameters(Settings, {}) == Settings(rate=8.0, wait=60.0,
                                                              target=[1.0, 2.5])


def test_the_checks_of_a_group_and_of_the_class_name_the_parameter():
    with pytest.raises(ValueError, match=r"^gain: must be a finite number > 0, got 0.0$"):
        settings_from_parameters(Settings, {"gain": 0})
    with pytest.raises(ValueError, match=r"^rate: must be a finite number > 0, got -1.0$"):
        settings_from_parameters(Settings, {"rate": -1.0})


def test_a_value_of_a_parameter_the_class_does_not_have_is_not_taken():
    assert settings_from_parameters(Settings, {"nosuch": 3}) == settings_from_parameters(
        Settings, {})


@dataclass(frozen=True)
class NoDefault:
    robot: str


@dataclass(frozen=True)
class NoRosType:
    names: list = field(default_factory=list)


@dataclass(frozen=True)
class Twice:
    steps: str = ""
    motor: Motor = field(default_factory=Motor, metadata=group())


@dataclass(frozen=True)
class UnknownField:
    motor: Motor = field(default_factory=Motor, metadata=group(only=("gian",)))


@pytest.mark.parametrize(("cls", "words"), [
    (NoDefault, "parameter robot: a settings field needs a default"),
    (NoRosType, "parameter names: no ROS parameter type"),
    (Twice, "parameter steps: declared twice by Twice"),
    (UnknownField, "group motor: Motor has no field gian"),
])
def test_a_class_that_cannot_be_parameters_is_a_type_error(cls, words):
    with pytest.raises(TypeError, match=words):
        parameter_specs(cls)


# -- every node's parameters: names, defaults and ROS types as documented (README) ---------

def table(cls) -> dict[str, tuple[Any, str]]:
    """name -> (default, how it is typed: 'any', 'number' or the default's type)."""
    return {s.name: (s.default, "number" if s.number else "any" if s.dynamic
                     else type(s.default).__name__) for s in parameter_specs(cls)}


def test_sim_node_parameters():
    from tol_sim.sim_node import SimNodeSettings

    physics = {"physics_rate": 120.0, "solver_residual": 1e-3, "contact_threshold": 0.002,
               "friction": 1.0,
               "servo_gain": 0.9 / 0.125, "servo_rate": 120.0, "servo_tracking": 120.0,
               "max_effort": 0.1766, "max_velocity": 5.236, "joint_limit": math.radians(45),
               "gravity": 9.81, "start_heading": 90.0, "max_speed": 5.0, "max_height": 1.0}
    assert table(SimNodeSettings) == {
        "robot": ("lizard", "str"), **{k: (v, "number") for k, v in physics.items()},
        "solver_iterations": (30, "int"), "merge_collision_boxes": (False, "bool"),
        "control_rate": (8.0, "float"),
        "integrator": ("rk4", "str"), "steering_exponent": (7.0, "float"),
        "real_time_factor": (1.0, "float"), "lockstep": (False, "bool"),
        "live": (True, "bool"), "publish_rate": (40.0, "float"), "markers": (True, "bool"),
        "path_length": (2000, "int"), "max_duration": (3600.0, "float"),
        "max_brains": (1000, "int"), "max_targets": (100, "int"),
        "max_request_seconds": (36000.0, "float"), "status_period": (1.0, "float")}


def test_controller_node_parameters():
    from tol_controller.controller_node import ControllerNodeSettings

    assert table(ControllerNodeSettings) == {
        "robot": ("lizard", "str"), "brain": ("", "str"), "target": ([10.0, 0.0], "list"),
        "control_rate": (8.0, "float"), "integrator": ("rk4", "str"),
        "steering_exponent": (7.0, "float"), "input_timeout": (0.5, "float"),
        "target_timeout": (0.5, "float"), "trigger": ("timer", "str"),
        "stamps": ("auto", "str"), "pose_source": ("odom", "str")}


def test_servo_driver_node_parameters():
    from tol_hardware.servo_driver_node import ServoDriverSettings

    assert table(ServoDriverSettings) == {
        "robot": ("lizard", "str"), "calibration": ("", "str"), "backend": ("", "str"),
        "command_timeout": (0.5, "any"), "relax_timeout": (2.0, "any"), "rate": (50.0, "any"),
        "fake_bus": ("", "str"), "servo_model": ("first_order", "str"),
        "servo_gain": (0.9 / 0.125, "number"), "servo_rate": (120.0, "number"),
        "max_velocity": (5.236, "number"), "start_speed": (1.0, "number"),
        "start_interval": (0.25, "number"), "max_write_errors": (5, "int"),
        "guard": (True, "bool")}


def test_aruco_pose_node_parameters():
    from tol_tracking.aruco_pose_node import ArucoNodeSettings

    assert table(ArucoNodeSettings) == {
        "camera_info": ("", "str"), "device": ("", "any"), "frame_id": ("world", "str"),
        "rate": (30.0, "float"), "image_qos": ("reliable", "str"),
        "dictionary": ("DICT_4X4_50", "str"), "core_id": (1, "int"),
        "core_size": (0.065, "float"), "reference_id": (0, "int"),
        "reference_size": (0.15, "float"), "core_height": (0.045, "float"),
        "reference_hold": (0.0, "float")}


def test_evolution_node_parameters():
    from tol_evolution.ros.evolution_node import EvolutionNodeSettings

    assert table(EvolutionNodeSettings) == {
        "preset": ("quick", "str"), "mode": ("evolution_learning", "str"), "seed": (0, "int"),
        "out": ("", "str"), "resume": (False, "bool"), "workers": (2, "int"),
        "discover": (False, "bool"), "min_workers": (0, "int"),
        "discover_wait": (60.0, "number")}


def test_the_helper_needs_no_rclpy():
    import json
    import subprocess
    import sys

    code = ("import json, sys, tol_controller.parameters; "
            "print(json.dumps(sorted({m.split('.')[0] for m in sys.modules})))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120, check=True).stdout
    assert "rclpy" not in json.loads(out.strip().splitlines()[-1])


@pytest.mark.parametrize(("argv", "problem"), [
    (["node", "--ros-args", "-p", "calibration:="], "parameter calibration: no value after ':='"),
    (["node", "--ros-args", "--param", "rate:= "], "parameter rate: no value after ':='"),
    (["node", "--ros-args", "-p", "rate"], "-p 'rate': a parameter rule is name:=value"),
    (["node", "--ros-args", "-p", "calibration:=''"], ""),
    (["node", "--ros-args", "-p", "rate:=5", "--", "-p", "x:="], ""),   # not ROS arguments
    (["node", "-p", "x:="], ""),
    (["node", "--ros-args", "--params-file", "/dev/zero"],
     "--params-file '/dev/zero' is a character device, not a parameter file"),
    (["node", "--ros-args", "--params-file", "/tmp"], "--params-file '/tmp' is a folder"),
])
def test_a_parameter_rule_rclpy_cannot_parse_is_named(argv, problem):
    got = command_line_problem(argv)
    assert got.startswith(problem) if problem else got == ""
