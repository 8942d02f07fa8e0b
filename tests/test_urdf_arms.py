"""Arms of any joint count from URDF, against Pinocchio reading the same file.

The robots are example-robot-data's UR5 (6 joints) and Franka Panda (7 joints, the hand
and fingers left out by naming the tip). Pinocchio reads the chain the loader keeps
(`chain_only`: the links from the base to the tip), so both see the same bodies.
"""

import importlib.metadata
import math
import re
import xml.etree.ElementTree as ET

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxarm as ja
from jaxarm import oracle

pin = pytest.importorskip("pinocchio")

STATES = 100
TOLERANCE = 1e-9  # relative, float64: the bound for M, C q̇ + G and q̈ against Pinocchio


def robot_file(relative: str) -> str:
    """A URDF shipped by example-robot-data (a test dependency), by its path under robots/."""
    for f in importlib.metadata.files("example-robot-data"):
        if str(f).endswith("example-robot-data/robots/" + relative):
            return str(f.locate())
    raise FileNotFoundError(relative)


UR5 = ("ur_description/urdf/ur5_robot.urdf", "tool0")
PANDA = ("panda_description/urdf/panda.urdf", "panda_link8")


def chain_only(path: str, tip: str) -> str:
    """The URDF with only the links (and joints) from its root to `tip`."""
    root = ET.parse(path).getroot()
    parent_joint = {j.find("child").get("link"): j for j in root.findall("joint")}
    keep, link = {tip}, tip
    while link in parent_joint:
        link = parent_joint[link].find("parent").get("link")
        keep.add(link)
    for element in list(root):
        if element.tag == "link" and element.get("name") not in keep:
            root.remove(element)
        elif element.tag == "joint" and element.find("child").get("link") not in keep:
            root.remove(element)
        elif element.tag in ("transmission", "gazebo"):
            root.remove(element)
    return ET.tostring(root, encoding="unicode")


def relative_error(actual, expected) -> float:
    actual, expected = np.asarray(actual), np.asarray(expected)
    return float(np.abs(actual - expected).max() / np.abs(expected).max())


def random_states(n: int, seed: int):
    rng = np.random.default_rng(seed)
    return (rng.uniform(-math.pi, math.pi, (STATES, n)), rng.normal(0, 2, (STATES, n)),
            rng.normal(0, 20, (STATES, n)))  # fmt: skip


def assert_terms_match_pinocchio(model, data, terms, q, qd, accel=None, tau=None):
    """M and C q̇ + G (and, given, the forward dynamics) against Pinocchio's at each state."""
    for i in range(len(q)):
        mass = pin.crba(model, data, q[i])
        mass = np.triu(mass) + np.triu(mass, 1).T  # crba fills the upper triangle
        bias = pin.nonLinearEffects(model, data, q[i], qd[i])
        assert relative_error(terms.mass[i], mass) < TOLERANCE, i
        assert relative_error(terms.coriolis[i] + terms.gravity[i], bias) < TOLERANCE, i
        if accel is not None:
            expected = pin.aba(model, data, q[i], qd[i], tau[i])
            assert relative_error(accel[i], expected) < TOLERANCE, i


