"""Desired motion along a path (`_segments`), mapped to joint space by IK: sampled once
into the closed loop's `Reference`, which is stamped with the settings it was made for."""

from __future__ import annotations

import functools
from typing import TYPE_CHECKING, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..base._budget import check_reference
from ..base._dtypes import check_dtypes
from ..base._enums import TimeLaw
from ..base._errors import InputError
from ..physics._arm import Arm
from ..physics._kinematics import (
    IKResult,
    geometric_jacobian,
    inverse_kinematics,
    jacobian_dot_qdot,
    pose_matrix,
)
from ._segments import Path, _three, paper_path, time_law

if TYPE_CHECKING:
    from ._config import SimConfig


# The orientation the notes suggest: z6 along -x, x6 along +z, close to the
# configuration (0, 33.15°, 26.61°, 0, 30.23°, 0) at the initial point.
PAPER_ORIENTATION = ((0.0, 0.0, -1.0), (0.0, 1.0, 0.0), (1.0, 0.0, 0.0))
PAPER_INITIAL_POSITION = (10.7105, 0.0, 0.7069)
PAPER_INITIAL_GUESS_DEG = (0.0, 33.15, 26.61, 0.0, 30.23, 0.0)


class Desired(NamedTuple):
    """A desired motion sampled on a time grid.

    Attributes:
        position: (T, 3) end-effector position, m.
        velocity: (T, 3) m/s.
        q: (T, n) joint angles from IK, rad.
        qd: (T, n) rad/s.
        qdd: (T, n) rad/s^2.
        residual: (T,) IK residual at each sample.
    """

    position: jax.Array
    velocity: jax.Array
    q: jax.Array
    qd: jax.Array
    qdd: jax.Array
    residual: jax.Array


def cartesian_reference(path: Path, times, horizon, law: str = "quintic"):
    """Position, velocity and acceleration of the path's time law at `times`."""

    def one(t):
        p, dp, ddp = time_law(t, horizon, law)
        total = path.length()
        x, dx = jax.jvp(path.point, (p * total,), (total * jnp.ones_like(p),))
        ddx = jax.jvp(
            lambda s: jax.jvp(path.point, (s,), (jnp.ones_like(s),))[1],
            (p * total,),
            (jnp.ones_like(p),),
        )[1]
        return x, dx * dp, ddx * (total * dp) ** 2 + dx * ddp

    return jax.vmap(one)(times)


def _resolve(jac: jax.Array, twist: jax.Array) -> jax.Array:
    """Joint rates for an end-effector twist (or velocity, for a position-only task):
    J⁻¹ twist where J is square, the minimum-norm Jᵀ (J Jᵀ)⁻¹ twist on a redundant arm
    (more joints than task rows)."""
    if jac.shape[-1] == jac.shape[-2]:
        return jnp.linalg.solve(jac, twist)
    return jac.T @ jnp.linalg.solve(jac @ jac.T, twist)


def solve_task(arm: Arm, rotation, position, q_init, *, iterations: int = 30) -> IKResult:
    """`inverse_kinematics` for the task at `position`: the full pose with `rotation`,
    or the position alone where `rotation` is None (the orientation left free)."""
    free = rotation is None
    target = pose_matrix(jnp.eye(3, dtype=position.dtype) if free else rotation, position)
    return inverse_kinematics(arm, target, q_init, iterations=iterations, position_only=free)


@jax.jit
def _joint_reference(arm, rotation, q_start, positions, velocities, accelerations):
    def solve(q_prev, x):
        result = solve_task(arm, rotation, x, q_prev, iterations=4)
        return result.q, result

    _, ik = jax.lax.scan(solve, q_start, positions)
    rows = 3 if rotation is None else 6  # position only: the orientation follows

    def rates(q, v, a):
        jac = geometric_jacobian(arm, q)[:rows]
        twist = jnp.concatenate([v, jnp.zeros_like(v)])[:rows]
        qd = _resolve(jac, twist)
        accel = jnp.concatenate([a, jnp.zeros_like(a)])[:rows]
        accel = accel - jacobian_dot_qdot(arm, q, qd)[:rows]
        return qd, _resolve(jac, accel)

    qd, qdd = jax.vmap(rates)(ik.q, velocities, accelerations)
    return ik.q, qd, qdd, ik.residual


def _guess(arm: Arm, q_guess) -> jax.Array:
    """The IK start: `q_guess` (rad); by default the notes' configuration on an arm of
    the paper's six joints, zeros on any other."""
    n = arm.num_joints
    if q_guess is None:
        if n != len(PAPER_INITIAL_GUESS_DEG):
            return jnp.zeros(n, arm.dtype)
        return jnp.radians(jnp.asarray(PAPER_INITIAL_GUESS_DEG, arm.dtype))
    guess = jnp.asarray(q_guess, arm.dtype)
    if guess.shape != (n,):
        raise ValueError(
            f"the IK start must have {n} joint angles, one per joint; got shape {guess.shape}"
        )
    return guess


