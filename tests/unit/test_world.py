"""Unit tests for the PyBullet world (tol_sim.world): placement, determinism, servos, health.

Physics runs at the default rate (120 Hz since issue 24), so 1 s is SECOND steps.
"""

import math

import numpy as np
import pybullet as pb
import pytest

from tol_controller.body import load_body, parse_body, robots_dir
from tol_controller.geometry import CORE_SIZE, layout
from tol_controller.limits import JOINT_LIMIT
from tol_sim.world import PhysicsSettings, World

ROBOTS = ("spider", "snake", "gecko")
BODIES = {name: load_body(robots_dir() / f"{name}.json") for name in ROBOTS}
SPIDER = BODIES["spider"]
SECOND = int(PhysicsSettings().physics_rate)  # physics steps per simulated second, default rate
# The core is 0.045 m tall and, for all three examples, the lowest module: bricks are
# 0.0355 m tall, hinge parts at most 0.03575 m (centred on the core's mid-plane), so the core's
# centre rests at z = 0.045 / 2.
REST_HEIGHT = 0.045 / 2


@pytest.fixture
def worlds():
    """Factory for Worlds that are all closed after the test (each owns a PyBullet client)."""
    made = []

    def make(body=SPIDER, settings=None, **kwargs):
        w = World(body, settings, **kwargs)
        made.append(w)
        return w

    yield make
    for w in made:
        w.close()


def replay(world, targets, steps_per_tick: int = 30):
    """Reset, then apply each row of joint targets for one control period; poses after each."""
    world.reset()
    poses = []
    for q in targets:
        world.set_joint_targets(q)
        world.step(steps_per_tick)
        poses.append(world.pose2d())
    return poses


def random_targets(body, seed: int, ticks: int = 40) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.uniform(-JOINT_LIMIT, JOINT_LIMIT, (ticks, len(body.joints)))


# -- placement ----------------------------------------------------------------------------


def test_core_height_is_half_the_core():
    assert CORE_SIZE[2] / 2 == REST_HEIGHT


@pytest.mark.parametrize("robot", ROBOTS)
def test_robot_starts_at_the_origin_resting_on_the_plane(worlds, robot):
    body = BODIES[robot]
    # The lowest point of the layout is the core's bottom face, 0.0225 m below its centre.
    links, _ = layout(body)
    lowest = min(b.pos[2] - float(np.abs(b.rot[2]) @ b.half) for link in links
                 for b in link.boxes)
    assert lowest == pytest.approx(-REST_HEIGHT, abs=1e-12)
    world = worlds(body)
    pos, orn = world.core_pose()
    np.testing.assert_allclose(pos, [0.0, 0.0, REST_HEIGHT], rtol=0, atol=1e-12)
    # The default spawn heading is the authors': the front faces world +y.
    half = math.radians(90.0) / 2
    np.testing.assert_allclose(orn, [0.0, 0.0, math.sin(half), math.cos(half)], rtol=0,
                               atol=1e-12)
    x, y, heading = world.pose2d()
    assert (x, y, heading) == pytest.approx((0.0, 0.0, math.pi / 2), abs=1e-12)
    assert world.time == 0.0 and world.steps == 0
    assert world.health() == ""


@pytest.mark.parametrize("robot", ROBOTS)
def test_a_neutral_robot_stays_put_for_one_second(worlds, robot):
    world = worlds(BODIES[robot])
    start, _ = world.core_pose()
    world.step(SECOND)
    assert world.time == pytest.approx(1.0)
    pos, _ = world.core_pose()
    assert np.linalg.norm(pos - start) < 0.003  # a few millimetres of settling at most
    assert abs(world.pose2d()[2] - math.pi / 2) < 0.01
    q, _, _ = world.joint_states()
    assert np.all(np.abs(q) < 0.01)             # the servos hold 0 rad
    assert world.health() == ""


# -- determinism --------------------------------------------------------------------------


