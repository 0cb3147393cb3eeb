"""Tuning of the gains K1-K3 for a time budget (`tune`, optimistix), the experiment to tune
for from figures or a log (`experiment`), and batch sweeps of gain sets and noise seeds
(`sweep`, vmap and `jax.sharding`)."""

from ..lazy import attach

__getattr__, __dir__, __all__ = attach(__name__, ["experiment", "sweep", "tune"])
