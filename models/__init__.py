"""qcar physics: quarter-car models, roads, ISO 2631-1 comfort, simulation.

This package never imports :mod:`optimizer`.
"""
from .scenario import Scenario
from .simulate import Simulation, simulate
from .stationary import stationary_rms
from .vehicle import MODELS, QC2, SEAT3, VehicleModel, get_model

__all__ = ["MODELS", "QC2", "SEAT3", "Scenario", "Simulation", "VehicleModel",
           "get_model", "simulate", "stationary_rms"]