def desired_motion(
    arm: Arm,
    path: Path,
    times,
    horizon: float,
    *,
    rotation=PAPER_ORIENTATION,
    q_guess=None,
    law: str = "quintic",
) -> Desired:
    """θ_d, θ̇_d = J⁻¹ẋ_d, θ̈_d = J⁻¹(ẍ_d - J̇θ̇_d) along the path at `times`.

    IK runs along the samples, each warm-started from the last; the first starts
    from `q_guess` (default: the notes' configuration) with more iterations.

    Args:
        arm: the (nominal) arm.
        path: the path.
        times: (T,) increasing sample times, s.
        horizon: time at which the path ends, s.
        rotation: (3, 3) fixed desired end-effector orientation, or None: the position
            alone is tracked (`check_task`).
        q_guess: (n,) IK start for the first sample.
        law: time law, see `time_law`.

    Returns:
        `Desired` at the samples.
    """
    check_task(arm, rotation)
    times = jnp.asarray(times, arm.dtype)
    rotation = None if rotation is None else jnp.asarray(rotation, arm.dtype)
    x, v, a = jax.jit(cartesian_reference, static_argnums=(3,))(path, times, horizon, law)
    guess = _guess(arm, q_guess)
    first = jax.jit(solve_task)(arm, rotation, x[0], guess)
    q, qd, qdd, residual = _joint_reference(arm, rotation, first.q, x, v, a)
    return Desired(x, v, q, qd, qdd, residual)


def check_task(arm: Arm, rotation) -> None:
    """Raises ValueError unless the arm can follow the task: a full pose (a rotation
    given) needs six joints or more; rotation None tracks the position alone (three
    joints or more)."""
    n = arm.num_joints
    if rotation is not None and n < 6:
        raise ValueError(
            f"an arm of {n} joints cannot hold a full pose along a path: give rotation=None "
            "to track the position alone"
        )
    if n < 3:
        raise ValueError(f"an arm of {n} joints cannot follow a point in space (3 needed)")


def initial_configuration(
    arm: Arm, position=PAPER_INITIAL_POSITION, rotation=PAPER_ORIENTATION, q_guess=None
):
    """IK for the initial end-effector position with the desired orientation (None:
    the position alone)."""
    check_task(arm, rotation)
    guess = _guess(arm, q_guess)
    rotation = None if rotation is None else jnp.asarray(rotation, arm.dtype)
    return solve_task(arm, rotation, jnp.asarray(position, arm.dtype), guess)


INITIAL_ITERATIONS = 40  # the closed loop's IK for its initial configuration


# The closed loop's IK for its initial configuration (`initial_state`), alone.
_initial_solve = jax.jit(functools.partial(solve_task, iterations=INITIAL_ITERATIONS))


def _check_initial(arm: Arm, rotation, position, guess, limit: float) -> None:
    position = _three("initial_position", position)
    rotation = None if rotation is None else jnp.asarray(rotation, arm.dtype)
    result = _initial_solve(arm, rotation, jnp.asarray(position, arm.dtype),
                            jnp.asarray(guess, arm.dtype))  # fmt: skip
    _initial_refused(position, float(result.residual), limit)


def _initial_refused(position: np.ndarray, residual: float, limit: float) -> None:
    if not residual <= limit:
        raise InputError(
            "initial_position",
            f"{position.round(4)} m is out of the arm's reach: IK residual {residual:.3g} "
            "(with this rotation and IK start)",
        )


def ik_tolerance(dtype) -> float:
    """The largest IK residual `make_reference` accepts by default: 1e-8 in float64,
    1e-4 in narrower floats (their rounding alone leaves ~1e-6)."""
    return 1e-8 if jnp.dtype(dtype).itemsize >= 8 else 1e-4


class Reference(NamedTuple):
    """Desired motion on the half-step grid t = k h/2, k = 0 .. 2N, and the start.

    Attributes:
        time: (2N+1,) s.
        position: (2N+1, 3) desired end-effector position, m.
        q, qd, qdd: (2N+1, n) desired joint motion.
        rotation: (3, 3) desired end-effector orientation, or None: the position alone
            is tracked.
        initial_position: (3,) initial end-effector position, m.
        initial_guess: (n,) IK start for the initial configuration.
        made_for: (5,) what it was sampled for (`reference_stamp`): step, horizon,
            record interval, path duration (0: the horizon) and time law; `simulate`
            refuses a reference made for another `SimConfig`.
    """

    time: jax.Array
    position: jax.Array
    q: jax.Array
    qd: jax.Array
    qdd: jax.Array
    rotation: jax.Array | None
    initial_position: jax.Array
    initial_guess: jax.Array
    made_for: jax.Array


