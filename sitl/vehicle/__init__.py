"""GUAM Lift+Cruise vehicle model and baseline controller in JAX.

The pure simulator is ``model.py`` (``make_model``, ``hover_state``/``ground_state``, ``sim_step``,
``advance``, ``observe``: model first, state second); ``VehicleSim`` (sim.py) is its jitted wrapper.
"""

from sitl.vehicle.config import VehicleConfig, load_vehicle_config
from sitl.vehicle.controller import ControllerState, Gains, Reference
from sitl.vehicle.dynamics import ActuatorCommand, VehicleState, step
from sitl.vehicle.environment import WindState
from sitl.vehicle.model import (
    Observation,
    SimState,
    VehicleModel,
    advance,
    ground_state,
    hover_state,
    make_model,
    observe,
    sim_step,
)
from sitl.vehicle.params import VehicleParams, make_params
from sitl.vehicle.sim import VehicleSim

__all__ = [
    "ActuatorCommand",
    "ControllerState",
    "Gains",
    "Observation",
    "Reference",
    "SimState",
    "VehicleConfig",
    "VehicleModel",
    "VehicleParams",
    "VehicleSim",
    "VehicleState",
    "WindState",
    "advance",
    "ground_state",
    "hover_state",
    "load_vehicle_config",
    "make_model",
    "make_params",
    "observe",
    "sim_step",
    "step",
]
