"""Forward kinematics, Jacobians and damped-Newton inverse kinematics."""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ._arm import Arm


def turned(rotation: jax.Array, theta: jax.Array) -> jax.Array:
    """R RotZ(θ): a placement's axes after its joint turned by θ, as two column mixes
    (R's z column stays); any leading axes broadcast."""
    c, s = jnp.cos(theta)[..., None], jnp.sin(theta)[..., None]
    x, y, z = rotation[..., :, 0], rotation[..., :, 1], rotation[..., :, 2]
    return jnp.stack([c * x + s * y, c * y - s * x, z], axis=-1)


def _joint_transform(offset, rotation, theta):
    """(4, 4) frame i in frame i-1: the placement, then RotZ(θ)."""
    top = jnp.concatenate([turned(rotation, theta), offset[:, None]], axis=1)
    bottom = jnp.asarray([[0.0, 0.0, 0.0, 1.0]], dtype=top.dtype)
    return jnp.concatenate([top, bottom], axis=0)


def link_frames(arm: Arm, q: jax.Array) -> jax.Array:
    """Poses of the n link frames in the base frame.

    Args:
        arm: the arm.
        q: (n,) joint angles, rad.

    Returns:
        (n, 4, 4) homogeneous transforms; frame i rotates about its z axis with joint i.
    """
    with jax.named_scope("link_frames"):
        frames = []
        pose = jnp.eye(4, dtype=q.dtype)
        for i in range(arm.num_joints):  # unrolled: a few small matmuls beat a scan
            pose = pose @ _joint_transform(arm.joint_offset[i], arm.joint_rotation[i], q[i])
            frames.append(pose)
        return jnp.stack(frames)


def tool_pose(arm: Arm) -> jax.Array:
    """(4, 4) the end effector's pose in the last link's frame."""
    return pose_matrix(arm.tool_rotation, arm.tool_offset)


def end_effector_pose(arm: Arm, frames: jax.Array) -> jax.Array:
    """(4, 4) the end effector's pose in the base frame, from the link frames."""
    return frames[-1] @ tool_pose(arm)


def forward_kinematics(arm: Arm, q: jax.Array) -> jax.Array:
    """End-effector pose (the tool's pose, `Arm.tool_offset`, in the last link's frame).

    Args:
        arm: the arm.
        q: (n,) joint angles, rad.

    Returns:
        (4, 4) homogeneous transform in the base frame.
    """
    return end_effector_pose(arm, link_frames(arm, q))


def _chain_mask(n: int) -> np.ndarray:
    """mask[i, j] = 1 where joint j moves link i (j <= i)."""
    return np.tril(np.ones((n, n)))


def point_jacobians(frames: jax.Array, points: jax.Array, links) -> jax.Array:
    """Position Jacobians of points fixed to links.

    Args:
        frames: (n, 4, 4) link frames from `link_frames`.
        points: (N, 3) points in the base frame.
        links: static (N,) index of the link each point is fixed to.

    Returns:
        (N, 3, n): column j is z_j x (p - o_j) where joint j moves the point, else 0.
    """
    axes, origins = frames[:, :3, 2], frames[:, :3, 3]
    lever = points[:, None, :] - origins[None, :, :]  # (N, n, 3)
    cols = jnp.cross(axes[None, :, :], lever)  # (N, n, 3)
    mask = _chain_mask(frames.shape[0])[np.asarray(links, dtype=int)]
    mask = jnp.asarray(mask, dtype=points.dtype)  # (N, n)
    return jnp.swapaxes(cols * mask[:, :, None], 1, 2)


def angular_jacobians(frames: jax.Array) -> jax.Array:
    """(n, 3, n) angular-velocity Jacobians of the n links."""
    axes = frames[:, :3, 2]  # (n, 3)
    mask = jnp.asarray(_chain_mask(frames.shape[0]), dtype=frames.dtype)
    return mask[:, None, :] * axes.T[None, :, :]