@pytest.mark.parametrize("robot", [UR5, PANDA], ids=["ur5", "panda"])
def test_a_urdf_arm_matches_pinocchio_on_the_same_file(robot):
    path, tip = robot
    arm = ja.load_urdf(path if path.startswith("/") else robot_file(path), tip=tip,
                       hydrodynamics=False, dtype=jnp.float64)  # fmt: skip
    model = pin.buildModelFromXML(chain_only(robot_file(path), tip))
    data = model.createData()
    assert arm.num_joints == model.nq == (6 if robot is UR5 else 7)
    assert arm.joint_names == tuple(model.names[1:])
    q, qd, tau = random_states(arm.num_joints, seed=arm.num_joints)

    terms = jax.jit(jax.vmap(lambda q, qd: ja.plant_terms(arm, q, qd)))(q, qd)
    accel = jax.jit(jax.vmap(lambda q, qd, t: ja.forward_dynamics(arm, q, qd, t)))(q, qd, tau)
    assert_terms_match_pinocchio(model, data, terms, q, qd, accel, tau)
    # The end effector is the tip link's frame, as Pinocchio places it.
    poses = jax.jit(jax.vmap(lambda q: ja.forward_kinematics(arm, q)))(q[:10])
    jacobians = jax.jit(jax.vmap(lambda q: ja.geometric_jacobian(arm, q)))(q[:10])
    tip_frame = model.getFrameId(tip)
    for i in range(10):
        pin.computeJointJacobians(model, data, q[i])
        pin.updateFramePlacements(model, data)
        np.testing.assert_allclose(poses[i], data.oMf[tip_frame].homogeneous, atol=1e-12)
        frame_jacobian = pin.getFrameJacobian(
            model, data, tip_frame, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        )
        np.testing.assert_allclose(jacobians[i], frame_jacobian, atol=1e-12)
    # The water sees nothing on a dry arm.
    for field in ("added_mass", "buoyancy", "drag", "added_mass_velocity"):
        assert np.all(np.asarray(getattr(terms, field)) == 0), field
    # Limits are kept.
    limits = np.stack([model.lowerPositionLimit, model.upperPositionLimit], axis=1)
    np.testing.assert_allclose(np.asarray(arm.joint_limits), limits)


def _link(root, name: str):
    return next(element for element in root.findall("link") if element.get("name") == name)


def _cylinders_along_the_links(urdf_path: str, tip: str) -> dict:
    """A cylinder per moving link, from its origin to its centre of mass and on (a made-up
    but asymmetric body, so every hydrodynamic term is exercised)."""
    root = ET.parse(urdf_path).getroot()
    bodies = {}
    for j in root.findall("joint"):
        if j.get("type") not in ("revolute", "continuous"):
            continue
        link = j.find("child").get("link")
        origin = _link(root, link).find("inertial/origin")
        com = np.array([float(x) for x in origin.get("xyz").split()])
        end = 2 * com if np.linalg.norm(com) > 0.02 else np.array([0.0, 0.05, 0.1])
        bodies[link] = [ja.Cylinder((0.0, 0.0, -0.02), end, 0.08)]
    return bodies


@pytest.mark.parametrize("robot", [UR5, PANDA], ids=["ur5", "panda"])
def test_the_recursive_plant_matches_the_oracle_in_water_on_urdf_arms(robot):
    path, tip = robot
    path = robot_file(path)
    arm = ja.load_urdf(path, tip=tip, cylinders=_cylinders_along_the_links(path, tip),
                       dtype=jnp.float64)  # fmt: skip
    assert len(arm.cylinder_link) == arm.num_joints
    q, qd, v = random_states(arm.num_joints, seed=7)
    fast = jax.jit(jax.vmap(lambda q, qd, v: ja.plant_terms(arm, q, qd, v)))(
        q[:20], qd[:20], v[:20]
    )
    slow = jax.jit(jax.vmap(lambda q, qd, v: oracle.plant_terms(arm, q, qd, v)))(
        q[:20], qd[:20], v[:20]
    )
    for field in fast._fields:
        if getattr(slow, field) is None:  # still_drag: only in a current
            assert getattr(fast, field) is None, field
            continue
        assert relative_error(getattr(fast, field), getattr(slow, field)) < 1e-10, field
    assert np.abs(np.asarray(fast.drag)).max() > 0 and np.abs(np.asarray(fast.buoyancy)).max() > 0


