"""The arm on its vehicle: the scenario's tool error, and the loop's cost beside the fixed arm.

    python benchmarks/uvms.py [--horizon 20] [--step 0.0025] [--speed-horizon 1] [--batches 1,1024]
                              [--json PATH]

Scenario: the paper's arm in a 0.3 m/s current (world x) on `heavy_vehicle_for_paper_arm`
with `heavy_vehicle_thrusters`, trimmed for the arm's start (`trimmed_vehicle`), station
keeping by `station_gains_for`; case 4 over `--horizon` s (the path timed over 1000 s, its
disturbances on after 0.1 s), RK4 at `--step` s (0.0025: RK4's stability watch flags
the free vehicle, whose joints' effective inertia is smaller, at 0.01 s and at 0.005 s).
Three runs: the vehicle held ideally still (the arm on a fixed base), free with the arm's
controller unaware of it ("fixed-base" model), free with its model aware
("vehicle-aware"). Per run: the tool's
world error (RMS, largest), the vehicle's largest offset and tilt, the records whose
allocation saturated, E_f, and whether RK4's stability watch flagged the run
(`integration_limit`).

Speed: `--batches` copies of case 4 over `--speed-horizon` s, the free vehicle-unaware
loop and the held one against the fixed-base loop (`simulate_batch`) on the same arm,
reference and step: compile (trace, lower and compile under jaxarm's options) and run (best
of 3) apart, and the cost per variant-step's ratios. The held loop makes the fixed-base pass
alone (the controller's model is the plant's pass, as on the fixed base) with the vehicle's
states, thrusters and station keeper beside it; the free one adds the whole system's pass and
its 12 x 12 solve: the two ratios part the cost between them.
"""

from __future__ import annotations

import argparse
import importlib.metadata
import json
import time

import jax
import jax.numpy as jnp
import numpy as np

jax.config.update("jax_enable_x64", True)

from _common import best_of, machine  # noqa: E402
from run import git_state  # noqa: E402

import jaxarm as ja  # noqa: E402
from jaxarm import vehicle as jv  # noqa: E402


def system(horizon: float, step: float):
    arm = ja.paper_arm(current_speed=0.3, current_heading=0.0)
    sim = ja.SimConfig(horizon=horizon, step=step, path_duration=1000.0, record_interval=0.05)
    reference = ja.make_reference(arm, sim)
    case = ja.paper_case(4)
    case = case._replace(disturbance=case.disturbance._replace(onset=jnp.asarray(0.1)))
    vehicle = jv.make_vehicle(jv.heavy_vehicle_for_paper_arm(),
                              thrusters=jv.heavy_vehicle_thrusters())  # fmt: skip
    vehicle = ja.sim.trimmed_vehicle(arm, vehicle, ja.initial_state(arm, case, reference).q)
    return arm, sim, reference, case, vehicle, ja.sim.station_gains_for(arm, vehicle)


def timed(fn, *args, repeat=3):
    tic = time.perf_counter()
    lowered = fn.lower(*args)
    compiled = lowered.compile()
    compile_s = time.perf_counter() - tic
    return compile_s, best_of(compiled, *_dynamic(args), repeat=repeat)


def _dynamic(args):
    return [a for a in args if not isinstance(a, (ja.SimConfig, ja.sim.UvmsConfig))]