@pytest.mark.parametrize("robot", ROBOTS)
def test_two_worlds_replay_bit_identical_paths(worlds, robot):
    body = BODIES[robot]
    targets = random_targets(body, seed=7)
    a, b = worlds(body), worlds(body)
    a.reset()
    b.reset()
    pa, pb_ = [], []
    # Interleaved stepping: two clients in one process do not disturb each other.
    for q in targets:
        for world, poses in ((a, pa), (b, pb_)):
            world.set_joint_targets(q)
            world.step(30)
            poses.append(world.pose2d())
    assert pa == pb_
    assert pa[-1] != pa[0]  # the robot did move: the comparison is not vacuous


@pytest.mark.parametrize("robot", ROBOTS)
def test_reset_replays_a_bit_identical_path(worlds, robot):
    body = BODIES[robot]
    world = worlds(body)
    first = replay(world, random_targets(body, seed=8))
    replay(world, random_targets(body, seed=9))  # something else in between
    second = replay(world, random_targets(body, seed=8))
    third = replay(world, random_targets(body, seed=8))
    assert first == second == third
    assert first == replay(worlds(body), random_targets(body, seed=8))


@pytest.mark.parametrize("robot", ROBOTS)
def test_pose2d_is_the_core_centre_and_its_heading(worlds, robot):
    body = BODIES[robot]
    world = worlds(body)
    replay(world, random_targets(body, seed=3))
    pos, orn = world.core_pose()
    x, y, heading = world.pose2d()
    assert (x, y) == pytest.approx((pos[0], pos[1]), abs=1e-12)
    # Heading = yaw of the core's forward axis: the first column of its rotation matrix.
    forward = np.array(pb.getMatrixFromQuaternion(orn.tolist())).reshape(3, 3)[:, 0]
    assert heading == pytest.approx(math.atan2(forward[1], forward[0]), abs=1e-9)


# -- servos -------------------------------------------------------------------------------


def test_a_hinge_follows_its_position_target(worlds):
    world = worlds()
    world.set_joint_targets(np.full(4, 0.5))
    world.step(2 * SECOND)
    q, _, _ = world.joint_states()
    # The front and back hinges lift the robot: a few mrad of sag under that load.
    np.testing.assert_allclose(q, 0.5, atol=0.02)


ONE_HINGE = parse_body({"type": "core", "children": {"left": {
    "type": "hinge", "rotation": 90, "children": {"front": {"type": "brick"}}}}})
STEP_TIMES = np.array([0.05, 0.1, 0.2, 0.4, 1.0])


def step_response(worlds, body, rate: float, gravity: float = 9.81) -> np.ndarray:
    world = worlds(body, PhysicsSettings(physics_rate=rate, gravity=gravity))
    world.set_joint_targets(np.full(len(body.joints), 0.5))
    q = []
    for t in STEP_TIMES:
        world.step(int(round(t * rate)) - world.steps)
        q.append(world.joint_states()[0][0])
    return np.array(q)


@pytest.mark.parametrize("rate", [120.0, 240.0, 480.0, 960.0])
def test_an_unloaded_servo_is_the_authors_first_order_motor_at_every_rate(worlds, rate):
    # dq/dt = 7.2 (u - q): q(t) = u (1 - exp(-7.2 t)), within 0.012 rad (half a servo period
    # of 1/120 s) at every physics rate.
    q = step_response(worlds, ONE_HINGE, rate, gravity=0.0)
    expected = 0.5 * (1 - np.exp(-PhysicsSettings().servo_gain * STEP_TIMES))
    np.testing.assert_allclose(q, expected, rtol=0, atol=0.012)


def test_a_loaded_servo_responds_the_same_at_every_rate(worlds):
    # The spider's front hinge lifts the robot. Its response at 120, 240 and 480 Hz stays
    # within 0.04 rad of the 960 Hz one over a 1 s step (within 0.015 rad from 0.1 s on: at
    # 120 Hz, 20 solver iterations, it lags 12 mrad at 0.2 s; docs/physics.md).
    fine = step_response(worlds, SPIDER, 960.0)
    for rate in (120.0, 240.0, 480.0):
        q = step_response(worlds, SPIDER, rate)
        np.testing.assert_allclose(q, fine, rtol=0, atol=0.04)
        np.testing.assert_allclose(q[1:], fine[1:], rtol=0, atol=0.015)