@pytest.mark.parametrize("tool", [False, True], ids=["paper", "with-a-tool"])
def test_the_paper_arm_round_trips_through_urdf(tool):
    arm = ja.paper_arm(dtype=jnp.float64)
    if tool:
        turn = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])
        arm = arm.replace(tool_offset=np.array([0.1, -0.2, 0.3]), tool_rotation=turn)
    text = ja.to_urdf(arm)
    assert ("tool_joint" in text) == tool
    again = ja.load_urdf(text, dtype=jnp.float64)
    assert again.num_joints == 6 and again.has_inertials and not arm.has_inertials
    np.testing.assert_allclose(again.tool_rotation, arm.tool_rotation, atol=1e-15)
    q, qd, v = random_states(6, seed=3)
    before = jax.jit(jax.vmap(lambda q, qd, v: ja.plant_terms(arm, q, qd, v)))(q, qd, v)
    after = jax.jit(jax.vmap(lambda q, qd, v: ja.plant_terms(again, q, qd, v)))(q, qd, v)
    for field in before._fields:
        if getattr(before, field) is None:  # still_drag: only in a current
            assert getattr(after, field) is None, field
            continue
        assert relative_error(getattr(after, field), getattr(before, field)) < 1e-13, field


def test_the_paper_arm_is_table_1_in_modified_dh():
    """Its placements give the frames of Craig's RotX(α) TransX(a) RotZ(θ) TransZ(d)."""

    def craig(alpha, a, d, theta):
        ca, sa, ct, st = np.cos(alpha), np.sin(alpha), np.cos(theta), np.sin(theta)
        return np.array([[ct, -st, 0, a], [st * ca, ct * ca, -sa, -sa * d],
                         [st * sa, ct * sa, ca, ca * d], [0, 0, 0, 1]])  # fmt: skip

    arm = ja.paper_arm(dtype=jnp.float64)
    table = np.array(ja.physics._arm.PAPER_DH_TABLE)
    for q in np.random.default_rng(1).uniform(-3, 3, (5, 6)):
        pose, expected = np.eye(4), []
        for (alpha, a, d), theta in zip(table, q, strict=True):
            pose = pose @ craig(np.radians(alpha), a, d, theta)
            expected.append(pose)
        np.testing.assert_allclose(
            ja.link_frames(arm, jnp.asarray(q)), np.stack(expected), atol=1e-13
        )


def test_mesh_only_links_are_named_when_loading():
    with pytest.warns(UserWarning, match="shoulder_link.*feel no water"):
        arm = ja.load_urdf(robot_file(UR5[0]), tip=UR5[1], dtype=jnp.float64)
    assert arm.cylinder_link == ()


def _edited(path: str, edit) -> str:
    root = ET.parse(path).getroot()
    edit(root)
    return ET.tostring(root, encoding="unicode")


def _drop_inertial(link_name):
    def edit(root):
        link = _link(root, link_name)
        link.remove(link.find("inertial"))

    return edit


@pytest.mark.parametrize(
    "source, options, message",
    [
        (
            PANDA[0],
            dict(tip="panda_leftfinger"),
            "joint 'panda_finger_joint1' on the chain is prismatic",
        ),
        (PANDA[0], dict(), "URDF is a tree .* name the tip link"),
        (PANDA[0], dict(tip="panda_link9"), "no link 'panda_link9'"),
        (
            (PANDA[0], _drop_inertial("panda_link4")),
            dict(tip="panda_link8"),
            "link 'panda_link4' .* has no <inertial>",
        ),
        (
            UR5[0],
            dict(tip="tool0", cylinders={"panda_link1": []}),
            r"links \['panda_link1'\], not on the chain",
        ),
        ("/nonexistent/arm.urdf", dict(), "does not exist"),
        ("<robot><link name='a'/>", dict(), "not valid XML"),
    ],
)
def test_bad_urdfs_are_refused_in_one_line(source, options, message):
    if isinstance(source, tuple):
        source = _edited(robot_file(source[0]), source[1])
    elif not source.startswith(("/", "<")):
        source = robot_file(source)
    with pytest.raises(ValueError, match=message) as info:
        ja.load_urdf(source, hydrodynamics=False, **options)
    assert "\n" not in str(info.value)


