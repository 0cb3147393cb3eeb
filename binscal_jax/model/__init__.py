"""The linear error model of the SINS: the closed forms (2)-(13) of the paper, the sampled
controlled loop and the read-outs' responses (`analytic`)."""

from ..lazy import attach

__getattr__, __dir__, __all__ = attach(__name__, ["analytic", "statespace", "window"])