def test_the_servo_speed_is_capped(worlds):
    # From -45 to +45 degrees the first-order law asks for 11 rad/s; the servo does 5.236.
    world = worlds(ONE_HINGE, PhysicsSettings(gravity=0.0))
    world.set_joint_targets([-JOINT_LIMIT])
    world.step(SECOND)
    world.set_joint_targets([JOINT_LIMIT])
    world.step(int(0.05 * SECOND))  # 0.05 s
    q, v, _ = world.joint_states()
    assert q[0] + JOINT_LIMIT == pytest.approx(0.05 * PhysicsSettings().max_velocity, rel=0.1)
    assert v[0] <= PhysicsSettings().max_velocity + 1e-6


@pytest.mark.parametrize("heading", [0.0, 90.0, -135.0])
def test_start_heading_turns_the_spawn_pose(worlds, heading):
    world = worlds(SPIDER, PhysicsSettings(start_heading=heading))
    x, y, theta = world.pose2d()
    assert (x, y) == pytest.approx((0.0, 0.0), abs=1e-12)
    assert theta == pytest.approx(math.radians(heading), abs=1e-12)


@pytest.mark.parametrize("target", [3.0, -3.0])
def test_a_target_beyond_the_joint_limit_is_clamped_to_it(worlds, target):
    # 45 degrees = 0.785 rad, whatever the request.
    world = worlds()
    world.set_joint_targets(np.full(4, target))
    world.step(2 * SECOND)
    q, _, _ = world.joint_states()
    np.testing.assert_allclose(q, math.copysign(JOINT_LIMIT, target), atol=0.02)
    assert np.all(np.abs(q) <= JOINT_LIMIT + 0.005)


def test_a_configured_joint_limit_clamps_the_targets(worlds):
    world = worlds(settings=PhysicsSettings(joint_limit=0.3))
    world.set_joint_targets(np.full(4, 3.0))
    world.step(2 * SECOND)
    q, _, _ = world.joint_states()
    np.testing.assert_allclose(q, 0.3, atol=0.02)


def test_a_nan_target_holds_the_joint_at_zero(worlds):
    world = worlds()
    world.set_joint_targets([float("nan"), 0.5, float("nan"), 0.5])
    world.step(2 * SECOND)
    q, _, _ = world.joint_states()
    np.testing.assert_allclose(q, [0.0, 0.5, 0.0, 0.5], atol=0.02)
    assert world.health() == ""


# -- blow-up detection ---------------------------------------------------------------------


def test_a_tiny_max_speed_is_reported_by_health_not_raised(worlds):
    world = worlds(settings=PhysicsSettings(max_speed=1e-6))
    assert world.health() == ""  # at rest before the first step
    world.step(1)                # settling on the plane is faster than 1 um/s
    problem = world.health()
    assert problem.startswith("physics blew up")
    assert "max_speed" in problem


def test_a_huge_gravity_is_reported_by_health_not_raised(worlds):
    # 1e6 m/s^2 drives the robot into the ground at tens of m/s in the first step.
    world = worlds(settings=PhysicsSettings(gravity=1e6))
    world.step(1)
    assert world.health().startswith("physics blew up")


# -- settings -----------------------------------------------------------------------------


def test_default_physics_settings():
    s = PhysicsSettings()
    assert s.physics_rate == 120.0 and s.dt == 1 / 120 and s.solver_iterations == 30
    assert s.solver_residual == 1e-3
    assert s.joint_limit == JOINT_LIMIT


NAN = float("nan")