def test_a_case_sized_for_six_joints_is_refused_on_a_seven_joint_arm():
    panda = ja.load_urdf(robot_file(PANDA[0]), tip=PANDA[1], hydrodynamics=False, dtype=jnp.float64)
    config = ja.SimConfig(horizon=0.1)
    reference = ja.make_reference(ja.paper_arm(dtype=jnp.float64), config)
    case = ja.paper_case(4, dtype=jnp.float64)
    with pytest.raises(ValueError, match="the arm has 7 joints but .*has 6"):
        ja.simulate(panda, case, reference, config)


# -- a URDF is read as the file describes it, or refused ------------------------------------
# Small hand-written robots: a three-joint chain, edited one way or another per test.


def _inertial(mass: float, xyz="0 0 0", rpy="0 0 0", moments=(0.01, 0.02, 0.025), off=0.0) -> str:
    a, b, c = moments
    return (
        f'<inertial><origin xyz="{xyz}" rpy="{rpy}"/><mass value="{mass}"/>'
        f'<inertia ixx="{a}" ixy="{off}" ixz="{-off / 2}" iyy="{b}" iyz="{off / 3}" izz="{c}"/>'
        "</inertial>"
    )


def _link_xml(name: str, body: str = "", mass: float | None = 1.0, **inertial) -> str:
    """A link of `mass` (None: no <inertial>), `_inertial`'s other keywords, and `body`."""
    inner = "" if mass is None else _inertial(mass, **inertial)
    return f'<link name="{name}">{inner}{body}</link>'


def _joint_xml(name, parent, child, kind="revolute", xyz="0 0 0.3", rpy="0 0 0", axis="0 1 0",
               limit='<limit lower="-2" upper="2" effort="1" velocity="1"/>') -> str:  # fmt: skip
    return (
        f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
        f'<origin xyz="{xyz}" rpy="{rpy}"/><axis xyz="{axis}"/>{limit}</joint>'
    )


def _chain3(*extra: str, links=None, joints=None) -> str:
    """base -> j1 -> l1 -> j2 -> l2 -> j3 -> l3, plus `extra` elements; `links` and `joints`
    replace the chain's own by name."""
    own_links = {"base": _link_xml("base", mass=None), "l1": _link_xml("l1"),
                 "l2": _link_xml("l2"), "l3": _link_xml("l3")}  # fmt: skip
    own_joints = {"j1": _joint_xml("j1", "base", "l1", axis="0 0 1"),
                  "j2": _joint_xml("j2", "l1", "l2"),
                  "j3": _joint_xml("j3", "l2", "l3")}  # fmt: skip
    own_links.update(links or {})
    own_joints.update(joints or {})
    return (
        '<robot name="t">'
        + "".join([*own_links.values(), *own_joints.values(), *extra])
        + "</robot>"
    )


def test_the_small_chain_loads():
    arm = ja.load_urdf(_chain3(), hydrodynamics=False, dtype=jnp.float64)
    assert arm.joint_names == ("j1", "j2", "j3")


def _loads_within(seconds: float, text: str, **options):
    """load_urdf's outcome (the arm, or the exception) in a daemon thread: a loader that hangs
    fails the test instead of hanging the suite."""
    import threading

    outcome = []
    thread = threading.Thread(target=lambda: outcome.append(_outcome(text, options)), daemon=True)
    thread.start()
    thread.join(seconds)
    assert outcome, f"load_urdf still running after {seconds} s"
    return outcome[0]


def _outcome(text, options):
    try:
        return ja.load_urdf(text, hydrodynamics=False, **options)
    except Exception as err:  # noqa: BLE001 (handed to the test to judge)
        return err


_FINGER = _link_xml("finger", mass=0.1)
_CYCLE = (_link_xml("a"), _link_xml("b"), _joint_xml("ab", "a", "b"), _joint_xml("ba", "b", "a"))


