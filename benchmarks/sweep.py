"""Sweep throughput: variant-steps per second, vmapped, one at a time, and Pinocchio + NumPy.

    python benchmarks/sweep.py [--batches 1,64,256,1024] [--horizon 0.5]
                               [--dtypes float64,float32] [--single 8] [--pinocchio 2]
                               [--config sweeps/robustness.toml]
                               [--dynamics recursive,autodiff] [--json PATH]

The runs are those of a sweep config (default: the robustness sweep, whose
plant and model arms differ), with the disturbance onset moved to mid-horizon
so that τ_d and F_ext act. Each batch size runs in its own process (so its peak
memory, ru_maxrss, is its own; it includes XLA's compile) through the sweep's
own jit(shard_map(vmap(simulate))) chunk, compiled ahead of time; run times are
the best of up to 3 runs (fewer when a run takes over 5 s). "one at a time" is jit(simulate) on
each run in a Python loop. "Pinocchio + NumPy" is the same closed loop (law
(24) or (13), RK4 at the same step) with the rigid body from Pinocchio's
crba / nonLinearEffects / joint Jacobians on the URDF of `ja.to_urdf`, the
strip-theory hydrodynamics and the controller in NumPy; its metrics are
compared with jaxarm's for the same runs. Compile time dominates short runs.
`--dynamics` lists the plants to run the vmapped rows with: "recursive" (the
package's) and "autodiff" (the oracle, `SimConfig(dynamics="autodiff")`), side by
side in one run; the other rows use the first.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)


def _setup(config_path: str, horizon: float, runs: int, float64: bool, dynamics: str):
    """The sweep config for `runs` runs over `horizon` s, and its `Variants`."""
    import dataclasses

    import jax

    jax.config.update("jax_enable_x64", float64)
    import jax.numpy as jnp

    import jaxarm as ja

    config = ja.sweep.load_sweep_config(config_path)
    params = dict(config.params)
    params["onset"] = ja.variants.Distribution("fixed", value=horizon / 2)
    config = config._replace(
        variants=max(1, math.ceil(runs / len(config.controllers))),
        chunk=runs,
        params=params,
        sim=dataclasses.replace(config.sim, horizon=horizon, dynamics=dynamics),
    )
    dtype = jnp.float64 if float64 else jnp.float32
    return config, ja.variants.make_variants(config, seed=0, dtype=dtype)


def _best(fn, budget_s: float = 5.0, repeat: int = 3):
    """(last result, best wall time) of up to `repeat` calls, fewer if they are slow."""
    best, spent = float("inf"), 0.0
    for _ in range(repeat):
        tic = time.perf_counter()
        out = fn()
        elapsed = time.perf_counter() - tic
        best, spent = min(best, elapsed), spent + elapsed
        if spent > budget_s:
            break
    return out, best


def _steps(config) -> int:
    return round(config.sim.horizon / config.sim.step)


def worker_vmap(args) -> dict:
    import jax
    import numpy as np
    from _common import peak_memory_mib

    import jaxarm as ja

    config, variants = _setup(
        args.config, args.horizon, args.batch, args.dtype == "float64", args.dynamics
    )
    reference = ja.make_reference(variants.arm, config.sim)
    chunk = ja.sweep.prepare_chunk(variants, np.arange(args.batch), reference, size=args.batch)
    tic = time.perf_counter()
    compiled = chunk.fn.lower(*chunk.args).compile()
    compile_s = time.perf_counter() - tic
    out, run_s = _best(lambda: jax.block_until_ready(compiled(*chunk.args)))
    return dict(
        compile_s=compile_s,
        run_s=run_s,
        runs=args.batch,
        steps=_steps(config),
        peak_mib=peak_memory_mib(),
        dtype=str(np.asarray(out.e_t).dtype),
        e_t=np.asarray(out.e_t, float)[:64].tolist(),
        diverged=int(np.asarray(out.diverged).sum()),
    )


def worker_single(args) -> dict:
    import jax
    import numpy as np
    from _common import peak_memory_mib

    import jaxarm as ja

    n = max(args.single, args.pinocchio if args.dtype == "float64" else 0)
    config, variants = _setup(args.config, args.horizon, n, args.dtype == "float64", args.dynamics)
    reference = ja.make_reference(variants.arm, config.sim)
    batch = ja.variants.variant_batch(variants, np.arange(n))
    single = ja.simulate_jit

    def run(i):
        case = jax.tree.map(lambda x: x[i], batch.cases)
        plant = batch.arm if batch.model_arm is None else jax.tree.map(lambda x: x[i], batch.arm)
        return plant, single(plant, case, reference, config.sim, batch.model_arm).metrics

    tic = time.perf_counter()
    jax.block_until_ready(run(0)[1])
    compile_s = time.perf_counter() - tic
    _, run_s = _best(lambda: [jax.block_until_ready(run(i)[1]) for i in range(args.single)])
    out = dict(
        compile_s=compile_s - run_s / max(args.single, 1),
        run_s=run_s,
        runs=args.single,
        steps=_steps(config),
        peak_mib=peak_memory_mib(),
    )
    if args.dtype == "float64" and args.pinocchio:
        diffs, pin_s = [], 0.0
        for i in range(args.pinocchio):
            plant, jax_metrics = run(i)
            case = jax.tree.map(lambda x, i=i: np.asarray(x[i]), batch.cases)
            tic = time.perf_counter()
            model = plant if batch.model_arm is None else batch.model_arm
            ours = numpy_closed_loop(plant, model, case, reference, config.sim)
            pin_s += time.perf_counter() - tic
            diffs.append(
                {
                    k: abs(ours[k] - float(getattr(jax_metrics, k)))
                    / max(abs(float(getattr(jax_metrics, k))), 1e-300)
                    for k in ours
                }
            )
        out["pinocchio"] = dict(
            runs=args.pinocchio, run_s=pin_s, steps=_steps(config),
            relative_difference={k: max(d[k] for d in diffs) for k in diffs[0]},
            controllers=[int(c) for c in batch.controller[: args.pinocchio]],
        )  # fmt: skip
    return out


# -- the closed loop in NumPy on Pinocchio ------------------------------------------------


def _skew(v):
    import numpy as np

    return np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


class PinocchioArm:
    """The plant's terms at (q, q̇): rigid body from Pinocchio, water in NumPy.

    Strip theory as in `jaxarm.oracle`: per cylinder the axis point Jacobian is
    affine in ξ, J(ξ) = A + ξ B; buoyancy and added mass are integrated exactly,
    drag by Gauss-Legendre; the Lagrangian added-mass term C_A(q, q̇) q̇ =
    Ṁ_A q̇ - ½ ∇(q̇ᵀ M_A q̇) by central differences of M_A.
    """

    def __init__(self, arm):
        import numpy as np
        import pinocchio as pin

        import jaxarm as ja

        assert arm.added_mass_model == "lagrangian"
        self.pin = pin
        self.model = pin.buildModelFromXML(ja.to_urdf(arm))
        self.model.gravity.linear = np.array([0.0, 0.0, -float(arm.gravity)])
        self.data = self.model.createData()
        self.links = [int(i) for i in arm.cylinder_link]
        self.start = np.asarray(arm.cylinder_start, float)
        self.span = np.asarray(arm.cylinder_end, float) - self.start
        length = np.linalg.norm(self.span, axis=1)
        diameter = np.asarray(arm.cylinder_diameter, float)
        area = np.pi * diameter**2 / 4
        rho, g = float(arm.fluid_density), float(arm.gravity)
        self.mu = rho * float(arm.added_mass_coefficient) * area * length
        self.lift = rho * g * area * length
        self.drag = 0.5 * rho * float(arm.drag_coefficient) * diameter * length
        nodes, weights = np.polynomial.legendre.leggauss(arm.quadrature_points)
        self.xi, self.w = (nodes + 1) / 2, weights / 2

    def cylinders(self, q):
        """Per cylinder (A, B, e): start Jacobian, its slope along the axis, unit axis."""
        import numpy as np

        pin = self.pin
        pin.computeJointJacobians(self.model, self.data, q)
        out = []
        for k, link in enumerate(self.links):
            placement = self.data.oMi[link + 1]
            rot, origin = placement.rotation, placement.translation
            jac = pin.getJointJacobian(
                self.model, self.data, link + 1, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
            )
            start = origin + rot @ self.start[k]
            span = rot @ self.span[k]
            a = jac[:3] - _skew(start - origin) @ jac[3:]
            b = -_skew(span) @ jac[3:]
            out.append((a, b, span / np.linalg.norm(span)))
        return out

    def added_mass(self, q):
        import numpy as np

        total = np.zeros((6, 6))
        for mu, (a, b, e) in zip(self.mu, self.cylinders(q), strict=True):
            ea = e @ a
            ab = a.T @ b
            total += mu * (a.T @ a - np.outer(ea, ea) + 0.5 * (ab + ab.T) + b.T @ b / 3)
        return total

    def added_mass_velocity(self, q, qd, eps=1e-6):
        import numpy as np

        if not np.any(qd):
            return np.zeros(6)
        mdot = (self.added_mass(q + eps * qd) - self.added_mass(q - eps * qd)) / (2 * eps)
        grad = np.array(
            [
                qd @ (self.added_mass(q + eps * d) - self.added_mass(q - eps * d)) @ qd / (2 * eps)
                for d in np.eye(6)
            ]
        )
        return mdot @ qd - 0.5 * grad

    def terms(self, q, qd):
        """M, M_A, nle = C q̇ + G, G, water torque at q̈ = 0, EE position and Jacobian."""
        import numpy as np

        pin, model, data = self.pin, self.model, self.data
        mass = pin.crba(model, data, q)
        mass = np.triu(mass) + np.triu(mass, 1).T
        nle = pin.nonLinearEffects(model, data, q, qd).copy()
        gravity = pin.computeGeneralizedGravity(model, data, q).copy()
        cyl = self.cylinders(q)
        added = np.zeros((6, 6))
        water = np.zeros(6)
        for k, (a, b, e) in enumerate(cyl):
            ea = e @ a
            ab = a.T @ b
            added += self.mu[k] * (a.T @ a - np.outer(ea, ea) + 0.5 * (ab + ab.T) + b.T @ b / 3)
            water -= self.lift[k] * (a[2] + 0.5 * b[2])  # buoyancy at the centre
            va = a @ qd
            va = va - (va @ e) * e
            vn = va[None, :] + self.xi[:, None] * (b @ qd)[None, :]
            force = self.drag[k] * np.linalg.norm(vn, axis=1)[:, None] * vn * self.w[:, None]
            water += a.T @ force.sum(0) + b.T @ (self.xi @ force)
        jac = pin.getJointJacobian(model, data, 6, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[:3]
        position = data.oMi[6].translation.copy()
        water += self.added_mass_velocity(q, qd)  # moves data to nearby configurations
        return dict(
            mass=mass, added=added, nle=nle, gravity=gravity, water=water,
            position=position, jacobian=jac.copy(),
        )  # fmt: skip

    def coriolis_product(self, q, qd, v):
        """Christoffel C(q, q̇) v by polarisation of nonLinearEffects (gravity cancels)."""
        pin = self.pin
        plus = pin.nonLinearEffects(self.model, self.data, q, qd + v)
        minus = pin.nonLinearEffects(self.model, self.data, q, qd - v)
        return (plus - minus) / 4


def numpy_closed_loop(plant_arm, model_arm, case, reference, sim) -> dict:
    """One run of the closed loop in NumPy (Pinocchio for the rigid body); its metrics."""
    import numpy as np

    import jaxarm as ja

    plant = PinocchioArm(plant_arm)
    model = plant if model_arm is plant_arm else PinocchioArm(model_arm)
    g, n, dist = case.gains, case.nominal, case.disturbance
    ref = {k: np.asarray(getattr(reference, k), float) for k in ("time", "q", "qd", "qdd")}
    ref_position = np.asarray(reference.position, float)
    q0 = np.asarray(ja.initial_state(plant_arm, case, reference).q, float)  # the same start
    m = case.dilation0.shape[1]
    alpha2 = g.alpha1 / (2 - g.alpha1)
    fs0 = -ref["qd"][0] + g.c0 * (q0 - ref["q"][0])

    def sig(x, a):
        return np.sign(x) * np.abs(x) ** a

    def sat(s):
        return np.where(np.abs(s) < g.eta_p, np.tanh(s / g.eta_p), np.sign(s))

    def wavelet(s, weight, dil, trans):
        z = (s[:, None] - trans) * dil
        psi = (1 - z**2) * np.exp(-(z**2) / 2)
        act = np.prod(psi, axis=0)
        others = np.prod(np.where(np.eye(6, dtype=bool)[:, :, None], 1.0, psi[None]), axis=1)
        dpsi = z * np.exp(-(z**2) / 2) * (z**2 - 3)
        cot = weight @ s  # (m,)
        grad_a = cot[None, :] * dpsi * (s[:, None] - trans) * others
        grad_b = cot[None, :] * dpsi * (-dil) * others
        return act, grad_a, grad_b

    sizes = dict(q=6, qd=6, ie=6, ir=6, isu=6, w=m * 6, a=6 * m, b=6 * m, delta=1, force=3)
    offsets = np.cumsum([0] + list(sizes.values()))

    def unpack(x):
        return {k: x[offsets[i] : offsets[i + 1]] for i, k in enumerate(sizes)}

    def dynamics(k, x):
        """(ẋ, τ, F_ext, position) at the half-step grid index k."""
        st = unpack(x)
        t = ref["time"][k]
        q, qd = st["q"], st["qd"]
        weight, dil, trans = st["w"].reshape(m, 6), st["a"].reshape(6, m), st["b"].reshape(6, m)
        error, rate = q - ref["q"][k], qd - ref["qd"][k]
        fs = case.use_fs * fs0 * np.exp(-g.phi * t)
        s_c = rate + g.c1 * st["ie"] + g.c2 * st["ir"] - fs
        s = s_c + g.c3 * st["isu"]
        qd_r = qd - s
        qdd_r = (ref["qdd"][k] - g.c1 * sig(error, g.alpha1) - g.c2 * sig(rate, alpha2)
                 - g.phi * fs - g.c3 * sig(s_c, g.alpha3))  # fmt: skip
        pt = plant.terms(q, qd)
        mt = pt if model is plant else model.terms(q, qd)
        act, grad_a, grad_b = wavelet(s, weight, dil, trans)
        tau = (
            n.mass * mt["mass"] @ qdd_r
            + n.coriolis * model.coriolis_product(q, qd, qd_r)
            + n.gravity * mt["gravity"]
            + n.hydro * (mt["water"] + mt["added"] @ qdd_r)
            - case.use_network * weight.T @ act
            - g.k_r * s
            - (g.eps_r + st["delta"][0]) * sat(s)
            - mt["jacobian"].T @ st["force"]
        )
        on = float(t > dist.onset)
        tau_d = on * dist.torque
        f_ext = on * (dist.force + dist.force_amplitude * np.sin(dist.frequency * t + dist.phase))
        rhs = tau + pt["jacobian"].T @ f_ext - tau_d - pt["nle"] - pt["water"]
        qdd = np.linalg.solve(pt["mass"] + pt["added"], rhs)
        l1 = np.abs(s).sum()
        d_delta = g.eta_delta * l1 - g.xi1 * st["delta"][0] if l1 > g.gamma1 else 0.0
        net = case.use_network
        dx = np.concatenate([
            qd, qdd, sig(error, g.alpha1), sig(rate, alpha2), sig(s_c, g.alpha3),
            net * g.eta_w * np.outer(act, s).ravel(), net * g.eta_a * grad_a.ravel(),
            net * g.eta_b * grad_b.ravel(), [d_delta], (mt["jacobian"] @ s) / g.force_gain,
        ])  # fmt: skip
        return dx, tau, f_ext, pt["position"]

    x = np.concatenate([
        q0, np.zeros(24), np.full(m * 6, case.weight0), np.asarray(case.dilation0).ravel(),
        np.full(6 * m, case.translation0), [0.0], np.zeros(3),
    ])  # fmt: skip
    h, sub, records = sim.step, sim.substeps, sim.num_records
    errors, force_errors, taus, times = [], [], [], []

    def record(k, x):
        _, tau, f_ext, position = dynamics(k, x)
        errors.append(position - ref_position[k])
        force_errors.append(f_ext - unpack(x)["force"])
        taus.append(tau)
        times.append(ref["time"][k])

    record(0, x)
    for j in range(records * sub):
        k = 2 * j
        k1 = dynamics(k, x)[0]
        k2 = dynamics(k + 1, x + h / 2 * k1)[0]
        k3 = dynamics(k + 1, x + h / 2 * k2)[0]
        k4 = dynamics(k + 2, x + h * k3)[0]
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        if (j + 1) % sub == 0:
            record(k + 2, x)
    e, fe, tau, t = map(np.asarray, (errors, force_errors, taus, times))
    rms = np.sqrt(np.mean(e**2, axis=0))
    norm = np.linalg.norm(e, axis=1)
    after = t > dist.onset
    return dict(
        e_x=rms[0], e_y=rms[1], e_z=rms[2], e_t=math.sqrt(np.sum(rms**2)),
        e_f=math.sqrt(np.mean(np.sum(fe**2, axis=1))),
        max_error_after_onset=float(norm[after].max()) if after.any() else 0.0,
        peak_torque=float(np.abs(tau).max()),
        torque_variation=float(np.abs(np.diff(tau, axis=0)).sum()),
    )  # fmt: skip


# -- the driver ---------------------------------------------------------------------------


def _spawn(kind: str, args, **extra) -> dict:
    command = [sys.executable, os.path.abspath(__file__), "--worker", kind,
               "--config", args.config, "--horizon", str(args.horizon),
               "--single", str(args.single), "--pinocchio", str(args.pinocchio)]  # fmt: skip
    extra.setdefault("dynamics", args.dynamics.split(",")[0])
    for key, value in extra.items():
        command += [f"--{key}", str(value)]
    proc = subprocess.run(command, capture_output=True, text=True, cwd=ROOT)
    lines = [line for line in proc.stdout.splitlines() if line.startswith("RESULT ")]
    if proc.returncode or not lines:
        raise RuntimeError(f"worker {kind} {extra} failed:\n{proc.stdout}\n{proc.stderr}")
    return json.loads(lines[-1][len("RESULT ") :])


def _row(dtype, how, plant, batch, r) -> dict:
    rate = r["runs"] * r["steps"] / r["run_s"]
    return dict(
        dtype=dtype, how=how, plant=plant, batch=batch, runs=r["runs"],
        compile_s=r.get("compile_s"), run_s=r["run_s"], variant_steps_per_s=rate,
        us_per_variant_step=1e6 / rate, peak_mib=r.get("peak_mib"),
    )  # fmt: skip


def measure(args) -> dict:
    """The vmapped rows (each batch in a process of its own), one at a time, Pinocchio."""
    import numpy as np
    from _machine import describe_in_subprocess, one_line
    from _tables import progress, table

    batches = [int(b) for b in args.batches.split(",")]
    dtypes = args.dtypes.split(",")
    plants = args.dynamics.split(",")
    steps = round(args.horizon / 0.01)
    rows, e_t, pin_result = [], {}, None
    for dtype in dtypes:
        for dynamics in plants:
            for batch in batches:
                r = _spawn("vmap", args, batch=batch, dtype=dtype, dynamics=dynamics)
                e_t.setdefault((dtype, batch), r["e_t"])
                rows.append(_row(dtype, "vmap", dynamics, batch, r))
                progress(f"{dtype}, vmap, batch {batch}, {dynamics}: "
                         f"{rows[-1]['variant_steps_per_s']:,.0f} variant-steps/s")  # fmt: skip
        r = _spawn("single", args, dtype=dtype)
        rows.append(_row(dtype, "one at a time: jit(simulate) in a loop", plants[0], None, r))
        if "pinocchio" in r:
            pin_result = r["pinocchio"]
            rows.append(_row("float64", "Pinocchio + NumPy loop (same law and RK4)", "Pinocchio",
                             None, pin_result))  # fmt: skip
    workload = (
        f"runs of {os.path.relpath(args.config, ROOT)} (controllers interleaved; disturbance "
        f"onset moved to {args.horizon / 2:g} s), {args.horizon:g} s each = {steps} RK4 steps of "
        "0.01 s, metrics only"
    )
    tables = [table(
        "sweep", "Sweep throughput",
        f"Variant-steps per second of the sweep's own compiled chunk (vmap; each batch in a "
        f"process of its own, peak RSS including the compile), of jit(simulate) on one run at "
        f"a time, and of the same closed loop in NumPy on Pinocchio; {workload}.",
        [("dtype", "dtype", ""), ("how", "how", ""), ("plant", "plant", ""),
         ("batch", "batch", "d"), ("runs", "runs", "d"), ("compile_s", "compile (s)", ".1f"),
         ("run_s", "run (s)", ".2f"), ("variant_steps_per_s", "variant-steps/s", ",.0f"),
         ("us_per_variant_step", "µs per variant-step", ",.0f"),
         ("peak_mib", "peak RSS (MiB)", ".0f")],
        rows, key=("dtype", "how", "plant", "batch"),
    )]  # fmt: skip
    if pin_result:
        diff = pin_result["relative_difference"]
        worst = max(diff, key=diff.get)
        tables.append(table(
            "pinocchio_agreement", "Pinocchio + NumPy against jaxarm",
            "The largest relative difference of the metrics between the NumPy closed loop on "
            "Pinocchio and jaxarm, same runs, float64.",
            [("cases", "cases", ""), ("largest", "largest difference", ".1e"),
             ("worst_metric", "in", ""), ("e_t", "E_t", ".1e"), ("e_f", "E_f", ".1e")],
            [dict(cases=",".join(map(str, pin_result["controllers"])), largest=diff[worst],
                  worst_metric=worst, e_t=diff["e_t"], e_f=diff["e_f"])],
            key=("cases",),
        ))  # fmt: skip
    if "float32" in dtypes and "float64" in dtypes:
        batch = max(batches)
        a, b = (e_t.get((d, batch)) for d in ("float64", "float32"))
        if a and b:
            rel = np.abs(np.asarray(b) - np.asarray(a)) / np.abs(np.asarray(a))
            tables.append(table(
                "float32", "float32 against float64",
                "The relative difference in E_t of the same runs in float32 and float64.",
                [("runs", "runs", "d"), ("median", "median", ".1e"),
                 ("largest", "largest", ".1e")],
                [dict(runs=len(a), median=float(np.median(rel)), largest=float(rel.max()))],
                key=("runs",),
            ))  # fmt: skip
    return dict(
        benchmark="sweep",
        settings=dict(batches=batches, horizon=args.horizon, dtypes=dtypes, plants=plants,
                      single=args.single, pinocchio=args.pinocchio,
                      config=os.path.relpath(args.config, ROOT)),
        machine=one_line(describe_in_subprocess()),
        summary=f"workload: {workload}",
        tables=tables,
        notes=[],
    )  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--batches", default="1,64,256,1024", help="comma-separated batch sizes")
    parser.add_argument("--horizon", type=float, default=0.5, help="simulated time per run, s")
    parser.add_argument("--dtypes", default="float64,float32")
    parser.add_argument("--single", type=int, default=8, help="runs one at a time")
    parser.add_argument("--pinocchio", type=int, default=2, help="runs of the NumPy loop")
    parser.add_argument("--config", default=os.path.join(ROOT, "sweeps", "robustness.toml"))
    parser.add_argument("--dynamics", default="recursive,autodiff", help="plants, see above")
    parser.add_argument("--worker", help=argparse.SUPPRESS)
    parser.add_argument("--batch", type=int, help=argparse.SUPPRESS)
    parser.add_argument("--dtype", help=argparse.SUPPRESS)
    parser.add_argument("--json", metavar="PATH", help="also write the result as JSON to PATH")
    args = parser.parse_args()
    sys.path.insert(0, HERE)
    if args.worker:
        result = (worker_vmap if args.worker == "vmap" else worker_single)(args)
        print("RESULT " + json.dumps(result))
        return
    # The driver never starts a JAX backend of its own: on a GPU it would hold the
    # device's memory while the workers run.
    from _tables import finish

    finish(measure(args), args)


if __name__ == "__main__":
    main()
