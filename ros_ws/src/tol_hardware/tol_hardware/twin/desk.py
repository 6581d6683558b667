"""The twin's desk: the robot in PyBullet, its joints driven by hobby servos.

A hobby servo (an SG90) is a position servo: its electronics turn the horn toward the angle
its pulse stands for at up to its full speed, slowing only in the last few degrees. Modelled
as the simulator's first-order servo (tol_controller.servo_model) with a stiff gain,
HOBBY_SERVO_GAIN (50 1/s: at full speed until 0.1 rad from the target), the same speed cap
(max_velocity, 5.236 rad/s) and torque (max_effort), updated every physics step. The driver's
own servo model (first_order) gives it the slow trajectory the brain was learned on; this one
is what the desk's servo does with it. A servo without pulses (a relaxed channel, the chip
asleep) holds nothing: its joint turns freely against the gear train's friction
(RELAXED_FRICTION), and when pulses return it starts from where the joint is.

The desk frame is PyBullet's world: the robot spawns at its origin with its front along
``start_heading`` (the simulator's). The reference marker lies at ``reference`` (x, y, yaw
in the desk frame); the tracker's world frame is that marker's, so ``world_pose`` gives the
core in it, as a perfect tracker would.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pybullet as pb

from tol_controller.body import CORE, Body
from tol_controller.geometry import CORE_SIZE
from tol_controller.steering import yaw_from_quaternion
from tol_hardware.twin.camera import box_corners, grey_of
from tol_sim.world import PhysicsSettings, World

HOBBY_SERVO_GAIN = 50.0        # 1/s
RELAXED_FRICTION = 0.02        # N m: an unpowered micro servo's gear train, back-driven


class TwinWorld(World):
    """A World whose servo model is the hobby servo, stepped every physics step, and whose
    joints can be relaxed one by one (``set_servos``)."""

    def __init__(self, body: Body, settings: PhysicsSettings) -> None:
        self.powered: list[bool] = []
        super().__init__(body, settings)

    def reset(self) -> None:
        super().reset()
        self.powered = [False] * len(self.joint_indices)

    def set_servos(self, targets: list[float | None]) -> None:
        """Each joint's pulse angle (rad), None for no pulses."""
        if len(targets) != len(self.joint_indices):
            raise ValueError(f"{len(self.joint_indices)} servo targets expected, got "
                             f"{len(targets)}")
        powered = [t is not None for t in targets]
        if powered != self.powered:
            measured = self.joint_states()[0]
            positions = list(self._servo.positions)
            for k, on in enumerate(powered):
                if on and not self.powered[k]:
                    positions[k] = float(measured[k])      # the horn is where the joint is
            self._servo.reset(positions)
            self.powered = powered
        current = self._servo.positions
        self._servo.command([current[k] if t is None else t for k, t in enumerate(targets)])

    def _servo_update(self) -> None:
        if not self.joint_indices:
            return
        s = self.settings
        servo = self._servo
        if not all(self.powered):
            measured = self.joint_states()[0]
            servo.positions = [p if on else float(q)
                               for p, q, on in zip(servo.positions, measured, self.powered)]
        middle, velocity = servo.step_ramp()
        gains = [s.servo_tracking * s.dt if on else 0.0 for on in self.powered]
        forces = [s.max_effort if on else RELAXED_FRICTION for on in self.powered]
        velocity = [v if on else 0.0 for v, on in zip(velocity, self.powered)]
        pb.setJointMotorControlArray(self.robot, self.joint_indices, pb.POSITION_CONTROL,
                                     targetPositions=middle, targetVelocities=velocity,
                                     forces=forces, positionGains=gains,
                                     velocityGains=[1.0] * len(gains),
                                     physicsClientId=self._client)


def hobby_physics(physics: PhysicsSettings | None = None) -> PhysicsSettings:
    """The physics with the hobby servo: its gain, one model step per physics step."""
    p = physics or PhysicsSettings()
    return replace(p, servo_gain=HOBBY_SERVO_GAIN, servo_rate=p.physics_rate)


class Desk:
    """The robot on the desk, the reference marker at ``reference`` (x, y, yaw rad)."""

    def __init__(self, body: Body, reference: tuple[float, float, float] = (-0.8, 0.0, 0.0),
                 physics: PhysicsSettings | None = None) -> None:
        if not all(math.isfinite(v) for v in reference):
            raise ValueError(f"reference: x, y, yaw must be finite, got {reference!r}")
        self.world = TwinWorld(body, hobby_physics(physics))
        self.reference = tuple(float(v) for v in reference)
        self.names = body.joint_names
        self.core_top = CORE_SIZE[2] / 2

    @property
    def time(self) -> float:
        return self.world.time

    def reference_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """The reference marker's centre and axes in the desk frame."""
        x, y, yaw = self.reference
        c, s = math.cos(yaw), math.sin(yaw)
        return np.array([x, y, 0.0]), np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

    def to_world(self, x: float, y: float, heading: float) -> tuple[float, float, float]:
        """A desk-frame pose in the reference marker's frame."""
        rx, ry, yaw = self.reference
        c, s = math.cos(yaw), math.sin(yaw)
        dx, dy = x - rx, y - ry
        return (c * dx + s * dy, -s * dx + c * dy,
                math.remainder(heading - yaw, 2 * math.pi))

    def world_pose(self) -> tuple[float, float, float, float, tuple[float, ...]]:
        """(x, y, z, heading, quaternion xyzw) of the core in the reference marker's frame."""
        position, orientation = self.world.core_pose()
        x, y, heading = self.to_world(float(position[0]), float(position[1]),
                                      yaw_from_quaternion(*orientation))
        yaw = self.reference[2]
        q_ref = (0.0, 0.0, -math.sin(yaw / 2), math.cos(yaw / 2))
        return x, y, float(position[2]), heading, _multiply(q_ref, tuple(orientation))

    def scene(self) -> tuple[list[tuple[np.ndarray, float]], np.ndarray, np.ndarray, int]:
        """What the camera sees: (corners, grey) of every module box, the core's centre and
        rotation matrix (desk frame), and which box is the core's."""
        placed = self.world.boxes()
        boxes = [(box_corners(b.half, p, r), grey_of(b.colour)) for b, p, r in placed]
        core_box = next((k for k, (b, _, _) in enumerate(placed) if b.kind == CORE), 0)
        position, orientation = self.world.core_pose()
        rotation = np.array(pb.getMatrixFromQuaternion(orientation.tolist())).reshape(3, 3)
        return boxes, position, rotation, core_box

    def close(self) -> None:
        self.world.close()


def _multiply(a: tuple[float, ...], b: tuple[float, ...]) -> tuple[float, float, float, float]:
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz)
