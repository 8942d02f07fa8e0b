"""Writes docs/effects.md: how much two unstated choices move case 4's metrics over 1000 s.

    python docs/effects.py      (from the repository root; a few minutes on 2 cores)

The sampling of the metrics (every 0.05 s, both ends included, against every RK4 step) and
the added-mass reading (energy-consistent Lagrangian against Morison). The case-2 reading and
the â(0) seed spread are in every `jaxarm reproduce` (table3.md, findings.md).
"""

import time

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

import jaxarm as ja  # noqa: E402

FIELDS = ("e_x", "e_y", "e_z", "e_t", "e_f")


def metrics(arm, config):
    reference = ja.make_reference(arm, config)
    out = ja.simulate_batch(arm, ja.stack([ja.paper_case(4)]), reference, config).metrics
    return {f: float(np.asarray(getattr(out, f))[0]) for f in FIELDS}


tic = time.perf_counter()
arm = ja.paper_arm()
rows = {
    "sampled every 0.05 s (default)": metrics(arm, ja.SimConfig(record=False)),
    "sampled every step (0.01 s)": metrics(arm, ja.SimConfig(record=False, record_interval=0.01)),
    "Morison added mass": metrics(
        ja.paper_arm(added_mass_model="morison"), ja.SimConfig(record=False)
    ),
}
base = rows["sampled every 0.05 s (default)"]
lines = [
    "# Effect of unstated choices on case 4 over 1000 s (float64, RK4 at 0.01 s)",
    "",
    "| run | " + " | ".join(f"E_{f[2:]}" for f in FIELDS) + " | E_t change |",
    "|---|" + "---|" * (len(FIELDS) + 1),
]
for label, m in rows.items():
    change = 100 * (m["e_t"] / base["e_t"] - 1)
    lines.append(
        f"| {label} | " + " | ".join(f"{m[f]:.5g}" for f in FIELDS) + f" | {change:+.2f} % |"
    )
lines += ["", f"{time.perf_counter() - tic:.0f} s of wall time."]
text = "\n".join(lines) + "\n"
with open("docs/effects.md", "w") as f:
    f.write(text)
print(text)
