"""PyBullet world: one modular robot on a plane, built from a tol_controller Body.

Geometry and masses are tol_controller.geometry's (the authors' RoboGen modules, see
docs/decisions.md). Every rigid group of modules (the core or a hinge's moving side, its bricks
and hinge frames fixed to it) becomes one PyBullet link with a compound box shape, so a robot
has as many links as hinges: the cheapest exact articulation. Each World owns its own PyBullet
client (DIRECT by default), so many worlds run side by side in one process, and ``reset``
rebuilds the simulation from scratch so the same inputs always give the identical path.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pybullet as pb

from tol_controller.body import Body
from tol_controller.checks import require_bool, require_int, require_number
from tol_controller.geometry import Box, Link, layout, local_frame, quaternion
from tol_controller.limits import JOINT_LIMIT, SERVO_MAX_EFFORT, SERVO_MAX_VELOCITY
from tol_controller.servo_model import SERVO_GAIN, SERVO_RATE, FirstOrderServo
from tol_controller.steering import yaw_from_quaternion

# The robot's spawn heading (deg, counter-clockwise from world +x): the authors' robot faced
# world +y, so the targets at world 0, 120, 240 deg begin at -90, +30, +150 deg from its front.
START_HEADING_DEG = 90.0


@dataclass(frozen=True)
class PhysicsSettings:
    """Named physics parameters; see docs/physics.md for why these defaults."""

    # 120 Hz with up to 30 solver iterations, stopped at a 1 mm/s residual (issue 24,
    # docs/physics.md "Candidate 3"): 1.4x cheaper than the 240 Hz / 10 iterations before it on
    # evolved bodies (1.5x on the examples), within the 960 Hz / 30 iterations reference's
    # spread as often, and ranking brains as it does. Runs recorded before keep theirs (every
    # field is in their config; one without solver_residual ran with PyBullet's 1e-7).
    physics_rate: float = 120.0          # Hz, physics steps per simulated second
    solver_iterations: int = 30          # constraint solver iterations per step, at most
    # The solver stops before solver_iterations once every constraint's velocity error is
    # below this (m/s; PyBullet's solverResidualThreshold, whose own default is 1e-7).
    solver_residual: float = 1e-3
    # Distance (m) at which Bullet keeps contact points; its 0.02 default makes every module
    # hovering within 2 cm of the ground a contact to solve, about 20 % of the step time.
    contact_threshold: float = 0.002
    friction: float = 1.0                # lateral friction of modules and ground
    # Servo (docs/physics.md, the authors' motor): the joint follows its command as a first-order
    # servo, velocity = servo_gain x (command - position), capped at max_velocity, torque <=
    # max_effort, time constant 1 / servo_gain (0.139 s) whatever the physics rate. 0.9 / 0.125
    # s is the authors' clamp(0.9 error, +-1) / 0.125 s (its 8 rad/s clamp lies above
    # max_velocity). The model is tol_controller.servo_model's, which the physical driver runs
    # too. See ``World._servo_update`` and docs/physics.md.
    servo_gain: float = SERVO_GAIN
    servo_rate: float = SERVO_RATE       # Hz: updates of the servo model (whole physics steps)
    # Stiffness (1/s) with which the physics motor tracks the servo model's position; PyBullet
    # applies it per step, so World passes servo_tracking / physics_rate.
    servo_tracking: float = 120.0
    max_effort: float = SERVO_MAX_EFFORT
    max_velocity: float = SERVO_MAX_VELOCITY
    joint_limit: float = JOINT_LIMIT
    gravity: float = 9.81
    start_heading: float = START_HEADING_DEG   # deg, yaw of the core's front at spawn
    # Blow-up detection: the trial stops and reports when any of these is crossed.
    max_speed: float = 5.0               # m/s of the core (servos move a robot << 1 m/s)
    max_height: float = 1.0              # m above the ground (the robot left it)
    # Collision geometry: False (default) gives every module box its own collision box; True
    # merges the boxes of one link whose union is exactly a box (merged_boxes) into one, for
    # fewer contact manifolds. Masses, inertia and visual shapes are the same either way.
    merge_collision_boxes: bool = False

    def __post_init__(self) -> None:
        """Validate every field; the ValueError starts with the field's name."""
        for name in ("physics_rate", "contact_threshold", "max_effort", "max_velocity",
                     "joint_limit", "max_speed", "max_height", "servo_gain", "servo_rate",
                     "servo_tracking"):
            require_number(name, getattr(self, name), 0, strict=True)
        require_number("start_heading", self.start_heading)
        for name in ("friction", "gravity", "solver_residual"):
            require_number(name, getattr(self, name), 0)
        if self.servo_tracking > self.physics_rate:
            raise ValueError(f"servo_tracking: must be <= physics_rate "
                             f"({self.physics_rate:g} Hz), or PyBullet's per-step gain would "
                             f"exceed 1, got {self.servo_tracking:g} 1/s")
        require_int("solver_iterations", self.solver_iterations, 1)
        require_bool("merge_collision_boxes", self.merge_collision_boxes)
        # The servo model updates every whole number of physics steps (World._servo_update).
        self.steps_per(1.0 / self.servo_rate, "the servo period")

    @property
    def dt(self) -> float:
        return 1.0 / self.physics_rate

    def steps_per(self, period: float, what: str) -> int:
        """Physics steps in ``period`` seconds; refuse a period that is not a whole number."""
        n = period * self.physics_rate
        if n < 1 or abs(n - round(n)) > 1e-6:
            raise ValueError(f"{what} of {period:g} s is not a whole number of physics steps at "
                             f"{self.physics_rate:g} Hz")
        return int(round(n))


