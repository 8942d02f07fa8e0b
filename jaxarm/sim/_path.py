"""Desired paths: lines and arcs with a smooth time law, mapped to joint space by IK."""

from __future__ import annotations

import dataclasses
import functools
from typing import TYPE_CHECKING, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..base._budget import check_reference
from ..base._dtypes import check_dtypes, float_dtype
from ..base._enums import TimeLaw, choices
from ..base._errors import InputError
from ..physics._arm import Arm
from ..physics._kinematics import (
    IKResult,
    geometric_jacobian,
    inverse_kinematics,
    jacobian_dot_qdot,
    pose_matrix,
)

if TYPE_CHECKING:
    from ._config import SimConfig


@dataclasses.dataclass(frozen=True)
class Path:
    """A path of line and arc segments, traversed once from start to end.

    Segment i is p(u) = origin_i + f(u) radial_i + g(u) lateral_i, u in [0, 1]:
    a line has f = u, g = 0 (radial_i is the whole chord); an arc of signed angle
    sweep_i has f = cos(u sweep_i), g = sin(u sweep_i) about its centre origin_i.

    Attributes:
        origin: (S, 3) line start or arc centre, m.
        radial: (S, 3) line chord, or the arc's start radius vector, m.
        lateral: (S, 3) zero for lines; n x radial for arcs about the unit normal n.
        sweep: (S,) arc angle, rad (0 for lines).
        is_arc: static, (S,) which segments are arcs.
    """

    origin: jax.Array
    radial: jax.Array
    lateral: jax.Array
    sweep: jax.Array
    is_arc: tuple[bool, ...] = dataclasses.field(metadata=dict(static=True))

    def segment_lengths(self) -> jax.Array:
        chord = jnp.linalg.norm(self.radial, axis=-1)
        arc = jnp.asarray(self.is_arc)
        return jnp.where(arc, chord * jnp.abs(self.sweep), chord)

    def length(self) -> jax.Array:
        return jnp.sum(self.segment_lengths())

    def point(self, sigma: jax.Array) -> jax.Array:
        """(3,) the point at arc length sigma (clipped to the path)."""
        lengths = self.segment_lengths()
        ends = jnp.cumsum(lengths)
        index = jnp.clip(jnp.searchsorted(ends, sigma), 0, len(self.is_arc) - 1)
        u = jnp.clip((sigma - (ends[index] - lengths[index])) / lengths[index], 0.0, 1.0)
        arc = jnp.asarray(self.is_arc)[index]
        angle = u * self.sweep[index]
        f = jnp.where(arc, jnp.cos(angle), u)
        g = jnp.where(arc, jnp.sin(angle), 0.0)
        return self.origin[index] + f * self.radial[index] + g * self.lateral[index]


jax.tree_util.register_dataclass(Path)  # static: the fields marked so


def _three(what: str, x) -> np.ndarray:
    """`x` as 3 finite numbers, or ValueError naming `what`."""
    try:
        p = np.asarray(x, float)
    except (TypeError, ValueError):
        p = None
    if p is None or p.shape != (3,) or not np.all(np.isfinite(p)):
        raise ValueError(f"{what} must be 3 finite numbers, got {x!r}")
    return p


def _angle(k: int, x) -> float:
    """`x` as a finite float, or ValueError naming segment `k`'s sweep."""
    try:
        value = None if isinstance(x, str | bytes | bool) else float(np.asarray(x).item())
    except (TypeError, ValueError):
        value = None
    if value is None or not np.isfinite(value):
        raise ValueError(f"path segment {k}: arc sweep must be a finite number (rad), got {x!r}")
    return value


_SEGMENT_FORMS = "('line', start, end) or ('arc', centre, start, normal, sweep)"


