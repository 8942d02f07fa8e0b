"""The paper's arm before and after a change, and a 7-joint arm beside it.

    python benchmarks/arms.py [--trees new=.,old=/path/to/old/checkout] [--rounds 2]
                              [--horizon 2] [--batches 1,1024] [--json PATH]

Each tree (a checkout of jaxarm; `name=path`) is measured in processes of its own, with
`PYTHONPATH` set to it, alternating between the trees for `--rounds` rounds; each figure is
the best over the rounds (the machine's noise only ever slows a run). Per tree, on the
paper's arm, float64: the plant's `forward_dynamics` at batch 1024 (µs per state, best of
5 calls), and the closed loop (case 4 alone at batch 1, cases 1-5 interleaved at larger
batches, RK4 at 0.01 s, metrics only) in variant-steps per second, the best of two runs.
A tree that has `jaxarm.load_urdf` also runs Franka's Panda (7 joints, from
example-robot-data's URDF, a cylinder per link) on a 10 cm path of its own under case 4's
controller sized for it (the path in 3 s, as in tests/test_your_arm.py), at the same step.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def _panda(ja, jnp, np):
    """(arm, reference, case) of the 7-joint arm (see tests/test_your_arm.py)."""
    import importlib.metadata
    import warnings

    path = next(
        str(f.locate())
        for f in importlib.metadata.files("example-robot-data")
        if str(f).endswith("robots/panda_description/urdf/panda.urdf")
    )
    bodies = {
        f"panda_link{i}": [ja.Cylinder((0, 0, -0.05), (0, 0, 0.05), 0.1)] for i in range(1, 8)
    }
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        arm = ja.load_urdf(path, tip="panda_link8", cylinders=bodies)
    ready = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.8])
    pose = np.asarray(ja.forward_kinematics(arm, jnp.asarray(ready)))
    start, rotation = pose[:3, 3], pose[:3, :3]
    corner = start + [0.1, 0.0, 0.0]
    path_ = ja.make_path(
        [("line", start, corner), ("arc", corner + [0, 0.05, 0], corner, (0, 0, 1), np.pi / 2)]
    )
    return arm, path_, dict(rotation=rotation, initial_position=start,
                            initial_guess_deg=np.degrees(ready))  # fmt: skip


def measure(horizon: float, batches: list[int]) -> list[dict]:
    """This process's jaxarm: the rows of every arm it can build."""
    import jax

    jax.config.update("jax_enable_x64", True)
    import jax.numpy as jnp
    import numpy as np

    sys.path.insert(0, str(HERE))
    from _common import best_of

    import jaxarm as ja

    rows = []
    arms = [("paper (6 joints)", ja.paper_arm(), None, {})]
    if hasattr(ja, "load_urdf"):
        arms.append(("Panda (7 joints)", *_panda(ja, jnp, np)))
    for name, arm, path, reference_options in arms:
        n = arm.num_joints if hasattr(arm, "num_joints") else 6  # an older tree: 6
        rng = np.random.default_rng(0)
        q, qd, tau = (jnp.asarray(rng.uniform(-1, 1, (1024, n))) for _ in range(3))
        dynamics = jax.jit(jax.vmap(ja.forward_dynamics, in_axes=(None, 0, 0, 0)))
        per_state = best_of(dynamics, arm, q, qd, tau) / 1024 * 1e6
        rows.append(dict(arm=name, what="forward_dynamics", batch=1024, value=per_state,
                         unit="µs per state"))  # fmt: skip
        config = ja.SimConfig(horizon=horizon, path_duration=1000.0 if path is None else 3.0,
                              record=False)  # fmt: skip
        reference = ja.make_reference(arm, config, path, **reference_options)
        for batch in batches:
            if path is None:  # the paper's cases, as benchmarks/closed_loop.py runs them
                cases = [ja.paper_case(4 if batch == 1 else 1 + k % 5) for k in range(batch)]
            else:  # case 4 sized for the arm (see tests/test_your_arm.py)
                case = ja.paper_case(4, num_joints=n, k_r=1.0)._replace(weight0=jnp.asarray(0.0))
                cases = [case] * batch
            stacked = ja.stack(cases)
            run = jax.jit(ja.vmap_simulate(batch_arm=False), static_argnums=3)
            tic = time.perf_counter()
            compiled = run.lower(arm, stacked, reference, config, None, None).compile()
            compile_s = time.perf_counter() - tic
            seconds = best_of(compiled, arm, stacked, reference, None, None, repeat=2)
            steps = round(horizon / config.step)
            rows.append(dict(arm=name, what="closed_loop", batch=batch,
                             value=batch * steps / seconds, unit="variant-steps/s",
                             compile_s=compile_s))  # fmt: skip
            print(f"  {name}, closed loop at batch {batch}: {rows[-1]['value']:,.0f}", flush=True)
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trees", default="new=.", help="name=path,... (default: %(default)s)")
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--horizon", type=float, default=2.0)
    parser.add_argument("--batches", default="1,1024")
    parser.add_argument("--json")
    parser.add_argument("--worker", help=argparse.SUPPRESS)  # a measuring process's output
    args = parser.parse_args()
    batches = [int(b) for b in args.batches.split(",")]
    if args.worker:
        Path(args.worker).write_text(json.dumps(measure(args.horizon, batches)))
        return
    trees = dict(item.split("=", 1) for item in args.trees.split(","))
    best: dict[tuple, dict] = {}
    for round_ in range(args.rounds):
        for name, tree in trees.items():
            print(f"round {round_ + 1}, {name} ({tree})", flush=True)
            with tempfile.TemporaryDirectory() as tmp:
                out = Path(tmp) / "rows.json"
                env = {**os.environ, "PYTHONPATH": str(Path(tree).resolve())}
                subprocess.run(
                    [sys.executable, __file__, "--worker", str(out), "--horizon",
                     str(args.horizon), "--batches", args.batches],
                    check=True, env=env,
                )  # fmt: skip
                for row in json.loads(out.read_text()):
                    key = (name, row["arm"], row["what"], row["batch"])
                    # a rate is better higher, a time per state lower
                    sign = 1 if row["unit"] == "variant-steps/s" else -1
                    if key not in best or sign * (row["value"] - best[key]["value"]) > 0:
                        best[key] = {**row, "tree": name}
    import jax

    jax.config.update("jax_enable_x64", True)  # as in the workers: the line says so
    sys.path.insert(0, str(HERE))
    from _common import machine

    print(f"\n{machine()}; best of {args.rounds} rounds, horizon {args.horizon:g} s")
    print(f"{'tree':8} {'arm':18} {'what':18} {'batch':>6} {'value':>14}  unit")
    for (tree, arm, what, batch), row in sorted(best.items(), key=lambda kv: kv[0][1:] + kv[0][:1]):
        print(f"{tree:8} {arm:18} {what:18} {batch:6d} {row['value']:14,.2f}  {row['unit']}")
    if args.json:
        Path(args.json).write_text(json.dumps(dict(
            benchmark="arms", machine=machine(), trees=trees, rounds=args.rounds,
            horizon=args.horizon, rows=list(best.values()),
        ), indent=1))  # fmt: skip


if __name__ == "__main__":
    main()