@pytest.mark.parametrize(("field", "value"), [
    ("physics_rate", 0), ("physics_rate", -240.0), ("physics_rate", NAN),
    ("physics_rate", float("inf")), ("max_effort", 0.0), ("max_velocity", -1.0),
    ("joint_limit", 0.0), ("max_speed", NAN), ("max_height", -1.0),
    ("servo_gain", 0.0), ("servo_rate", NAN), ("servo_tracking", -1.0),
    ("start_heading", NAN), ("start_heading", "north"),
    ("friction", -0.1), ("friction", NAN), ("gravity", -9.81), ("gravity", float("inf")),
    ("solver_iterations", 0), ("solver_iterations", 2.5),
    ("solver_residual", -1e-3), ("solver_residual", NAN),
])
def test_physics_settings_reject_bad_values_naming_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        PhysicsSettings(**{field: value})


@pytest.mark.parametrize(("period", "steps"), [(0.125, 15), (0.2, 24), (1 / 120, 1), (1.0, 120)])
def test_steps_per_counts_whole_physics_steps(period, steps):
    # 120 Hz: 0.125 s * 120 = 15, 0.2 s * 120 = 24.
    assert PhysicsSettings().steps_per(period, "the control period") == steps


@pytest.mark.parametrize("period", [0.13, 0.001, 0.0, 1 / 7])
def test_steps_per_refuses_a_period_that_is_not_a_whole_number_of_steps(period):
    # 0.13 * 240 = 31.2; 0.001 * 240 = 0.24 (less than one step); 240 / 7 = 34.29.
    with pytest.raises(ValueError, match=r"the control period .* not a whole number"):
        PhysicsSettings().steps_per(period, "the control period")


def test_steps_per_depends_on_the_physics_rate():
    # 0.125 s at 100 Hz is 12.5 steps.
    with pytest.raises(ValueError, match="100 Hz"):
        PhysicsSettings(physics_rate=100).steps_per(0.125, "the control period")


# -- structure ----------------------------------------------------------------------------


@pytest.mark.parametrize("robot", ROBOTS)
def test_one_pybullet_link_per_hinge(worlds, robot):
    body = BODIES[robot]
    n = len(body.joints)
    links, joint_links = layout(body)
    assert len(links) == n + 1          # the core's rigid group + one per hinge
    assert len(joint_links) == n
    world = worlds(body)
    client = world._client              # the World's own PyBullet client (no public handle)
    assert pb.getNumJoints(world.robot, physicsClientId=client) == n
    for j in world.joint_indices:
        assert pb.getJointInfo(world.robot, j, physicsClientId=client)[2] == pb.JOINT_REVOLUTE
    q, v, e = world.joint_states()
    assert q.shape == v.shape == e.shape == (n,)


# The lizard's hinges branch (a hinge on the hinge on each side): PyBullet numbers its links
# depth-first from the core, not in the body's breadth-first joint order.
LIZARD = load_body(robots_dir() / "lizard.json")