def make_reference(
    arm: Arm,
    config: SimConfig,
    path: Path | None = None,
    *,
    rotation=PAPER_ORIENTATION,
    initial_position=PAPER_INITIAL_POSITION,
    initial_guess_deg=None,
    max_residual: float | None = None,
) -> Reference:
    """Samples the desired motion for `config` (IK along the path, once).

    Args:
        arm: the arm whose kinematics the controller uses.
        config: the run's settings.
        path: the path (default: the paper's ABCDEFGHI).
        rotation: (3, 3) desired orientation, held along the path; None to track the
            position alone, the orientation left free (an arm of 3 to 5 joints needs it).
        initial_position: (3,) initial end-effector position, m.
        initial_guess_deg: (n,) IK start for the path's first point, degrees
            (default: the notes' configuration on a 6-joint arm, zeros on others).
        max_residual: largest IK residual accepted (default: `ik_tolerance`).

    Returns:
        The `Reference`.

    Raises:
        ValueError: if the path leaves the workspace (IK residual too large),
            naming the first point out of reach, or the initial position is out of
            reach (the closed loop would start away from it).
    """
    path = paper_path(arm.dtype) if path is None else path
    check_dtypes(arm=arm, path=path)
    check_reference(config)
    n = 2 * config.num_records * config.substeps
    times = np.linspace(0.0, config.horizon, n + 1)
    guess = (
        np.asarray(_guess(arm, None), float)
        if initial_guess_deg is None
        else np.radians(np.asarray(initial_guess_deg, float))
    )
    desired = desired_motion(
        arm,
        path,
        times,
        config.path_duration or config.horizon,
        rotation=rotation,
        q_guess=guess,
        law=config.time_law,
    )
    if max_residual is None:
        max_residual = ik_tolerance(arm.dtype)
    residual = np.asarray(desired.residual)
    out_of_reach = np.flatnonzero(~(residual <= max_residual))
    if out_of_reach.size:
        first = int(out_of_reach[0])
        raise ValueError(
            f"the path leaves the workspace: IK residual {residual[first]:.3g} at t = "
            f"{times[first]:.2f} s, point {np.asarray(desired.position[first]).round(4)} m "
            f"(the first of {out_of_reach.size} samples out of reach)"
        )
    _check_initial(arm, rotation, initial_position, guess, max_residual)
    return Reference(
        time=jnp.asarray(times, arm.dtype),
        position=desired.position,
        q=desired.q,
        qd=desired.qd,
        qdd=desired.qdd,
        rotation=None if rotation is None else jnp.asarray(rotation, arm.dtype),
        initial_position=jnp.asarray(initial_position, arm.dtype),
        initial_guess=jnp.asarray(guess, arm.dtype),
        made_for=jnp.asarray(reference_stamp(config), arm.dtype),
    )


STAMP_FIELDS = ("step", "horizon", "record_interval", "path_duration", "time_law")


def reference_stamp(config: SimConfig) -> np.ndarray:
    """(5,) the settings a reference is sampled for, as numbers (see `Reference.made_for`)."""
    laws = list(TimeLaw)
    return np.array([config.step, config.horizon, config.record_interval,
                     config.path_duration or 0.0, laws.index(config.time_law)])  # fmt: skip


def check_reference_for(reference: Reference, config: SimConfig) -> None:
    """Refuses a reference sampled for another config: by its length always, by its
    settings when they are concrete (outside a trace).

    Raises:
        ValueError: naming the settings that differ.
    """
    samples = 2 * config.num_records * config.substeps + 1
    if reference.time.shape[-1] != samples:
        raise ValueError(
            f"the reference has {reference.time.shape[-1]} samples, this SimConfig needs "
            f"{samples}: make it with make_reference(arm, config) for the same config"
        )
    try:
        stamp = np.asarray(reference.made_for, float)
    except (jax.errors.ConcretizationTypeError, jax.errors.TracerArrayConversionError):
        return  # traced: only the length is known
    expected = reference_stamp(config)
    if stamp.shape[-1:] != expected.shape:
        raise ValueError("the reference's made_for has the wrong shape: use make_reference")

    def text(name, x):
        if name == "time_law":
            return list(TimeLaw)[int(round(x))].value
        return "None" if name == "path_duration" and x == 0 else f"{x:g}"

    differ = [
        f"{name} {text(name, float(np.ravel(a)[0]))} (config: {text(name, b)})"
        for name, a, b in zip(STAMP_FIELDS, np.moveaxis(stamp, -1, 0), expected, strict=True)
        if not np.allclose(a, b, rtol=1e-6, atol=0)
    ]
    if differ:
        raise ValueError(
            f"the reference was made for another SimConfig: {', '.join(differ)}; make it "
            "with make_reference(arm, config) for this config"
        )