def make_path(segments, dtype=None) -> Path:
    """Builds a `Path` from segment descriptions, checking continuity.

    Args:
        segments: sequence of ("line", start, end) or ("arc", centre, start,
            normal, sweep) tuples (points in m, sweep in rad).
        dtype: float dtype.

    Returns:
        The path.

    Raises:
        ValueError: one line naming the segment: no segment at all, an unknown kind, a
            point that is not 3 finite numbers, a zero or non-finite arc normal or
            sweep, a zero-length segment, or a gap between consecutive segments.
    """
    if isinstance(segments, str | bytes) or not hasattr(segments, "__iter__"):
        raise ValueError(f"make_path takes a list of segments {_SEGMENT_FORMS}, got {segments!r}")
    segments = list(segments)
    if not segments:
        raise ValueError(f"make_path needs at least one segment {_SEGMENT_FORMS}, got none")
    rows, arcs, ends = [], [], []
    for k, seg in enumerate(segments):
        kind = seg[0] if isinstance(seg, tuple | list) and seg else None
        size = {"line": 3, "arc": 5}.get(kind) if isinstance(kind, str) else None
        if size is None:
            what = f"unknown kind {kind!r}" if isinstance(kind, str) else f"got {seg!r}"
            raise ValueError(f"path segment {k}: {what} (segments are {_SEGMENT_FORMS})")
        if len(seg) != size:
            raise ValueError(
                f"path segment {k}: a {kind} has {size - 1} values after its kind, got "
                f"{len(seg) - 1} (segments are {_SEGMENT_FORMS})"
            )
        names = ("start", "end") if kind == "line" else ("centre", "start", "normal")
        points = [
            _three(f"path segment {k}: {kind} {name}", x)
            for name, x in zip(names, seg[1 : 1 + len(names)], strict=True)
        ]
        if kind == "line":
            start, end = points
            rows.append((start, end - start, np.zeros(3), 0.0))
            first = start
        else:
            centre, start, normal = points
            sweep = _angle(k, seg[4])
            if not np.linalg.norm(normal) > 0:
                raise ValueError(f"path segment {k}: arc normal must not be zero, got {seg[3]!r}")
            normal = normal / np.linalg.norm(normal)
            radial = start - centre
            if abs(radial @ normal) > 1e-9:
                raise ValueError(
                    f"path segment {k}: arc start is not in the plane normal to its axis"
                )
            lateral = np.cross(normal, radial)
            rows.append((centre, radial, lateral, sweep))
            first = start
            end = centre + np.cos(sweep) * radial + np.sin(sweep) * lateral
        if np.linalg.norm(rows[-1][1]) == 0 or (kind == "arc" and sweep == 0):
            raise ValueError(f"path segment {k} has zero length")
        if ends and np.linalg.norm(first - ends[-1]) > 1e-6:
            raise ValueError(
                f"path segment {k} starts {np.linalg.norm(first - ends[-1]):.3g} m "
                f"from the end of segment {k - 1}"
            )
        ends.append(end)
        arcs.append(kind == "arc")
    dtype = float_dtype(dtype)
    stack = lambda i: jnp.asarray(np.stack([r[i] for r in rows]), dtype)
    return Path(stack(0), stack(1), stack(2), jnp.asarray([r[3] for r in rows], dtype), tuple(arcs))


def paper_path(dtype=None) -> Path:
    """The path ABCDEFGHI of Eq. (33), in the plane Z = 1 m: 16 + 2π m."""
    z = (0.0, 0.0, 1.0)
    return make_path(
        [
            ("line", (10.72, 0, 1), (10.72, -4, 1)),  # AB
            ("arc", (9.72, -4, 1), (10.72, -4, 1), z, -np.pi),  # BCD, through (9.72, -5)
            ("line", (8.72, -4, 1), (8.72, 4, 1)),  # DEF
            ("arc", (7.72, 4, 1), (8.72, 4, 1), z, np.pi),  # FGH, through (7.72, 5)
            ("line", (6.72, 4, 1), (6.72, 0, 1)),  # HI
        ],
        dtype=dtype,
    )


