"""Simulated records: clean increments of a bench (`simulate`) and of moving trajectories
(`trajectory`), with the sensor error model applied; many seeds of one bench at once
(`montecarlo`)."""

from ..lazy import attach

__getattr__, __dir__, __all__ = attach(__name__, ["montecarlo", "simulate", "trajectory"])