def scenario(horizon: float, step: float) -> list[dict]:
    arm, sim, reference, case, vehicle, gains = system(horizon, step)
    cases = ja.stack([case])
    rows = []
    for label, settings in (
        ("held", dict(vehicle_motion="held")),
        ("free, fixed-base model", dict(arm_model="fixed-base")),
        ("free, vehicle-aware model", dict(arm_model="vehicle-aware")),
    ):
        config = ja.sim.UvmsConfig(sim=sim, **settings)
        out = ja.sim.simulate_uvms_batch(arm, vehicle, cases, reference, gains, config)
        m = {k: float(np.asarray(v)[0]) for k, v in out.metrics._asdict().items()}
        rows.append(dict(run=label, tool_error_rms=m["e_t"], tool_error_max=m["tool_error_max"],
                         vehicle_offset_max=m["vehicle_offset_max"],
                         tilt_max=m["vehicle_tilt_max"], e_f=m["e_f"],
                         saturation_fraction=m["saturation_fraction"],
                         diverged=bool(m["diverged"]),
                         integration_limit=bool(m["integration_limit"])))  # fmt: skip
        print(
            f"  {label}: tool error RMS {m['e_t']:.4f} m, largest "
            f"{m['tool_error_max']:.4f} m; vehicle offset {m['vehicle_offset_max']:.4f} m, "
            f"tilt {m['vehicle_tilt_max']:.4f} rad; saturated {m['saturation_fraction']:.2f}; "
            f"E_f {m['e_f']:.3f} N; integration limit {bool(m['integration_limit'])}",
            flush=True,
        )
    return rows


def speed(horizon: float, step: float, batches: list[int]) -> list[dict]:
    arm, _, _, case, vehicle, gains = system(horizon, step)
    sim = ja.SimConfig(horizon=horizon, step=step, path_duration=1000.0, record=False)
    reference = ja.make_reference(arm, sim)
    config = ja.sim.UvmsConfig(sim=sim)
    held = ja.sim.UvmsConfig(sim=sim, vehicle_motion="held")
    options = ja.base.compiler_options()
    uvms = jax.jit(ja.sim.vmap_simulate_uvms(False, False), static_argnums=5,
                   compiler_options=options)  # fmt: skip
    fixed = jax.jit(ja.vmap_simulate(batch_arm=False), static_argnums=3,
                    compiler_options=options)  # fmt: skip
    rows = []
    for b in batches:
        cases = ja.stack([case] * b)
        steps = b * sim.num_records * sim.substeps
        c_u, r_u = timed(uvms, arm, vehicle, cases, reference, gains, config, None)
        c_h, r_h = timed(uvms, arm, vehicle, cases, reference, gains, held, None)
        c_f, r_f = timed(fixed, arm, cases, reference, sim, None, None)
        rows.append(dict(batch=b, uvms_compile_s=c_u, uvms_run_s=r_u, held_compile_s=c_h,
                         held_run_s=r_h, fixed_compile_s=c_f, fixed_run_s=r_f,
                         uvms_variant_steps_per_s=steps / r_u,
                         fixed_variant_steps_per_s=steps / r_f, cost_ratio=r_u / r_f,
                         held_cost_ratio=r_h / r_f))  # fmt: skip
        print(
            f"  batch {b}: vehicle-arm compile {c_u:.1f} s, run {r_u:.3f} s; held {c_h:.1f} s, "
            f"{r_h:.3f} s; fixed arm compile {c_f:.1f} s, run {r_f:.3f} s; cost per step "
            f"{r_u / r_f:.2f}x (held {r_h / r_f:.2f}x)",
            flush=True,
        )
    return rows


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--horizon", type=float, default=20.0)
    ap.add_argument("--step", type=float, default=0.0025)
    ap.add_argument("--speed-horizon", type=float, default=1.0)
    ap.add_argument("--batches", default="1,1024")
    ap.add_argument("--json")
    args = ap.parse_args()
    print(machine())
    print(f"scenario: case 4 over {args.horizon:g} s, 0.3 m/s current, RK4 at {args.step:g} s")
    rows = scenario(args.horizon, args.step)
    print(f"speed: case 4 over {args.speed_horizon:g} s, RK4 at {args.step:g} s")
    speeds = speed(args.speed_horizon, args.step, [int(b) for b in args.batches.split(",")])
    if args.json:
        with open(args.json, "w") as f:
            versions = {p: importlib.metadata.version(p) for p in ("jaxarm", "jax", "jaxlib",
                                                                  "numpy")}  # fmt: skip
            json.dump(dict(benchmark="uvms", machine=machine(), git=git_state(),
                           versions=versions, settings=vars(args), scenario=rows,
                           speed=speeds), f, indent=1)  # fmt: skip


if __name__ == "__main__":
    main()