# A box in a link's frame: (half extents, centre, rotation matrix).
FramedBox = tuple[np.ndarray, np.ndarray, np.ndarray]
MERGE_TOLERANCE = 1e-9    # m: faces this close count as touching, extents as equal


def _aligned(frame: np.ndarray, rot: np.ndarray) -> np.ndarray | None:
    """|frame^T rot| if it is a permutation matrix (the box's axes are the frame's), else
    None."""
    m = np.abs(frame.T @ rot)
    return m if np.allclose(m, np.round(m), atol=1e-12) else None


def _merge_pair(a: tuple[np.ndarray, np.ndarray], b: tuple[np.ndarray, np.ndarray]
                ) -> tuple[np.ndarray, np.ndarray] | None:
    """The box that is exactly the union of two axis-aligned boxes (centre, half), or None:
    equal in two axes, touching or overlapping along the third."""
    (ca, ha), (cb, hb) = a, b
    same = (np.abs(ca - cb) <= MERGE_TOLERANCE) & (np.abs(ha - hb) <= MERGE_TOLERANCE)
    if same.sum() < 2:
        return None
    k = int(np.argmin(same)) if same.sum() == 2 else 0
    if abs(ca[k] - cb[k]) > ha[k] + hb[k] + MERGE_TOLERANCE:
        return None     # apart along k
    lo, hi = min(ca[k] - ha[k], cb[k] - hb[k]), max(ca[k] + ha[k], cb[k] + hb[k])
    c, h = ca.copy(), ha.copy()
    c[k], h[k] = (lo + hi) / 2, (hi - lo) / 2
    return c, h


def merged_boxes(boxes: list[FramedBox]) -> list[FramedBox]:
    """The same volume as ``boxes`` in as few boxes as pairwise merging finds: two boxes whose
    axes are parallel, equal in extent and position across two axes and touching along the
    third become one; a box that merges with none is returned as given. The union covered is
    exactly the input's (tests/unit/test_collision_merge.py)."""
    out: list[FramedBox] = []
    groups: list[tuple[np.ndarray, list[tuple[np.ndarray, np.ndarray]], list[int]]] = []
    for i, (half, pos, rot) in enumerate(boxes):
        for frame, members, origin in groups:
            m = _aligned(frame, rot)
            if m is not None:
                members.append((frame.T @ pos, m @ half))
                origin.append(i)
                break
        else:
            groups.append((rot, [(rot.T @ pos, np.asarray(half, dtype=float))], [i]))
    for frame, members, origin in groups:
        merged = True
        while merged:
            merged = False
            for i in range(len(members)):
                for j in range(i + 1, len(members)):
                    union = _merge_pair(members[i], members[j])
                    if union is not None:
                        members[i], origin[i] = union, -1
                        del members[j], origin[j]
                        merged = True
                        break
                if merged:
                    break
        for (c, h), i in zip(members, origin):
            out.append(boxes[i] if i >= 0 else (h, frame @ c, frame))
    return out


