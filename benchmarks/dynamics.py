"""Per-state cost of M, C, G, τ_h and forward dynamics, against Pinocchio.

    python benchmarks/dynamics.py [--batch 4096]

Prints microseconds for one jitted state and per state in a vmapped batch, and
in the same run Pinocchio's crba + nonLinearEffects from Python on the exported URDF.
"""

from __future__ import annotations

import argparse

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
from _common import best_of, machine  # noqa: E402

import jaxarm as ja  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--batch", type=int, default=4096)
    args = parser.parse_args()
    arm = ja.paper_arm()
    rng = np.random.default_rng(0)
    q1, qd1 = jnp.asarray(rng.normal(size=6)), jnp.asarray(rng.normal(size=6))
    qb = jnp.asarray(rng.normal(size=(args.batch, 6)))
    qdb = jnp.asarray(rng.normal(size=(args.batch, 6)))
    tau = jnp.zeros(6)
    functions = {
        "M (mass_matrix)": lambda q, qd: ja.mass_matrix(arm, q),
        "C q̇ (coriolis_product)": lambda q, qd: ja.coriolis_product(arm, q, qd, qd),
        "C (coriolis_matrix)": lambda q, qd: ja.coriolis_matrix(arm, q, qd),
        "G (gravity)": lambda q, qd: ja.gravity(arm, q),
        "τ_h (hydrodynamic_torque)": lambda q, qd: ja.hydrodynamic_torque(arm, q, qd, qd),
        "all terms (plant_terms)": lambda q, qd: ja.plant_terms(arm, q, qd, qd),
        "forward_dynamics": lambda q, qd: ja.forward_dynamics(arm, q, qd, tau),
    }
    print(f"machine: {machine()}")
    print(
        "float64; single = one jitted call from Python; "
        f"batch = jit(vmap) over {args.batch} states\n"
    )
    print("| function | single (µs/call) | batched (µs/state) |\n|---|---|---|")
    for name, fn in functions.items():
        single = best_of(jax.jit(fn), q1, qd1, number=200) * 1e6
        batched = best_of(jax.jit(jax.vmap(fn)), qb, qdb, repeat=3) / args.batch * 1e6
        print(f"| {name} | {single:.1f} | {batched:.2f} |")
    try:
        import pinocchio as pin
    except ImportError:
        print("\n(pinocchio not installed: `pip install pin` for the comparison)")
        return
    model = pin.buildModelFromXML(ja.to_urdf(arm))
    data = model.createData()
    qs, qds = np.asarray(qb[:2000]), np.asarray(qdb[:2000])

    def pin_loop():
        for q, qd in zip(qs, qds, strict=True):
            pin.crba(model, data, q)
            pin.nonLinearEffects(model, data, q, qd)

    seconds = min(best_of(lambda: pin_loop() or jnp.zeros(()), repeat=3) for _ in range(1))
    print(
        "| Pinocchio crba + nonLinearEffects (dry, from Python) | "
        f"{seconds / len(qs) * 1e6:.1f} | - |"
    )


if __name__ == "__main__":
    main()
