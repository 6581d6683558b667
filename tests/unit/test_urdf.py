"""Unit tests for the URDF export (tol_controller.urdf): the XML, the same robot as the
simulator's when PyBullet loads it, and the `urdf` command."""

from __future__ import annotations

import ast
import itertools
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pybullet as pb
import pytest
from support import EXAMPLES, brick, core, hinge

from tol_controller.body import load_body, parse_body, resolve_robot_file
from tol_controller.geometry import COLOURS, layout
from tol_controller.limits import JOINT_LIMIT, SERVO_MAX_EFFORT, SERVO_MAX_VELOCITY
from tol_controller.urdf import inertial, main, robot_name, rpy, to_urdf
from tol_sim.world import World

ROOT = Path(__file__).resolve().parents[2]
BODIES = {name: load_body(resolve_robot_file(name)) for name in EXAMPLES}
# No hinge: the URDF is base_link alone (the name needs sanitising).
BODIES["no_hinge"] = parse_body(core(front=brick(), left=brick(90)), name="two bricks")
# A brick rolled 90 degrees carries a hinge on its left face, which points straight up: its
# frame's rpy has a pitch of 90 degrees (the gimbal-lock branch of rpy).
BODIES["upright"] = parse_body(core(front=brick(90, left=hinge(0, front=brick())),
                                    back=hinge(90)), name="upright")
NAMES = list(BODIES)


def relative(frames):
    """Link frames (position, rotation) relative to the first (the base link's)."""
    p0, r0 = frames[0]
    return [(r0.T @ (p - p0), r0.T @ r) for p, r in frames]


def matrix(orn) -> np.ndarray:
    return np.array(pb.getMatrixFromQuaternion(orn)).reshape(3, 3)


class Loaded:
    """A URDF loaded into its own PyBullet client."""

    def __init__(self, text: str, path: Path) -> None:
        path.write_text(text)
        self.client = pb.connect(pb.DIRECT)
        self.robot = pb.loadURDF(str(path), flags=pb.URDF_USE_INERTIA_FROM_FILE,
                                 physicsClientId=self.client)
        assert self.robot >= 0
        n = pb.getNumJoints(self.robot, physicsClientId=self.client)
        self.joint = {pb.getJointInfo(self.robot, j, physicsClientId=self.client)[1].decode(): j
                      for j in range(n)}

    def frames(self, joint_names) -> list[tuple[np.ndarray, np.ndarray]]:
        """World frames of base_link, then of each joint's child link in ``joint_names``
        order. Each from its inertial frame and offset, in double precision (PyBullet gives
        getLinkState's link frames, [4:6], in single precision: 0.0665 as 0.06650000065565109)."""
        c = self.client
        pos, orn = pb.getBasePositionAndOrientation(self.robot, physicsClientId=c)
        local = pb.getDynamicsInfo(self.robot, -1, physicsClientId=c)[3:5]
        states = [(pos, orn, *local)]
        states += [pb.getLinkState(self.robot, self.joint[name], computeForwardKinematics=1,
                                   physicsClientId=c)[:4] for name in joint_names]
        out = []
        for com_pos, com_orn, local_pos, local_orn in states:
            rot = matrix(com_orn) @ matrix(local_orn).T
            out.append((np.asarray(com_pos) - rot @ np.asarray(local_pos), rot))
        return out

    def close(self) -> None:
        pb.disconnect(physicsClientId=self.client)


@pytest.fixture
def pair(tmp_path):
    """Factory: (World, Loaded URDF) of a body, both closed after the test."""
    made = []

    def make(body):
        world = World(body)
        made.append(world)
        loaded = Loaded(to_urdf(body), tmp_path / "robot.urdf")
        made.append(loaded)
        return world, loaded

    yield make
    for m in made:
        m.close()


def parsed(body) -> ET.Element:
    return ET.fromstring(to_urdf(body))


# -- the XML ------------------------------------------------------------------------------


