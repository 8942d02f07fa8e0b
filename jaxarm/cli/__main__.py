"""`python -m jaxarm.cli ...` runs the command line, as `jaxarm ...` does."""

from . import entry

entry()