def end_effector_jacobian(arm: Arm, frames: jax.Array) -> jax.Array:
    """(6, n) geometric Jacobian of the end effector from the link frames: rows 0-2
    its origin's linear velocity, rows 3-5 its angular velocity, both in the base frame."""
    tip = end_effector_pose(arm, frames)[:3, 3]
    linear = point_jacobians(frames, tip[None], (frames.shape[0] - 1,))[0]
    return jnp.concatenate([linear, angular_jacobians(frames)[-1]], axis=0)


def position_jacobian(arm: Arm, q: jax.Array) -> jax.Array:
    """(3, n) Jacobian of the end-effector position."""
    return end_effector_jacobian(arm, link_frames(arm, q))[:3]


def geometric_jacobian(arm: Arm, q: jax.Array) -> jax.Array:
    """(6, n) geometric Jacobian of the end effector (see `end_effector_jacobian`)."""
    return end_effector_jacobian(arm, link_frames(arm, q))


def jacobian_dot_qdot(arm: Arm, q: jax.Array, qd: jax.Array) -> jax.Array:
    """(6,) J̇(q, q̇) q̇ for (n,) q, q̇: the end effector's linear and angular acceleration at q̈ = 0."""
    return jax.jvp(lambda q_: geometric_jacobian(arm, q_) @ qd, (q,), (qd,))[1]


def pose_error(pose: jax.Array, target: jax.Array) -> jax.Array:
    """(6,) target minus pose: position difference and rotation error (sin(angle)·axis).

    The rotation part is vee of the skew part of R_target R^T; it vanishes at the
    target and its rate is the angular velocity near it.
    """
    r = target[:3, :3] @ pose[:3, :3].T
    rot = 0.5 * jnp.stack([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    return jnp.concatenate([target[:3, 3] - pose[:3, 3], rot])


def pose_matrix(rotation: jax.Array, position: jax.Array) -> jax.Array:
    """(4, 4) homogeneous transform from a (3, 3) rotation and a (3,) position."""
    top = jnp.concatenate([rotation, position[:, None]], axis=1)
    return jnp.concatenate([top, jnp.array([[0, 0, 0, 1]], dtype=position.dtype)], axis=0)


class IKResult(NamedTuple):
    """Inverse kinematics solution.

    Attributes:
        q: (n,) joint angles, rad.
        residual: () norm of `pose_error` at q (m and rad mixed), or of the position
            error alone (m) for a position-only solve.
    """

    q: jax.Array
    residual: jax.Array


def inverse_kinematics(
    arm: Arm,
    target_pose: jax.Array,
    q_init: jax.Array,
    *,
    iterations: int = 30,
    damping: float = 1e-3,
    position_only: bool = False,
) -> IKResult:
    """Damped Newton (Levenberg-Marquardt with fixed damping) on the full pose, or on
    the position alone.

    A fixed iteration count keeps it a scan: it jits, vmaps and differentiates.

    Args:
        arm: the arm.
        target_pose: (4, 4) desired end-effector pose (its rotation unused when
            `position_only`).
        q_init: (n,) starting guess.
        iterations: Newton steps (static).
        damping: lambda in dq = J^T (J J^T + lambda^2 I)^-1 e.
        position_only: static; True to solve for the position and leave the orientation
            free (an arm of fewer than six joints cannot hold a full pose).

    Returns:
        `IKResult` with the solution and its residual.
    """
    rows = 3 if position_only else 6

    def newton(q, _):
        frames = link_frames(arm, q)
        jac = end_effector_jacobian(arm, frames)[:rows]
        err = pose_error(end_effector_pose(arm, frames), target_pose)[:rows]
        lhs = jac @ jac.T + damping**2 * jnp.eye(rows, dtype=q.dtype)
        return q + jac.T @ jnp.linalg.solve(lhs, err), None

    with jax.named_scope("inverse_kinematics"):
        q, _ = jax.lax.scan(newton, q_init, None, length=iterations)
        error = pose_error(forward_kinematics(arm, q), target_pose)[:rows]
        return IKResult(q, jnp.linalg.norm(error))