def bullet_indices(links: list[Link]) -> list[int]:
    """PyBullet's index of each link of tol_controller.geometry's (-1 for the base).

    createMultiBody does not keep the order of the links it is given: it numbers them
    depth-first from the base, each link's children in the order given (Bullet's URDF2Bullet),
    so a body whose hinges branch (the lizard: a hinge on a hinge on each side) has its
    PyBullet links in another order than geometry's breadth-first one (the body's joint
    order)."""
    children: list[list[int]] = [[] for _ in links]
    for i, link in enumerate(links[1:], start=1):
        children[link.parent].append(i)
    index = [-1] * len(links)
    stack = children[0][::-1]
    n = 0
    while stack:        # pre-order, without recursion (a chain is up to 127 deep)
        i = stack.pop()
        index[i] = n
        n += 1
        stack.extend(children[i][::-1])
    return index


class World:
    """A plane and one robot in an own PyBullet client. Not thread-safe; one per worker."""

    def __init__(self, body: Body, settings: PhysicsSettings | None = None,
                 gui: bool = False, visuals: bool = False) -> None:
        self.settings = settings or PhysicsSettings()
        self._visuals = visuals or gui
        self._client = pb.connect(pb.GUI if gui else pb.DIRECT)
        if self._client < 0:
            raise RuntimeError("cannot start a PyBullet client")
        self.robot = -1
        self.load(body)

    def load(self, body: Body) -> None:
        """Put another robot in this world (keeps the PyBullet client: cheaper than a new
        World)."""
        self.body = body
        self._links, self._joint_links = layout(body)
        self._bullet = bullet_indices(self._links)
        self.reset()

    # -- construction -------------------------------------------------------------------
    def reset(self) -> None:
        """Rebuild the world: robot at the origin, its front along ``start_heading``, resting on
        the plane, joints at 0. A rebuilt world replays exactly (no solver state carried over)."""
        c, s = self._client, self.settings
        pb.resetSimulation(physicsClientId=c)
        pb.setGravity(0, 0, -s.gravity, physicsClientId=c)
        pb.setPhysicsEngineParameter(fixedTimeStep=s.dt, numSolverIterations=s.solver_iterations,
                                     solverResidualThreshold=s.solver_residual, numSubSteps=0,
                                     deterministicOverlappingPairs=1,
                                     contactBreakingThreshold=s.contact_threshold,
                                     physicsClientId=c)
        plane = pb.createCollisionShape(pb.GEOM_PLANE, physicsClientId=c)
        self.ground = pb.createMultiBody(0, plane, physicsClientId=c)
        pb.changeDynamics(self.ground, -1, lateralFriction=s.friction, physicsClientId=c)
        self.robot = self._create_robot()
        self._check_bullet_order()
        # PyBullet link (= joint) index of each joint, in the body's joint order.
        self.joint_indices = [self._bullet[li] for li in self._joint_links]
        for j in self.joint_indices:
            # Disable the default velocity motor; we drive every joint by position control.
            pb.setJointMotorControl2(self.robot, j, pb.VELOCITY_CONTROL, force=0,
                                     physicsClientId=c)
        for li in range(-1, len(self._links) - 1):
            pb.changeDynamics(self.robot, li, lateralFriction=s.friction, physicsClientId=c)
        self._steps_per_servo = s.steps_per(1.0 / s.servo_rate, "the servo period")
        n = len(self.joint_indices)
        # Per-call constants of _servo_update (the trial loop's hot path).
        self._servo_args = {"forces": [s.max_effort] * n,
                            "positionGains": [s.servo_tracking * s.dt] * n,
                            "velocityGains": [1.0] * n, "physicsClientId": c}
        # The servo model (tol_controller.servo_model, shared with the physical driver): its
        # state and command are Python floats, see there why.
        self._servo = FirstOrderServo(n, s.servo_gain, s.servo_rate, s.max_velocity,
                                      s.joint_limit)
        self.set_joint_targets(np.zeros(n))
        self.steps = 0

    def _shape(self, index: int) -> tuple[int, int, np.ndarray, float]:
        c = self._client
        link = self._links[index]
        mass = sum(b.mass for b in link.boxes)
        com_body = sum(b.mass * b.pos for b in link.boxes) / mass
        com, _ = local_frame(link, com_body, np.eye(3))
        halves, positions, orns, colours, local = [], [], [], [], []
        for b in link.boxes:
            p, r = local_frame(link, b.pos, b.rot)
            local.append((b.half, p, r))
            halves.append([float(v) for v in b.half])
            positions.append([float(v) for v in p])
            orns.append(quaternion(r))
            colours.append(b.colour)
            self._box_frames.append((b, index, p, r))
        col_halves, col_positions, col_orns = halves, positions, orns
        if self.settings.merge_collision_boxes:
            merged = merged_boxes(local)
            col_halves = [[float(v) for v in h] for h, _, _ in merged]
            col_positions = [[float(v) for v in p] for _, p, _ in merged]
            col_orns = [quaternion(r) for _, _, r in merged]
        col = pb.createCollisionShapeArray([pb.GEOM_BOX] * len(col_halves),
                                           halfExtents=col_halves,
                                           collisionFramePositions=col_positions,
                                           collisionFrameOrientations=col_orns,
                                           physicsClientId=c)
        vis = -1
        if self._visuals:
            vis = pb.createVisualShapeArray([pb.GEOM_BOX] * len(halves), halfExtents=halves,
                                            visualFramePositions=positions,
                                            visualFrameOrientations=orns, rgbaColors=colours,
                                            physicsClientId=c)
        return col, vis, com, mass

    def _create_robot(self) -> int:
        c = self._client
        # (box, link index, position and rotation in its link's frame) of every box.
        self._box_frames: list[tuple[Box, int, np.ndarray, np.ndarray]] = []
        shapes = [self._shape(i) for i in range(len(self._links))]
        lowest = min(b.pos[2] - float(np.abs(b.rot[2]) @ b.half)
                     for link in self._links for b in link.boxes)
        base_col, base_vis, base_com, base_mass = shapes[0]
        self._base_com = base_com
        masses, cols, viss, positions, orns, inertial, parents = [], [], [], [], [], [], []
        for i, link in enumerate(self._links[1:], start=1):
            col, vis, com, mass = shapes[i]
            parent = self._links[link.parent]
            pos, rot = local_frame(parent, link.frame_pos, link.frame_rot)
            masses.append(mass)
            cols.append(col)
            viss.append(vis)
            positions.append([float(v) for v in pos])
            orns.append(quaternion(rot))
            inertial.append([float(v) for v in com])
            parents.append(link.parent)
        n = len(masses)
        # The core's centre at the origin, its front along start_heading.
        yaw = math.radians(self.settings.start_heading)
        return pb.createMultiBody(
            baseMass=base_mass, baseCollisionShapeIndex=base_col, baseVisualShapeIndex=base_vis,
            # basePosition is the base link frame (the core's centre); the child link poses are
            # relative to their parent's link frame (checked against getLinkState).
            basePosition=[0.0, 0.0, float(-lowest)],
            baseOrientation=[0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)],
            baseInertialFramePosition=[float(v) for v in base_com],
            linkMasses=masses, linkCollisionShapeIndices=cols, linkVisualShapeIndices=viss,
            linkPositions=positions, linkOrientations=orns,
            linkInertialFramePositions=inertial,
            linkInertialFrameOrientations=[[0, 0, 0, 1]] * n,
            linkParentIndices=parents, linkJointTypes=[pb.JOINT_REVOLUTE] * n,
            # A hinge turns about its module's y axis.
            linkJointAxis=[[0.0, 1.0, 0.0]] * n, physicsClientId=c)

    def _check_bullet_order(self) -> None:
        """Refuse a PyBullet that numbers the links otherwise than bullet_indices expects (each
        link's parent as built), rather than drive the wrong joints."""
        for i, link in enumerate(self._links[1:], start=1):
            parent = pb.getJointInfo(self.robot, self._bullet[i], physicsClientId=self._client)[16]
            if parent != self._bullet[link.parent]:
                raise RuntimeError(f"PyBullet numbered the robot's links in an unexpected order "
                                   f"(link {i}: parent {parent}, expected "
                                   f"{self._bullet[link.parent]})")

    # -- stepping and state -------------------------------------------------------------
    def set_joint_targets(self, positions: np.ndarray) -> None:
        """Commands (rad) for the servos, clamped to the joint limits; the servos move toward
        them from the next servo update on."""
        self._servo.command(positions)

    def _servo_update(self) -> None:
        """One servo period T of the authors' first-order motor (tol_controller.servo_model).

        The servo model's position r moves toward the command u as dr/dt = k (u - r), k =
        servo_gain, solved exactly over T and capped at max_velocity; PyBullet's position motor
        (torque <= max_effort) then tracks r with a stiff gain and r's velocity as feedforward.
        Driving PyBullet's motor at the servo's own soft gain instead lets the constraint
        solver sag under load (0.13 rad at 240 Hz with 10 iterations, and more the coarser the
        step), which would make the servo depend on the physics rate."""
        if not self.joint_indices:
            return
        # r over the period is a ramp: track its midpoint, with its slope as feedforward.
        middle, velocity = self._servo.step_ramp()
        # PyBullet applies positionGain per step: the velocity it asks for is gain x error / dt
        # + the target velocity (velocityGain 1), hence servo_tracking x dt.
        pb.setJointMotorControlArray(self.robot, self.joint_indices, pb.POSITION_CONTROL,
                                     targetPositions=middle, targetVelocities=velocity,
                                     **self._servo_args)

    def step(self, n: int = 1) -> None:
        c = self._client
        per_servo = self._steps_per_servo
        for _ in range(n):
            if self.steps % per_servo == 0:
                self._servo_update()
            pb.stepSimulation(physicsClientId=c)
            self.steps += 1

    @property
    def time(self) -> float:
        return self.steps * self.settings.dt

    def core_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Position of the core's centre and its xyzw orientation in the world frame."""
        pos, orn = pb.getBasePositionAndOrientation(self.robot, physicsClientId=self._client)
        rot = np.array(pb.getMatrixFromQuaternion(orn)).reshape(3, 3)
        return np.asarray(pos) - rot @ self._base_com, np.asarray(orn)

    def pose2d(self) -> tuple[float, float, float]:
        """(x, y, heading) of the core: heading is the yaw of its forward (front-face) axis."""
        pos, orn = pb.getBasePositionAndOrientation(self.robot, physicsClientId=self._client)
        x, y, z, w = orn
        b = self._base_com
        # The base pose PyBullet reports is its centre of mass; shift back to the core centre.
        cx = pos[0] - ((1 - 2 * (y * y + z * z)) * b[0] + 2 * (x * y - z * w) * b[1]
                       + 2 * (x * z + y * w) * b[2])
        cy = pos[1] - (2 * (x * y + z * w) * b[0] + (1 - 2 * (x * x + z * z)) * b[1]
                       + 2 * (y * z - x * w) * b[2])
        return cx, cy, yaw_from_quaternion(x, y, z, w)

    def link_frames(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """World position and rotation matrix of every link frame (tol_controller.geometry's
        links: the core's group first, then one per hinge, in joint order)."""
        c = self._client
        pos, orn = pb.getBasePositionAndOrientation(self.robot, physicsClientId=c)
        rot = np.array(pb.getMatrixFromQuaternion(orn)).reshape(3, 3)
        # The base's inertial frame is its centre of mass, with the link frame's orientation.
        frames = [(np.asarray(pos) - rot @ self._base_com, rot)]
        if len(self._links) > 1:
            states = pb.getLinkStates(self.robot, self._bullet[1:],
                                      computeForwardKinematics=1, physicsClientId=c)
            for st in states:
                # The link frame from its inertial frame ([0:2]) and the offset ([2:4]), not
                # st[4:6]: PyBullet returns those in single precision (0.0665 m comes back as
                # 0.06650000065565109), the inertial frames in full double precision.
                rot = (np.array(pb.getMatrixFromQuaternion(st[1])).reshape(3, 3)
                       @ np.array(pb.getMatrixFromQuaternion(st[3])).reshape(3, 3).T)
                frames.append((np.asarray(st[0]) - rot @ np.asarray(st[2]), rot))
        return frames

    def boxes(self) -> list[tuple[Box, np.ndarray, np.ndarray]]:
        """Every module box at its current pose: (box, world position of its centre, world
        rotation matrix), in the order of tol_controller.geometry's links and boxes."""
        frames = self.link_frames()
        out = []
        for box, link, p, r in self._box_frames:
            fp, fr = frames[link]
            out.append((box, fp + fr @ p, fr @ r))
        return out

    def joint_states(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Positions (rad), velocities (rad/s) and applied efforts (N m) in joint order."""
        states = pb.getJointStates(self.robot, self.joint_indices, physicsClientId=self._client)
        if not states:
            empty = np.zeros(0)
            return empty, empty, empty
        q, v, _, e = zip(*states)
        return np.array(q), np.array(v), np.array(e)

    def core_twist(self) -> tuple[np.ndarray, np.ndarray]:
        """Linear and angular velocity of the core expressed in its own frame (base_link), as
        nav_msgs/Odometry wants them."""
        c = self._client
        _, orn = pb.getBasePositionAndOrientation(self.robot, physicsClientId=c)
        rot = np.array(pb.getMatrixFromQuaternion(orn)).reshape(3, 3)
        lin, ang = pb.getBaseVelocity(self.robot, physicsClientId=c)
        return rot.T @ np.asarray(lin), rot.T @ np.asarray(ang)

    def health(self) -> str:
        """'' while the simulation is sane, else what went wrong (NaN, speed, height)."""
        s = self.settings
        pos, orn = pb.getBasePositionAndOrientation(self.robot, physicsClientId=self._client)
        lin, _ = pb.getBaseVelocity(self.robot, physicsClientId=self._client)
        values = (*pos, *orn, *lin)
        if not all(math.isfinite(v) for v in values):
            return "physics blew up: the robot's state is not finite"
        speed = math.sqrt(lin[0] ** 2 + lin[1] ** 2 + lin[2] ** 2)
        if speed > s.max_speed:
            return f"physics blew up: core speed {speed:.3g} m/s > max_speed {s.max_speed:g}"
        if pos[2] > s.max_height:
            return f"physics blew up: the robot left the ground (z = {pos[2]:.3g} m)"
        if pos[2] < -0.5:
            return f"physics blew up: the robot fell through the ground (z = {pos[2]:.3g} m)"
        return ""

    def render(self, width: int = 640, height: int = 480, distance: float = 0.6,
               yaw: float = 45.0, pitch: float = -35.0) -> np.ndarray:
        """An RGB image of the robot (offscreen, TinyRenderer); build with visuals=True."""
        target, _ = self.core_pose()
        view = pb.computeViewMatrixFromYawPitchRoll(target.tolist(), distance, yaw, pitch, 0, 2,
                                                    physicsClientId=self._client)
        proj = pb.computeProjectionMatrixFOV(50, width / height, 0.01, 10,
                                             physicsClientId=self._client)
        return self.camera_image(width, height, view, proj)[0]

    def camera_image(self, width: int, height: int, view: list[float],
                     proj: list[float]) -> tuple[np.ndarray, np.ndarray]:
        """An offscreen image (TinyRenderer) through the given view and projection matrices
        (PyBullet's column-major 4 x 4 lists): the (height, width, 3) uint8 RGB image and a
        (height, width) bool mask of the robot's pixels. Build with visuals=True."""
        _, _, rgba, _, seg = pb.getCameraImage(width, height, view, proj,
                                               renderer=pb.ER_TINY_RENDERER,
                                               physicsClientId=self._client)
        rgb = np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[:, :, :3]
        return rgb, np.asarray(seg).reshape(height, width) == self.robot

    def close(self) -> None:
        if self._client >= 0:
            pb.disconnect(physicsClientId=self._client)
            self._client = -1

    def __enter__(self) -> World:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:  # noqa: BLE001 - interpreter shutdown
            pass
