"""Where the fixed RK4 step stands against its stability limit, per case, plant and step.

    python benchmarks/stiffness.py [--horizon 5] [--steps 0.01,0.005,0.0025]
                                   [--diameters 0.2,0.192] [--cases 1,2,4] [--out FILE.md]

Each run integrates the closed loop (plant of link diameter d, controller's model on the
paper's 0.2 m arm) with classical RK4 and, at every step, estimates the stiffness the step
meets from its own stages: for ẋ = λx the first two stages give k2 - k1 = (hλ/2) k1, so
z = 2‖q̈(stage 2) - q̈(stage 1)‖ / ‖q̈(stage 1)‖ is |hλ| of the mode that dominates the joint
accelerations. RK4 is stable on the negative real axis while |hλ| < 2.785. A smooth run
crosses that in a few isolated steps (the first ones, the disturbance's onset: a kink
of the sat moves through a step); a run whose stiff mode is beyond the step's reach stays
there: numerical chattering, bounded by the sat, never flagged diverged, and its metrics
change with the rounding of the device layout (docs/sweeps.md).

Prints one row per run: the fraction of steps past 2.785, the longest streak of
consecutive such steps, the largest z, and whether the run stayed finite.
"""

from __future__ import annotations

import argparse

import jax
import jax.numpy as jnp
import numpy as np

jax.config.update("jax_enable_x64", True)

import jaxarm as ja  # noqa: E402

RK4_REAL_STABILITY = 2.785  # |R(z)| = 1 on the negative real axis of classical RK4


def stiffness_trace(step, plant, case, reference, model, horizon):
    """(n,) z per RK4 step, and the final joint speeds."""
    config = ja.SimConfig(horizon=horizon, step=step, record=False)
    state0 = ja.initial_state(plant, case, reference)
    fs0 = (state0.qd - reference.qd[0]) + case.gains.c0 * (state0.q - reference.q[0])
    f = lambda u, x: ja.loop_dynamics(plant, case, config, fs0, u, x, model_arm=model)[0]
    grid = lambda i: (reference.time[i], (reference.q[i], reference.qd[i], reference.qdd[i]))
    add = lambda x, k, a: jax.tree.map(lambda p, q: p + a * q, x, k)

    def one(x, j):
        start, middle, end = grid(2 * j), grid(2 * j + 1), grid(2 * j + 2)
        k1 = f(start, x)
        k2 = f(middle, add(x, k1, step / 2))
        k3 = f(middle, add(x, k2, step / 2))
        k4 = f(end, add(x, k3, step))
        x = jax.tree.map(lambda p, a, b, c, d: p + step / 6 * (a + 2 * b + 2 * c + d),
                         x, k1, k2, k3, k4)  # fmt: skip
        size = jnp.linalg.norm(k1.qd)
        z = 2 * jnp.linalg.norm(k2.qd - k1.qd) / jnp.where(size > 0, size, 1.0)
        return x, z

    last, z = jax.lax.scan(one, state0, jnp.arange(round(horizon / step)))
    return z, last.qd


def longest_streak(over: np.ndarray) -> int:
    best = current = 0
    for beyond in over:
        current = current + 1 if beyond else 0
        best = max(best, current)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--horizon", type=float, default=5.0)
    ap.add_argument("--steps", default="0.01,0.005,0.0025")
    ap.add_argument("--diameters", default="0.2,0.192")
    ap.add_argument("--cases", default="1,2,4")
    ap.add_argument("--out")
    args = ap.parse_args()
    model = ja.paper_arm()
    trace = jax.jit(stiffness_trace, static_argnums=(0, 5))
    lines = [
        f"RK4 against its stability limit: {args.horizon:g} s of the paper's scenario, "
        "controller's model on the 0.2 m arm, plant of link diameter d; z = |hλ| estimated "
        f"from each step's first two stages, RK4 stable for z < {RK4_REAL_STABILITY}.",
        "",
        "| step (s) | d (m) | case | steps past 2.785 | longest streak | largest z | finite |",
        "|---|---|---|---|---|---|---|",
    ]
    for step in (float(s) for s in args.steps.split(",")):
        config = ja.SimConfig(horizon=args.horizon, step=step, record=False)
        reference = ja.make_reference(model, config)
        for d in (float(x) for x in args.diameters.split(",")):
            for k in (int(c) for c in args.cases.split(",")):
                z, qd = trace(step, ja.paper_arm(link_diameter=d), ja.paper_case(k),
                              reference, model, args.horizon)  # fmt: skip
                z = np.asarray(z)
                over = z > RK4_REAL_STABILITY
                lines.append(
                    f"| {step:g} | {d:g} | {k} | {over.mean():.1%} | {longest_streak(over):,} "
                    f"| {z.max():.2f} | {bool(np.isfinite(np.asarray(qd)).all())} |"
                )
                print(lines[-1], flush=True)
    text = "\n".join(lines) + "\n"
    if args.out:
        with open(args.out, "w") as f:
            f.write(text)


if __name__ == "__main__":
    main()