@pytest.mark.parametrize(
    "text, options, message",
    [
        # a typo in joint 2's parent: the arm was joint 1 alone
        (_chain3(joints={"j2": _joint_xml("j2", "l1x", "l2")}), {},
         r"joint 'j2': its parent link 'l1x' is not a link of the file"),
        (_chain3(joints={"j3": _joint_xml("j3", "l2", "l3x")}), dict(tip="l2"),
         r"joint 'j3': its child link 'l3x' is not a link of the file"),
        # the second l2 won
        (_chain3(_link_xml("l2", mass=5.0)), {}, r"duplicate link name 'l2'"),
        # said "2 root links"
        (_chain3(_joint_xml("j2", "l1", "l2")), {}, r"duplicate joint name 'j2'"),
        # a closed loop l1 -> l3: the chain went base -> l1 -> l3
        (_chain3(_joint_xml("loop", "l1", "l3")), dict(base="base", tip="l3"),
         r"link 'l3' is the child of two joints, 'j3' and 'loop': a closed loop"),
        # a cycle off the chain (each link one parent, no root): ignored, or a hang
        (_chain3(*_CYCLE), {}, r"joints form a cycle: 'a' -> 'b' -> 'a'"),
        (_chain3(*_CYCLE), dict(base="base", tip="a"), r"joints form a cycle: 'a' -> 'b' -> 'a'"),
        (_chain3(*_CYCLE), dict(base="a"), r"joints form a cycle: 'a' -> 'b' -> 'a'"),
        # a moving branch off the chain: it was left out, its motion and mass with it
        (_chain3(_FINGER, _joint_xml("finger_joint", "l2", "finger", kind="prismatic")),
         dict(tip="l3"), r"joint 'finger_joint' \(prismatic\) moves link 'finger' off the chain"),
        # lower above upper: it became a continuous joint
        (_chain3(joints={"j2": _joint_xml("j2", "l1", "l2",
                                          limit='<limit lower="1" upper="-1"/>')}), {},
         r"joint 'j2': its <limit> lower 1 is above its upper -1"),
        # no body has these moments
        (_chain3(links={"l2": _link_xml("l2", moments=(0.1, 0.1, 0.3))}),
         {}, r"link 'l2': its principal moments of inertia .* break the triangle inequality"),
        # named the link "[np.int64(2)]"
        (_chain3(links={"l2": _link_xml("l2", moments=(0.1, 0.1, -0.1))}),
         {}, r"URDF link 'l2': its <inertia> is not positive semi-definite"),
        # a massless end link: M(q) singular, and simulate diverged with NaN metrics
        (_chain3(links={"l3": _link_xml("l3", mass=0.0, moments=(0, 0, 0))}),
         {}, r"joint 'j3' moves no inertia"),
    ],
)  # fmt: skip
def test_a_urdf_that_is_not_one_tree_of_sound_bodies_is_refused_in_one_line(text, options, message):
    outcome = _loads_within(10.0, text, **options)
    assert isinstance(outcome, ValueError), outcome
    assert re.search(message, str(outcome)), str(outcome)
    assert "\n" not in str(outcome)


def test_a_massless_link_inside_the_chain_is_fine():
    """The links beyond it give joint 2 its inertia: the mass matrix is positive definite."""
    massless = _link_xml("l2", mass=0.0, moments=(0, 0, 0))
    arm = ja.load_urdf(_chain3(links={"l2": massless}), hydrodynamics=False, dtype=jnp.float64)
    assert float(arm.link_mass[1]) == 0.0


def test_a_directory_and_undecodable_files_are_named(tmp_path):
    with pytest.raises(ValueError, match="is a directory"):
        ja.load_urdf(tmp_path)
    latin = _chain3(joints={"j1": _joint_xml("épaule", "base", "l1")}).encode("latin-1")
    path = tmp_path / "arm.urdf"
    path.write_bytes(latin)
    with pytest.raises(ValueError, match=r"arm\.urdf' is not UTF-8 .*declares no other encoding"):
        ja.load_urdf(path, hydrodynamics=False)
    # The same bytes, declared as what they are, are read.
    path.write_bytes(b'<?xml version="1.0" encoding="ISO-8859-1"?>\n' + latin)
    assert ja.load_urdf(path, hydrodynamics=False).joint_names[0] == "épaule"
    path.write_bytes(b'<?xml version="1.0" encoding="klingon"?>\n' + latin)
    with pytest.raises(ValueError, match=r"arm\.urdf' declares an encoding Python does not know"):
        ja.load_urdf(path, hydrodynamics=False)


