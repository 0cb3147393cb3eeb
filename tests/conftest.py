import os
import tempfile

import jax

import binscal_jax  # noqa: F401  (enables x64)

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_rank_promotion", "raise")

# Tests never write into the committed figures/ (io.figure_path honours this variable).
if "BINSCAL_FIGURES_DIR" not in os.environ:
    os.environ["BINSCAL_FIGURES_DIR"] = tempfile.mkdtemp(prefix="binscal-figures-")


def pytest_collection_modifyitems(config, items):
    """Run the notebooks (a minute or more each) first: pytest-xdist then fills the other
    core with the short unit tests instead of ending on one long notebook (the suite's wall
    time on 2 cores is set by its tail)."""
    items.sort(key=lambda item: item.get_closest_marker("notebook") is None)
