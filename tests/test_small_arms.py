"""Arms of fewer than six joints: a path tracked in position, the orientation left free.

A 4-joint arm (a yaw joint and three pitch joints, 1.1 m long) cannot hold a full pose;
with `rotation=None` its reference is the position-only IK along the path, checked
against the path itself (position, velocity and acceleration through the Jacobian), and
its closed loop under case 4 tracks the path in a current.
"""

import tomllib

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxarm as ja
from jaxarm.sim._path import cartesian_reference, desired_motion

GUESS = np.radians([10.0, 30.0, -60.0, -20.0])
HORIZON = 3.0


@pytest.fixture(scope="module")
def four_joints():
    rows = [(0, 0, 0.2), (np.pi / 2, 0, 0), (0, 0.5, 0), (0, 0.4, 0)]
    offset, rotation = ja.dh_placements(rows)
    arm = ja.make_arm(
        joint_offset=offset, joint_rotation=rotation,
        cylinder_start=[[0, 0, -0.1], [0, 0, 0], [0, 0, 0], [0, 0, 0]],
        cylinder_end=[[0, 0, 0.1], [0.5, 0, 0], [0.4, 0, 0], [0.2, 0, 0]],
        cylinder_diameter=[0.1] * 4, cylinder_link=[0, 1, 2, 3], link_density=1500.0,
        tool_offset=[0.2, 0, 0], dtype=jnp.float64,
    )  # fmt: skip
    start = np.asarray(ja.forward_kinematics(arm, jnp.asarray(GUESS)))[:3, 3]
    corner = start + [0.1, 0, 0]
    path = ja.make_path(
        [("line", start, corner), ("arc", corner + [0, 0.05, 0], corner, (0, 0, 1), np.pi / 2)],
        dtype=jnp.float64,
    )
    return arm, path, start


def test_a_position_only_reference_follows_the_path(four_joints):
    arm, path, _ = four_joints
    times = jnp.linspace(0.0, HORIZON, 301)
    desired = desired_motion(arm, path, times, HORIZON, rotation=None, q_guess=GUESS)
    x, v, a = cartesian_reference(path, times, HORIZON)
    jac = jax.vmap(lambda q: ja.geometric_jacobian(arm, q)[:3])(desired.q)
    bias = jax.vmap(lambda q, qd: ja.jacobian_dot_qdot(arm, q, qd)[:3])(desired.q, desired.qd)
    tip = jax.vmap(lambda q: ja.forward_kinematics(arm, q)[:3, 3])(desired.q)
    np.testing.assert_allclose(tip, x, atol=1e-10)
    np.testing.assert_allclose(jnp.einsum("tij,tj->ti", jac, desired.qd), v, atol=1e-10)
    accel = jnp.einsum("tij,tj->ti", jac, desired.qdd) + bias
    np.testing.assert_allclose(accel, a, atol=1e-9)
    assert float(jnp.abs(v).max()) > 0.05  # it moves
    # Minimum-norm rates on a redundant task (four joints, three rows): no null-space part.
    null = jax.vmap(lambda j, qd: qd - jnp.linalg.pinv(j) @ (j @ qd))(jac, desired.qd)
    assert float(jnp.abs(null).max()) < 1e-10


def test_the_paper_arm_may_track_the_position_alone_too():
    arm = ja.paper_arm(dtype=jnp.float64)
    config = ja.SimConfig(horizon=2.0)
    reference = ja.make_reference(arm, config, rotation=None)
    assert reference.rotation is None
    tip = jax.vmap(lambda q: ja.forward_kinematics(arm, q)[:3, 3])(reference.q)
    np.testing.assert_allclose(tip, reference.position, atol=1e-9)


def test_a_four_joint_arm_tracks_its_path_in_a_current(four_joints):
    """Case 4 with K_r = 1 (the arm's λ_min(M + M_A) is 0.02, the paper's about 1000 times
    more) and Ŵ(0) = 0: still water within 0.5 mm, a 0.3 m/s current unknown to the
    controller within 2 mm, and the current costs accuracy."""
    arm, path, start = four_joints
    config = ja.SimConfig(horizon=HORIZON, path_duration=HORIZON, step=0.0025)
    reference = ja.make_reference(arm, config, path, rotation=None, initial_position=start,
                                  initial_guess_deg=np.degrees(GUESS))  # fmt: skip
    case = ja.paper_case(4, num_joints=4, dtype=jnp.float64, k_r=1.0)
    quiet = case.disturbance._replace(force=jnp.zeros(3), force_amplitude=jnp.zeros(3))
    case = case._replace(disturbance=quiet, weight0=jnp.asarray(0.0))
    plants = jax.tree.map(lambda *x: jnp.stack(x), *[
        arm.replace(current_speed=speed, current_heading=0.0) for speed in (0.0, 0.3)
    ])  # fmt: skip
    metrics = ja.simulate_batch(plants, ja.stack([case, case]), reference, config).metrics
    assert not np.any(metrics.diverged) and not np.any(metrics.integration_limit)
    still, current = (float(x) for x in metrics.e_t)
    assert still < 5e-4 and current < 2e-3 and current > still, (still, current)


def test_a_full_pose_on_a_small_arm_is_refused_in_one_line(four_joints):
    arm, path, start = four_joints
    config = ja.SimConfig(horizon=1.0, path_duration=HORIZON)
    with pytest.raises(ValueError, match=r"4 joints cannot hold a full pose.*rotation=None"):
        ja.make_reference(arm, config, path, initial_position=start)
    two = ja.make_arm(
        joint_offset=np.zeros((2, 3)), joint_rotation=np.stack([np.eye(3)] * 2),
        cylinder_start=np.zeros((2, 3)), cylinder_end=[[0.3, 0, 0]] * 2,
        cylinder_diameter=[0.1, 0.1], cylinder_link=[0, 1],
    )  # fmt: skip
    with pytest.raises(ValueError, match="2 joints cannot follow a point in space"):
        ja.make_reference(two, config, path, rotation=None)


def test_a_sweep_config_path_may_leave_the_rotation_free():
    from jaxarm.variants._scene import parse_scene

    text = """
[path]
segments = [{ line = { start = [0.4, 0, 0.4], end = [0.45, 0, 0.4] } }]
rotation = "free"
"""
    scene = parse_scene(tomllib.loads(text), "study.toml")
    assert scene.path_options["rotation"] is None
    with pytest.raises(ValueError, match=r"path\.rotation must be 3 rows of 3 numbers or 'free'"):
        parse_scene(tomllib.loads(text.replace('"free"', '"loose"')), "study.toml")