@pytest.mark.parametrize("name", NAMES)
def test_joints_are_the_bodys_revolute_hinges_within_the_servo_limits(name):
    body = BODIES[name]
    robot = parsed(body)
    joints = robot.findall("joint")
    assert [j.get("name") for j in joints] == body.joint_names
    links = [link.get("name") for link in robot.findall("link")]
    assert links == ["base_link"] + [f"{j}_link" for j in body.joint_names]
    links_of = {link.get("name"): i for i, link in enumerate(robot.findall("link"))}
    parents = [li.parent for li in layout(body)[0]]
    for i, j in enumerate(joints, start=1):
        assert j.get("type") == "revolute"
        assert j.find("axis").get("xyz") == "0 1 0"
        assert j.find("child").get("link") == f"{j.get('name')}_link"
        assert links_of[j.find("parent").get("link")] == parents[i]
        limit = j.find("limit")
        assert float(limit.get("lower")) == pytest.approx(-JOINT_LIMIT, abs=1e-14)
        assert float(limit.get("upper")) == pytest.approx(JOINT_LIMIT, abs=1e-14)
        assert float(limit.get("effort")) == SERVO_MAX_EFFORT
        assert float(limit.get("velocity")) == SERVO_MAX_VELOCITY


@pytest.mark.parametrize("name", NAMES)
def test_every_module_box_is_a_visual_and_a_collision_coloured_by_its_type(name):
    body = BODIES[name]
    robot = parsed(body)
    materials = {m.get("name"): m.find("color").get("rgba") for m in robot.findall("material")}
    assert set(materials) == set(COLOURS)
    for kind, rgba in COLOURS.items():
        np.testing.assert_allclose([float(v) for v in materials[kind].split()], rgba)
    links, _ = layout(body)
    for link, el in zip(links, robot.findall("link"), strict=True):
        visuals, collisions = el.findall("visual"), el.findall("collision")
        assert len(visuals) == len(collisions) == len(link.boxes)
        for box, v, c in zip(link.boxes, visuals, collisions):
            assert v.find("material").get("name") == box.kind
            assert v.find("material").find("color") is None   # declared once, at the top
            for shape in (v, c):
                size = [float(s) for s in shape.find("geometry/box").get("size").split()]
                np.testing.assert_allclose(size, 2 * box.half, rtol=1e-14)
        mass = float(el.find("inertial/mass").get("value"))
        assert mass == pytest.approx(sum(b.mass for b in link.boxes), rel=1e-14)


def test_the_robot_is_named_after_the_body_or_the_name_given():
    assert parsed(BODIES["spider"]).get("name") == "spider"
    assert parsed(BODIES["no_hinge"]).get("name") == "two_bricks"
    assert ET.fromstring(to_urdf(BODIES["spider"], name="my robot")).get("name") == "my_robot"
    assert robot_name("") == robot_name("<&>") == "robot"
    assert robot_name("gecko-2") == "gecko-2"


def test_a_body_without_hinges_is_base_link_alone():
    robot = parsed(BODIES["no_hinge"])
    assert [link.get("name") for link in robot.findall("link")] == ["base_link"]
    assert robot.findall("joint") == []


