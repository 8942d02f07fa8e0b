import jax

# float64 is switched on by the tests, the CLI and the notebooks, never at import.
jax.config.update("jax_enable_x64", True)
