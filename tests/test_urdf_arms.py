"""Arms of any joint count from URDF, against Pinocchio reading the same file.

The robots are example-robot-data's UR5 (6 joints) and Franka Panda (7 joints, the hand
and fingers left out by naming the tip). Pinocchio reads the chain the loader keeps
(`chain_only`: the links from the base to the tip), so both see the same bodies.
"""

import importlib.metadata
import math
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
    for i in range(STATES):
        mass = pin.crba(model, data, q[i])
        mass = np.triu(mass) + np.triu(mass, 1).T  # crba fills the upper triangle
        bias = pin.nonLinearEffects(model, data, q[i], qd[i])
        assert relative_error(terms.mass[i], mass) < TOLERANCE, i
        assert relative_error(terms.coriolis[i] + terms.gravity[i], bias) < TOLERANCE, i
        assert relative_error(accel[i], pin.aba(model, data, q[i], qd[i], tau[i])) < TOLERANCE, i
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