def time_law(t, horizon, kind: str = "quintic"):
    """Fraction of the path done at time t, and its first two derivatives.

    "quintic" (default): 10τ³ - 15τ⁴ + 6τ⁵, C², at rest at both ends.
    "linear": constant speed (jumps in velocity at the ends).
    Outside [0, horizon] the path holds its end: every law is at rest there.
    """
    tau = jnp.clip(t / horizon, 0.0, 1.0)
    moving = (t >= 0) & (t < horizon)
    if kind == "quintic":
        p = tau**3 * (10 - 15 * tau + 6 * tau**2)
        dp = 30 * tau**2 * (1 - tau) ** 2 / horizon
        ddp = 60 * tau * (1 - tau) * (1 - 2 * tau) / horizon**2
        return p, dp, ddp
    if kind == "linear":
        return tau, jnp.where(moving, 1.0 / horizon, 0.0) + 0 * tau, jnp.zeros_like(tau)
    raise ValueError(f"time law must be one of {choices(TimeLaw)}, got {kind!r}")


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


REACH_SAMPLES = 1024  # points of a path `check_reach` solves the IK at
REACH_ITERATIONS = 10  # Newton steps at each, warm-started from the one before
INITIAL_ITERATIONS = 40  # the closed loop's IK for its initial configuration


@functools.partial(jax.jit, static_argnames=("samples",))
def _path_reach(arm, path, rotation, position, guess, samples):
    """(points, arc lengths, IK residual at each, the initial position's residual)."""
    sigma = jnp.linspace(0.0, path.length(), samples)
    points = jax.vmap(path.point)(sigma)
    # the path's start (as `desired_motion` starts, with more steps) and the initial
    # position (as `initial_state` solves it), both from the IK start: one program
    start = lambda x: solve_task(arm, rotation, x, guess, iterations=INITIAL_ITERATIONS)
    first = jax.vmap(start)(jnp.stack([points[0], position]))

    def solve(q_prev, x):
        result = solve_task(arm, rotation, x, q_prev, iterations=REACH_ITERATIONS)
        return result.q, result.residual

    _, residual = jax.lax.scan(solve, first.q[0], points)
    return points, sigma, residual, first.residual[1]


def check_reach(
    arm: Arm,
    path: Path | None = None,
    *,
    rotation=PAPER_ORIENTATION,
    initial_position=PAPER_INITIAL_POSITION,
    initial_guess_deg=None,
    max_residual: float | None = None,
) -> None:
    """Refuses a path or an initial position the arm cannot reach, before a reference
    is sampled or anything runs: the whole path (whatever part a horizon runs) at
    `REACH_SAMPLES` points along its length, each IK warm-started from the one before,
    as `make_reference` does along its samples; the initial position as the closed loop
    solves it. The arguments are `make_reference`'s.

    Raises:
        ValueError: one line naming the first point out of reach (residual above
            `max_residual`, default `ik_tolerance`), or the initial position (an
            `InputError` of parameter "path" or "initial_position"); an IK start that is
            not one angle per joint; a rotation for an arm of fewer than six joints.
    """
    path = paper_path(arm.dtype) if path is None else path
    check_dtypes(arm=arm, path=path)
    check_task(arm, rotation)
    guess = _guess(arm, None if initial_guess_deg is None else np.radians(
        np.asarray(initial_guess_deg, float)))  # fmt: skip
    position = _three("initial_position", initial_position)
    rotation = None if rotation is None else jnp.asarray(rotation, arm.dtype)
    points, sigma, residual, initial = _path_reach(
        arm, path, rotation, jnp.asarray(position, arm.dtype), guess, REACH_SAMPLES
    )
    limit = ik_tolerance(arm.dtype) if max_residual is None else max_residual
    residual = np.asarray(residual)
    out = np.flatnonzero(~(residual <= limit))
    if out.size:
        first = int(out[0])
        raise InputError(
            "path",
            f"leaves the arm's reach: IK residual {residual[first]:.3g} at point "
            f"{np.asarray(points[first]).round(4)} m, {float(sigma[first]):.4g} m along it "
            f"(the first of {out.size} of {len(residual)} points checked out of reach)",
        )
    _initial_refused(position, float(initial), limit)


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
