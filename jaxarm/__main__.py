"""`python -m jaxarm ...` runs the command line, as `jaxarm ...` does."""

import sys

from .cli import main

sys.exit(main())
