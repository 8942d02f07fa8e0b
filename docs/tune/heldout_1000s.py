"""Writes docs/tune/heldout_1000s.md: docs/tune/gains.json against Table 2 over the full 1000 s.

    python docs/tune/heldout_1000s.py      (from the repository root; about 7 min here)

The same 6 held-out variants as `jaxarm tune sweeps/tune.toml` (seed 0 + 1000), sat and the
dead zone as printed; only the horizon differs from the report the tuning run writes.
"""

import time

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402

import jaxarm as ja  # noqa: E402

TUNING_SECONDS = 588.0  # wall time of the tuning run that wrote gains.json (docs/tune/log.txt)

tc = ja.tuning.load_tune_config("sweeps/tune.toml")
held = ja.tuning.tuning_problem(
    tc, tc.heldout_variants, tc.heldout_seed_offset, ja.tuning.tuning_config(1.0)
)
start = jax.tree.map(lambda x: x[0], held.cases.gains)
tuned_values = ja.tuning.load_gains("docs/tune/gains.json").gains
tuned = start._replace(**{k: jnp.asarray(v) for k, v in tuned_values.items()})
tic = time.perf_counter()
rows = ja.tuning.compare_gains(held, {"Table 2": start, "tuned": tuned}, 1000.0)
text = ja.tuning.tune_report(
    rows, tc._replace(heldout_horizon=1000.0), tuned, start, TUNING_SECONDS
)
with open("docs/tune/heldout_1000s.md", "w") as f:
    f.write(text)
print(text, f"\n{time.perf_counter() - tic:.0f} s")
