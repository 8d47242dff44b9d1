"""Simulation: integrators, the closed loop, the damper test bench, result objects."""

from semiactive.simulation.closed_loop import Plant, resolve, run, simulate
from semiactive.simulation.config import SimulationConfig
from semiactive.simulation.result import SimulationResult

__all__ = ["Plant", "SimulationConfig", "SimulationResult", "resolve", "run", "simulate"]
