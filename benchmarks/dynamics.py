"""Per-state cost of the plant, recursive against the autodiff oracle, and Pinocchio.

    python benchmarks/dynamics.py [--batches 1,256,1024]

Prints, in one run, microseconds per state of jit(vmap(f)) at each batch size for
`jaxarm.plant_terms` / `jaxarm.forward_dynamics` (recursive) beside
`jaxarm.oracle.*` (Jacobians and autodiff), their compile times, Pinocchio's crba +
nonLinearEffects per call from Python on the exported URDF (dry arm), and what the
optimised HLO of one closed-loop RK4 step holds (fusions, dots, custom calls).
"""

from __future__ import annotations

import argparse
import time

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
from _common import best_of, case4_step, machine  # noqa: E402

import jaxarm as ja  # noqa: E402


def hlo_counts(compiled) -> str:
    text = compiled.as_text()
    counts = {k: text.count(f" {k}(") for k in ("fusion", "dot", "custom-call", "while")}
    return ", ".join(f"{v} {k}" for k, v in counts.items())


def closed_loop_step(arm, config):
    """One RK4 step of case 4's closed loop at its initial state, as a function of q."""
    step, case, state = case4_step(arm, config)
    return lambda q: step(case, state._replace(q=q)).q


# Calls take 0.1-50 ms: the best of many is steadier on a shared machine than of five.
REPEAT = 25


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--batches", default="1,256,1024")
    args = parser.parse_args()
    batches = [int(b) for b in args.batches.split(",")]
    arm = ja.paper_arm()
    rng = np.random.default_rng(0)
    tau = jnp.zeros(6)
    functions = {
        "all terms (plant_terms)": lambda m: lambda q, qd: m.plant_terms(arm, q, qd, qd),
        "forward_dynamics": lambda m: lambda q, qd: m.forward_dynamics(arm, q, qd, tau),
        "M (mass_matrix)": lambda m: lambda q, qd: m.mass_matrix(arm, q),
        "C q̇ + G (dry bias)": lambda m: (
            lambda q, qd: m.coriolis_product(arm, q, qd, qd) + m.gravity(arm, q)
        ),
    }
    print(f"machine: {machine()}")
    print(f"float64; µs per state of jit(vmap(f)) (best of {REPEAT} calls), compile in s; "
          "new = jaxarm (recursive), old = jaxarm.oracle (autodiff)\n")  # fmt: skip
    header = " | ".join(f"new / old, batch {b}" for b in batches)
    print(f"| function | {header} | compile new / old |")
    print("|---|" + "---|" * (len(batches) + 1))
    for name, make in functions.items():
        cells, compile_s = [], {}
        for batch in batches:
            q = jnp.asarray(rng.normal(size=(batch, 6)))
            qd = jnp.asarray(rng.normal(size=(batch, 6)))
            times = {}
            for label, module in (("new", ja), ("old", ja.oracle)):
                tic = time.perf_counter()
                compiled = jax.jit(jax.vmap(make(module))).lower(q, qd).compile()
                compile_s.setdefault(label, time.perf_counter() - tic)
                times[label] = best_of(compiled, q, qd, repeat=REPEAT) / batch * 1e6
            cells.append(f"{times['new']:.2f} / {times['old']:.2f}")
        print(f"| {name} | {' | '.join(cells)} | {compile_s['new']:.1f} / {compile_s['old']:.1f} |")
    for dynamics in ("recursive", "autodiff"):
        config = ja.SimConfig(horizon=0.05, path_duration=1000.0, dynamics=dynamics)
        q0 = jnp.asarray(np.radians([0.0, 33.15, 26.61, 0.0, 30.23, 0.0]))
        compiled = jax.jit(closed_loop_step(arm, config)).lower(q0).compile()
        print(
            f"\none closed-loop RK4 step, {dynamics} plant, optimised HLO: {hlo_counts(compiled)}"
        )
    try:
        import pinocchio as pin
    except ImportError:
        print("\n(pinocchio not installed: `pip install pin` for the comparison)")
        return
    model = pin.buildModelFromXML(ja.to_urdf(arm))
    data = model.createData()
    qs, qds = rng.normal(size=(2000, 6)), rng.normal(size=(2000, 6))

    def pin_loop():
        for q, qd in zip(qs, qds, strict=True):
            pin.crba(model, data, q)
            pin.nonLinearEffects(model, data, q, qd)

    seconds = best_of(lambda: pin_loop() or jnp.zeros(()), repeat=3)
    print(f"\nPinocchio crba + nonLinearEffects (dry), per call from Python: "
          f"{seconds / len(qs) * 1e6:.1f} µs")  # fmt: skip


if __name__ == "__main__":
    main()