def _rot(axis: int, angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    r = np.eye(3)
    r[i, i], r[i, j], r[j, i], r[j, j] = c, -s, s, c
    return r


def test_rpy_gives_back_the_rotation_for_every_quarter_turn_and_random_ones():
    # URDF: rot = Rz(yaw) Ry(pitch) Rx(roll). All 24 rotations of the modules' grid (6 of
    # them have pitch +-90 degrees), then random ones.
    quarter = [_rot(2, a) @ _rot(1, b) @ _rot(0, c)
               for a, b, c in itertools.product(np.arange(4) * math.pi / 2, repeat=3)]
    rng = np.random.default_rng(3)
    rand = [_rot(2, a) @ _rot(1, b) @ _rot(0, c)
            for a, b, c in rng.uniform(-math.pi, math.pi, (50, 3))]
    for r in quarter + rand:
        roll, pitch, yaw = rpy(r)
        np.testing.assert_allclose(_rot(2, yaw) @ _rot(1, pitch) @ _rot(0, roll), r,
                                   rtol=0, atol=1e-12)


@pytest.mark.parametrize("name", NAMES)
def test_each_links_inertia_is_its_boxes_about_their_centre_of_mass(name):
    # Independent of the box formula: a uniform box has the mass, centre and second moments of
    # 8 point masses m/8 at (+-a, +-b, +-c)/sqrt(3) of its half extents; put those in the link
    # frame straight from the body frame and sum m (|r|^2 E - r r^T) about their centre.
    links, _ = layout(BODIES[name])
    corners = np.array(list(itertools.product((-1, 1), repeat=3))) / math.sqrt(3)
    for link in links:
        points, masses = [], []
        for b in link.boxes:
            body_points = b.pos + (corners * b.half) @ b.rot.T
            points.append((body_points - link.frame_pos) @ link.frame_rot)
            masses += [b.mass / 8] * 8
        points, masses = np.vstack(points), np.array(masses)
        com = masses @ points / masses.sum()
        d = points - com
        tensor = sum(m * (v @ v * np.eye(3) - np.outer(v, v)) for m, v in zip(masses, d))
        mass, got_com, got = inertial(link)
        assert mass == pytest.approx(masses.sum(), rel=1e-14)
        np.testing.assert_allclose(got_com, com, rtol=0, atol=1e-15)
        np.testing.assert_allclose(got, tensor, rtol=0, atol=1e-12 * np.abs(tensor).max())


@pytest.mark.parametrize("name", NAMES)
def test_the_xml_inertia_is_the_links_tensor(name):
    links, _ = layout(BODIES[name])
    for link, el in zip(links, parsed(BODIES[name]).findall("link")):
        _, com, tensor = inertial(link)
        i = el.find("inertial/inertia")
        xml = np.array([[float(i.get("i" + "".join(sorted(a + b)))) for b in "xyz"]
                        for a in "xyz"])
        np.testing.assert_allclose(xml, tensor, rtol=0, atol=1e-13 * np.abs(tensor).max())
        origin = [float(v) for v in el.find("inertial/origin").get("xyz").split()]
        np.testing.assert_allclose(origin, com, rtol=0, atol=1e-12)


# -- the same robot as the simulator's --------------------------------------------------


def xml_frames(robot: ET.Element) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Every link's frame relative to base_link at zero joint angles, from the joints'
    origins in the XML (URDF: rot = Rz(yaw) Ry(pitch) Rx(roll))."""
    frames = {"base_link": (np.zeros(3), np.eye(3))}
    for j in robot.findall("joint"):      # a parent's joint comes before its children's
        xyz = np.array([float(v) for v in j.find("origin").get("xyz").split()])
        roll, pitch, yaw = (float(v) for v in j.find("origin").get("rpy").split())
        p, r = frames[j.find("parent").get("link")]
        frames[j.find("child").get("link")] = (
            p + r @ xyz, r @ _rot(2, yaw) @ _rot(1, pitch) @ _rot(0, roll))
    return frames


@pytest.mark.parametrize("name", NAMES)
def test_the_xml_joint_origins_put_every_link_at_its_frame(name):
    body = BODIES[name]
    links, joint_links = layout(body)
    frames = xml_frames(parsed(body))
    names = {li: f"{j}_link" for j, li in zip(body.joint_names, joint_links)} | {0: "base_link"}
    assert len(frames) == len(links)
    for i, link in enumerate(links):
        p, r = frames[names[i]]
        np.testing.assert_allclose(p, link.frame_pos, rtol=0, atol=1e-12)
        np.testing.assert_allclose(r, link.frame_rot, rtol=0, atol=1e-12)


def check_frames(world: World, loaded: Loaded, joint_names) -> None:
    want = relative(world.link_frames())
    got = relative(loaded.frames(joint_names))
    assert len(got) == len(want)
    for (gp, gr), (wp, wr) in zip(got, want):
        np.testing.assert_allclose(gp, wp, rtol=0, atol=1e-9)
        np.testing.assert_allclose(gr, wr, rtol=0, atol=1e-9)


@pytest.mark.parametrize("name", NAMES)
def test_pybullet_loads_the_urdf_as_the_worlds_robot(pair, name):
    body = BODIES[name]
    world, loaded = pair(body)
    wc, lc = world._client, loaded.client
    assert pb.getNumJoints(loaded.robot, physicsClientId=lc) == len(world.joint_indices)
    assert sorted(loaded.joint) == sorted(body.joint_names)
    # Masses: per link (the base, then each joint's child link) and in total.
    want = [pb.getDynamicsInfo(world.robot, -1, physicsClientId=wc)[0]]
    want += [pb.getDynamicsInfo(world.robot, j, physicsClientId=wc)[0]
             for j in world.joint_indices]
    got = [pb.getDynamicsInfo(loaded.robot, -1, physicsClientId=lc)[0]]
    got += [pb.getDynamicsInfo(loaded.robot, loaded.joint[n], physicsClientId=lc)[0]
            for n in body.joint_names]
    np.testing.assert_allclose(got, want, rtol=1e-12)
    assert sum(got) == pytest.approx(sum(b.mass for li in layout(body)[0] for b in li.boxes),
                                     rel=1e-12)
    # PyBullet took the file's inertia: its principal moments are the tensor's eigenvalues.
    links, joint_links = layout(body)
    for li, j in zip([0, *joint_links], [-1, *(loaded.joint[n] for n in body.joint_names)]):
        moments = pb.getDynamicsInfo(loaded.robot, j, physicsClientId=lc)[2]
        np.testing.assert_allclose(sorted(moments), np.linalg.eigvalsh(inertial(links[li])[2]),
                                   rtol=1e-9)
    # Every URDF joint turns about the child link's y axis and has the servo's limits.
    for n in body.joint_names:
        info = pb.getJointInfo(loaded.robot, loaded.joint[n], physicsClientId=lc)
        assert info[2] == pb.JOINT_REVOLUTE
        assert info[8:12] == pytest.approx((-JOINT_LIMIT, JOINT_LIMIT, SERVO_MAX_EFFORT,
                                            SERVO_MAX_VELOCITY), abs=1e-12)
        np.testing.assert_allclose(info[13], [0, 1, 0])
    # Link frames at zero joint angles, then at a few sets of angles on both robots.
    check_frames(world, loaded, body.joint_names)
    rng = np.random.default_rng(len(name))
    for q in rng.uniform(-JOINT_LIMIT, JOINT_LIMIT, (3, len(body.joints))):
        for j, n, a in zip(world.joint_indices, body.joint_names, q):
            pb.resetJointState(world.robot, j, a, physicsClientId=wc)
            pb.resetJointState(loaded.robot, loaded.joint[n], a, physicsClientId=lc)
        check_frames(world, loaded, body.joint_names)


def test_the_frame_check_sees_two_joints_swapped(pair):
    body = BODIES["spider"]
    world, loaded = pair(body)
    check_frames(world, loaded, body.joint_names)
    swapped = [body.joint_names[1], body.joint_names[0], *body.joint_names[2:]]
    with pytest.raises(AssertionError):
        check_frames(world, loaded, swapped)


# -- the command --------------------------------------------------------------------------


def test_urdf_prints_the_urdf_of_an_example(capsys):
    main(["spider"])
    out = capsys.readouterr()
    assert out.out == to_urdf(BODIES["spider"])
    assert out.err == ""
    assert [j.get("name") for j in ET.fromstring(out.out).findall("joint")] == [
        "joint_front", "joint_back", "joint_left", "joint_right"]


def test_urdf_writes_out_and_names_the_robot(tmp_path, capsys):
    out = tmp_path / "gecko.urdf"
    main(["gecko", "--out", str(out), "--name", "gecko_1"])
    assert capsys.readouterr().out == ""
    assert out.read_text() == to_urdf(BODIES["gecko"], name="gecko_1")
    assert ET.parse(out).getroot().get("name") == "gecko_1"


def test_urdf_reads_a_body_file(tmp_path, capsys):
    path = tmp_path / "mine.yaml"
    path.write_text("type: core\nchildren:\n  left: {type: hinge, rotation: 90}\n")
    main([str(path)])
    robot = ET.fromstring(capsys.readouterr().out)
    assert robot.get("name") == "mine"
    assert [j.get("name") for j in robot.findall("joint")] == ["joint_left"]


@pytest.mark.parametrize(("argv", "message"), [
    (["nonexistent"], "urdf: no robot file 'nonexistent' (examples: gecko, lizard, snake,"),
    (["{dir}/bad.json"], "children.front.type: unknown module type 'wheel'"),
    (["spider", "--out", "{dir}"], "urdf: cannot write"),
])
def test_urdf_refuses_in_one_line_with_exit_2(tmp_path, capsys, argv, message):
    (tmp_path / "bad.json").write_text('{"type": "core", "children": {"front": '
                                       '{"type": "wheel"}}}')
    with pytest.raises(SystemExit) as exc:
        main([a.format(dir=tmp_path) for a in argv])
    assert exc.value.code == 2
    out = capsys.readouterr()
    assert out.out == ""
    assert out.err.startswith("urdf: ") and out.err.count("\n") == 1, out.err
    assert message in out.err


def test_urdf_is_a_console_script_and_needs_no_simulator():
    setup = (ROOT / "ros_ws/src/tol_controller/setup.py").read_text()
    assert "'urdf = tol_controller.urdf:main'" in setup
    source = (ROOT / "ros_ws/src/tol_controller/tol_controller/urdf.py").read_text()
    imported = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            imported |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            imported.add(node.module.split(".")[0])
    assert imported <= {"__future__", "argparse", "math", "re", "sys", "xml", "collections",
                        "pathlib", "numpy", "tol_controller"}, imported
