"""Per-state cost of the plant, recursive against the autodiff oracle, and Pinocchio.

    python benchmarks/dynamics.py [--batches 1,256,1024]
                                  [--functions plant_terms,forward_dynamics,mass_matrix,bias]
                                  [--json PATH]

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
from _tables import add_json_argument, finish, progress, table  # noqa: E402

import jaxarm as ja  # noqa: E402


def hlo_counts(compiled) -> dict[str, int]:
    text = compiled.as_text()
    return {k: text.count(f" {k}(") for k in ("fusion", "dot", "custom-call", "while")}


def closed_loop_step(arm, config):
    """One RK4 step of case 4's closed loop at its initial state, as a function of q."""
    step, case, state = case4_step(arm, config)
    return lambda q: step(case, state._replace(q=q)).q


# Calls take 0.1-50 ms: the best of many is steadier on a shared machine than of five.
REPEAT = 25

# id (for --functions) -> (label, f(module, arm, tau) -> f(q, qd)).
FUNCTIONS = {
    "plant_terms": (
        "all terms (plant_terms)",
        lambda m, arm, tau: lambda q, qd: m.plant_terms(arm, q, qd, qd),
    ),
    "forward_dynamics": (
        "forward_dynamics",
        lambda m, arm, tau: lambda q, qd: m.forward_dynamics(arm, q, qd, tau),
    ),
    "mass_matrix": ("M (mass_matrix)", lambda m, arm, tau: lambda q, qd: m.mass_matrix(arm, q)),
    "bias": (
        "C q̇ + G (dry bias)",
        lambda m, arm, tau: lambda q, qd: m.coriolis_product(arm, q, qd, qd) + m.gravity(arm, q),
    ),
}


def plant_rows(arm, batches, functions, rng) -> list[dict]:
    """One row per function and batch: µs per state and compile s, recursive and autodiff."""
    tau = jnp.zeros(6)
    rows = []
    for name, make in (FUNCTIONS[f] for f in functions):
        for batch in batches:
            q = jnp.asarray(rng.normal(size=(batch, 6)))
            qd = jnp.asarray(rng.normal(size=(batch, 6)))
            row = dict(function=name, batch=batch)
            for label, module in (("recursive", ja), ("autodiff", ja.oracle)):
                tic = time.perf_counter()
                compiled = jax.jit(jax.vmap(make(module, arm, tau))).lower(q, qd).compile()
                row[f"compile_s_{label}"] = time.perf_counter() - tic
                row[f"us_{label}"] = best_of(compiled, q, qd, repeat=REPEAT) / batch * 1e6
            row["speedup"] = row["us_autodiff"] / row["us_recursive"]
            rows.append(row)
            progress(f"{name}, batch {batch}: {row['us_recursive']:.2f} µs per state")
    return rows


def hlo_rows(arm) -> list[dict]:
    """What the optimised HLO of one closed-loop RK4 step holds, per plant."""
    rows = []
    for dynamics in ("recursive", "autodiff"):
        config = ja.SimConfig(horizon=0.05, path_duration=1000.0, dynamics=dynamics)
        q0 = jnp.asarray(np.radians([0.0, 33.15, 26.61, 0.0, 30.23, 0.0]))
        compiled = jax.jit(closed_loop_step(arm, config)).lower(q0).compile()
        rows.append(dict(plant=dynamics, **hlo_counts(compiled)))
    return rows


def pinocchio_rows(arm, rng) -> list[dict] | None:
    """Pinocchio's crba + nonLinearEffects per call from Python (None if not installed)."""
    try:
        import pinocchio as pin
    except ImportError:
        return None
    model = pin.buildModelFromXML(ja.to_urdf(arm))
    data = model.createData()
    qs, qds = rng.normal(size=(2000, 6)), rng.normal(size=(2000, 6))

    def pin_loop():
        for q, qd in zip(qs, qds, strict=True):
            pin.crba(model, data, q)
            pin.nonLinearEffects(model, data, q, qd)

    seconds = best_of(lambda: pin_loop() or jnp.zeros(()), repeat=3)
    return [dict(what="crba + nonLinearEffects, dry arm", us_per_call=seconds / len(qs) * 1e6)]


def measure(batches=(1, 256, 1024), functions=tuple(FUNCTIONS)) -> dict:
    batches = [int(b) for b in batches]
    arm = ja.paper_arm()
    rng = np.random.default_rng(0)
    plant = table(
        "plant", "The plant",
        f"Microseconds per state of jit(vmap(f)) at each batch size (best of {REPEAT} calls) "
        "and the compile time, for the recursive plant (`jaxarm`) and the autodiff oracle "
        "(`jaxarm.oracle`).",
        [("function", "function", ""), ("batch", "batch", "d"),
         ("us_recursive", "recursive (µs/state)", ".2f"),
         ("us_autodiff", "autodiff (µs/state)", ".2f"),
         ("speedup", "autodiff / recursive", ".1f"),
         ("compile_s_recursive", "compile recursive (s)", ".1f"),
         ("compile_s_autodiff", "compile autodiff (s)", ".1f")],
        plant_rows(arm, batches, functions, rng), key=("function", "batch"),
    )  # fmt: skip
    hlo = table(
        "hlo", "One closed-loop step in HLO",
        "What the optimised HLO of one RK4 step of case 4's closed loop holds, per plant.",
        [("plant", "plant", ""), ("fusion", "fusions", "d"), ("dot", "dots", "d"),
         ("custom-call", "custom calls", "d"), ("while", "while loops", "d")],
        hlo_rows(arm), key=("plant",),
    )  # fmt: skip
    tables, notes = [plant, hlo], []
    pin_rows = pinocchio_rows(arm, rng)
    if pin_rows is None:
        notes.append("(pinocchio not installed: `pip install pin` for the comparison)")
    else:
        tables.append(table(
            "pinocchio", "Pinocchio",
            "Pinocchio's rigid-body terms per call from Python, on the URDF of `ja.to_urdf` "
            "(no water), for scale.",
            [("what", "what", ""), ("us_per_call", "µs per call", ".1f")],
            pin_rows, key=("what",),
        ))  # fmt: skip
    return dict(
        benchmark="dynamics",
        settings=dict(batches=batches, functions=list(functions), repeat=REPEAT, dtype="float64"),
        machine=machine(),
        summary="float64; µs per state of jit(vmap(f)); recursive = jaxarm, "
        "autodiff = jaxarm.oracle",
        tables=tables,
        notes=notes,
    )


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--batches", default="1,256,1024")
    parser.add_argument("--functions", default=",".join(FUNCTIONS), help="of: %(default)s")
    add_json_argument(parser)
    args = parser.parse_args()
    functions = args.functions.split(",")
    unknown = [f for f in functions if f not in FUNCTIONS]
    if unknown:
        parser.error(f"unknown function {', '.join(unknown)}")
    finish(measure(args.batches.split(","), functions), args)


if __name__ == "__main__":
    main()
