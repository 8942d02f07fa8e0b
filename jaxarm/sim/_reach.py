"""`check_reach`: a path, and the initial position, refused where the arm cannot reach
them, before a reference is sampled or anything runs."""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from ..base._dtypes import check_dtypes
from ..base._errors import InputError
from ..physics._arm import Arm
from ._path import (
    INITIAL_ITERATIONS,
    PAPER_INITIAL_POSITION,
    PAPER_ORIENTATION,
    _guess,
    _initial_refused,
    check_task,
    ik_tolerance,
    solve_task,
)
from ._segments import Path, _three, paper_path

REACH_SAMPLES = 1024  # points of a path `check_reach` solves the IK at
REACH_ITERATIONS = 10  # Newton steps at each, warm-started from the one before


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
