"""GUAM Lift+Cruise vehicle model and baseline controller in JAX (see ``sim.py`` for the SITL-facing API)."""

from sitl.vehicle.config import VehicleConfig, load_vehicle_config
from sitl.vehicle.controller import ControllerState, Gains, Reference
from sitl.vehicle.dynamics import ActuatorCommand, VehicleState, step
from sitl.vehicle.environment import WindState
from sitl.vehicle.params import VehicleParams, make_params
from sitl.vehicle.sim import Observation, SimState, VehicleSim, sim_step

__all__ = [
    "ActuatorCommand",
    "ControllerState",
    "Gains",
    "Observation",
    "Reference",
    "SimState",
    "VehicleConfig",
    "VehicleParams",
    "VehicleSim",
    "VehicleState",
    "WindState",
    "load_vehicle_config",
    "make_params",
    "sim_step",
    "step",
]