def _ry(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _in_subtree(links, k: int, root: int) -> bool:
    while k >= 0:
        if k == root:
            return True
        k = links[k].parent
    return False


@pytest.mark.parametrize("body", [*BODIES.values(), LIZARD], ids=[*ROBOTS, "lizard"])
def test_each_joint_index_turns_the_bodys_joint(worlds, body):
    # Joint i's PyBullet index holds joint i's link (its mass) and turns it, and only what it
    # carries.
    links, joint_links = layout(body)
    world = worlds(body)
    c = world._client
    tol = {"rtol": 0, "atol": 1e-12}

    def frames():
        f = world.link_frames()
        p0, r0 = f[0]
        return [(r0.T @ (p - p0), r0.T @ r) for p, r in f]

    rest = frames()
    masses = [pb.getDynamicsInfo(world.robot, j, physicsClientId=c)[0]
              for j in world.joint_indices]
    np.testing.assert_allclose(masses, [sum(b.mass for b in links[li].boxes)
                                        for li in joint_links], rtol=1e-12)
    for j, li in zip(world.joint_indices, joint_links):
        pb.resetJointState(world.robot, j, 0.5, physicsClientId=c)
        moved = frames()
        pb.resetJointState(world.robot, j, 0.0, physicsClientId=c)
        # The joint's link turns 0.5 rad about its own y axis; links off its subtree stay.
        np.testing.assert_allclose(moved[li][0], rest[li][0], **tol)
        np.testing.assert_allclose(moved[li][1], rest[li][1] @ _ry(0.5), **tol)
        for k in range(len(links)):
            if not _in_subtree(links, k, li):
                np.testing.assert_allclose(moved[k][0], rest[k][0], **tol)
                np.testing.assert_allclose(moved[k][1], rest[k][1], **tol)


@pytest.mark.parametrize("body", [*BODIES.values(), LIZARD], ids=[*ROBOTS, "lizard"])
def test_link_frames_are_geometrys_links_in_full_precision(worlds, body):
    links, _ = layout(body)
    frames = worlds(body).link_frames()
    p0, r0 = frames[0]
    for link, (p, r) in zip(links, frames, strict=True):
        # Relative to the core's frame (the robot spawns turned and lifted), at zero angles.
        np.testing.assert_allclose(r0.T @ (p - p0), link.frame_pos, rtol=0, atol=1e-15)
        np.testing.assert_allclose(r0.T @ r, link.frame_rot, rtol=0, atol=1e-15)


def test_render_returns_an_rgb_image(worlds):
    image = worlds(visuals=True).render(width=64, height=48)
    assert image.shape == (48, 64, 3)
    assert image.dtype == np.uint8
    assert len(np.unique(image.reshape(-1, 3), axis=0)) > 1  # not a blank frame


def test_the_solver_residual_reaches_pybullet():
    """A loose residual lets the solver stop early, so the gait's path moves."""
    from tol_controller.body import brain_file_for, resolve_robot_file
    from tol_controller.brain import load_brain
    from tol_sim.trial import TrialRunner

    body_file = resolve_robot_file("lizard")
    body, brain = load_body(body_file), load_brain(brain_file_for(body_file))

    def end(settings):
        runner = TrialRunner(settings)
        try:
            return tuple(float(v) for v in runner.run(body, brain, (10.0, 0.0), 5.0).path[-1][1:3])
        finally:
            runner.close()

    assert end(PhysicsSettings()) != end(PhysicsSettings(solver_residual=0.05))


def test_the_solver_residual_of_runs_before_it_existed_is_pybullets_own():
    """Runs recorded before the field existed never set it: PyBullet's default applied, and the
    value they are read back with (BEFORE_THEY_EXISTED) must step exactly as that did."""
    from tol_evolution.run.config import BEFORE_THEY_EXISTED

    def fall(residual):
        c = pb.connect(pb.DIRECT)
        try:
            pb.setPhysicsEngineParameter(fixedTimeStep=1 / 120, numSolverIterations=20,
                                         physicsClientId=c)
            if residual is not None:
                pb.setPhysicsEngineParameter(solverResidualThreshold=residual,
                                             physicsClientId=c)
            pb.setGravity(0, 0, -9.81, physicsClientId=c)
            pb.createMultiBody(0, pb.createCollisionShape(pb.GEOM_PLANE, physicsClientId=c),
                               physicsClientId=c)
            box = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=[0.05, 0.03, 0.02],
                                          physicsClientId=c)
            b = pb.createMultiBody(0.2, box, basePosition=[0, 0, 0.1],
                                   baseOrientation=pb.getQuaternionFromEuler([0.3, 0.2, 0.1]),
                                   physicsClientId=c)
            for _ in range(240):
                pb.stepSimulation(physicsClientId=c)
            return pb.getBasePositionAndOrientation(b, physicsClientId=c)
        finally:
            pb.disconnect(c)

    assert fall(None) == fall(BEFORE_THEY_EXISTED["physics"]["solver_residual"])
    assert fall(None) != fall(0.05)
