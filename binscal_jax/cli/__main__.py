"""`python -m binscal_jax.cli`: the `binscal` command."""

import sys

from .main import main

sys.exit(main())