def _side_branches(extra: str = "") -> str:
    """The chain with rigid side branches: a camera on l1, a two-level sensor housing on l2
    (rotated origins, rotated inertials), two fingers on l3 beside the tool frame (the tip),
    and a light fixed to the base; each side body off the axes, with products of inertia."""
    cylinder = ('<collision><origin xyz="0.01 0.02 0.03" rpy="0.3 0 0"/><geometry>'
                '<cylinder radius="0.02" length="0.1"/></geometry></collision>')  # fmt: skip
    return _chain3(
        _link_xml("light", mass=3.0),
        _joint_xml("light_mount", "base", "light", kind="fixed", xyz="0.2 0 0", limit=""),
        _link_xml("camera", cylinder, 0.4, xyz="0.02 0.01 0", rpy="0.2 -0.1 0.4", off=0.002),
        _joint_xml("camera_mount", "l1", "camera", kind="fixed", xyz="0.05 0.1 0.2",
                   rpy="0.5 0.2 -0.3", limit=""),
        _link_xml("housing", "", 0.7, xyz="0 0.03 0.01", rpy="0 0.4 0",
                  moments=(0.02, 0.03, 0.04), off=0.004),
        _joint_xml("housing_mount", "l2", "housing", kind="fixed", xyz="0.1 -0.05 0.15",
                   rpy="1.1 0 0.7", limit=""),
        _link_xml("sensor", "", 0.2, xyz="0.01 0 0.02", rpy="0.3 0.3 0.3",
                  moments=(0.003, 0.004, 0.005)),
        _joint_xml("sensor_mount", "housing", "sensor", kind="fixed", xyz="0 0.08 0.02",
                   rpy="-0.4 0.9 0.1", limit=""),
        _link_xml("left_finger", mass=0.05), _link_xml("right_finger", mass=0.06),
        _joint_xml("left", "l3", "left_finger", kind="fixed", xyz="0.03 0 0.1", limit=""),
        _joint_xml("right", "l3", "right_finger", kind="fixed", xyz="-0.03 0 0.1", rpy="0 0 3.1",
                   limit=""),
        _link_xml("tool", mass=None),
        _joint_xml("tool_mount", "l3", "tool", kind="fixed", xyz="0 0 0.12", rpy="0 0.5 0",
                   limit=""),
        extra,
        joints={"j3": _joint_xml("j3", "l2", "l3", xyz="0.1 0 0.3", rpy="0.3 0 0", axis="1 0 0")},
    )  # fmt: skip


def test_rigid_side_branches_are_merged_as_pinocchio_merges_them():
    text = _side_branches()
    with pytest.warns(UserWarning, match=r"\['l1', 'l2', 'housing', 'sensor', 'l3'"):
        arm = ja.load_urdf(text, tip="tool", dtype=jnp.float64)  # the camera has a cylinder
    model = pin.buildModelFromXML(text)
    data = model.createData()
    assert model.nq == arm.num_joints == 3
    q, qd, tau = (x[:20] for x in random_states(3, seed=11))
    dry = ja.load_urdf(text, tip="tool", hydrodynamics=False, dtype=jnp.float64)  # as Pinocchio
    terms = jax.jit(jax.vmap(lambda q, qd: ja.plant_terms(dry, q, qd)))(q, qd)
    accel = jax.jit(jax.vmap(lambda q, qd, t: ja.forward_dynamics(dry, q, qd, t)))(q, qd, tau)
    frames = jax.jit(jax.vmap(lambda q: ja.link_frames(arm, q)))(q)
    tool = model.getFrameId("tool")
    camera = model.getFrameId("camera")
    # The camera's cylinder, in the camera's frame, rides on link 1.
    assert arm.cylinder_link == (0,)
    local = np.array([0.01, 0.02, 0.03]) + 0.05 * pin.rpy.rpyToMatrix(0.3, 0, 0)[:, 2]
    assert_terms_match_pinocchio(model, data, terms, q, qd, accel, tau)
    for i in range(len(q)):
        pin.framesForwardKinematics(model, data, q[i])
        end = np.asarray(frames[i, 0]) @ np.append(np.asarray(arm.cylinder_end[0]), 1.0)
        np.testing.assert_allclose(end[:3], data.oMf[camera].act(local), atol=1e-12)
    pose = ja.forward_kinematics(arm, jnp.asarray(q[0]))
    pin.framesForwardKinematics(model, data, q[0])
    np.testing.assert_allclose(pose, data.oMf[tool].homogeneous, atol=1e-12)


