"""The error models of the controlled SINS on a bench:

- `analytic`: the paper's error equations (2)-(13), the sampled loop, the read-outs' responses.
- `statespace`: a linear-Gaussian state-space model of a record through the loops, and its fit.
- `window`: the window read-out's error covariance under that fitted state-space model.
"""

from ..lazy import attach

__getattr__, __dir__, __all__ = attach(__name__, ["analytic", "statespace", "window"])
