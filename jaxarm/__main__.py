"""`python -m jaxarm ...` runs the command line, as `jaxarm ...` does."""

from .cli import entry

entry()