def test_a_merged_link_takes_cylinders_and_a_moving_branch_off_the_base_is_left_out():
    body = [ja.Cylinder((0.0, 0.0, 0.0), (0.0, 0.0, 0.1), 0.05)]
    with pytest.warns(UserWarning, match=r"'housing', 'left_finger', 'right_finger'\] carry no"):
        arm = ja.load_urdf(_side_branches(), tip="tool", cylinders={"sensor": body, "l3": body},
                           dtype=jnp.float64)  # fmt: skip
    assert arm.cylinder_link == (0, 1, 2)  # the camera's own, the sensor's on link 2, l3's
    # A second arm on the fixed base moves nothing of this one.
    other = _link_xml("other", mass=2.0) + _joint_xml("other_joint", "base", "other")
    again = ja.load_urdf(_side_branches(other), tip="tool", hydrodynamics=False,
                         dtype=jnp.float64)  # fmt: skip
    dry = ja.load_urdf(_side_branches(), tip="tool", hydrodynamics=False, dtype=jnp.float64)
    for name in ("link_mass", "link_com", "link_inertia", "joint_offset", "tool_offset"):
        np.testing.assert_array_equal(getattr(again, name), getattr(dry, name))


def test_a_hand_with_locked_fingers_matches_pinocchio_with_them_locked():
    """The Panda to its TCP: the hand merged through fixed joints on the chain, each finger a
    prismatic branch off it, refused unless locked, then carried as Pinocchio's reduced
    model carries it (fingers locked at zero)."""
    path = robot_file(PANDA[0])
    fingers = ["panda_finger_joint1", "panda_finger_joint2"]
    with pytest.raises(ValueError, match="joint 'panda_finger_joint1' .* name it in `locked`"):
        ja.load_urdf(path, tip="panda_hand_tcp", hydrodynamics=False)
    with pytest.raises(ValueError, match=r"no joint 'finger' \(named in locked\)"):
        ja.load_urdf(path, tip="panda_hand_tcp", hydrodynamics=False, locked=["finger"])
    arm = ja.load_urdf(path, tip="panda_hand_tcp", hydrodynamics=False, locked=fingers,
                       dtype=jnp.float64)  # fmt: skip
    full = pin.buildModelFromUrdf(path)
    model = pin.buildReducedModel(full, [full.getJointId(f) for f in fingers], np.zeros(full.nq))
    data = model.createData()
    assert arm.num_joints == model.nq == 7
    q, qd, tau = (x[:10] for x in random_states(7, seed=5))
    terms = jax.jit(jax.vmap(lambda q, qd: ja.plant_terms(arm, q, qd)))(q, qd)
    assert_terms_match_pinocchio(model, data, terms, q, qd)
    pin.framesForwardKinematics(model, data, q[0])
    tcp = data.oMf[model.getFrameId("panda_hand_tcp")].homogeneous
    np.testing.assert_allclose(ja.forward_kinematics(arm, jnp.asarray(q[0])), tcp, atol=1e-12)
