"""The AUV: Fossen hydrodynamics in MuJoCo, thrusters, navigation sensors with drift, guidance and control."""

from auvsim.vehicle.control import ControlInput, Controller, GuidanceTarget
from auvsim.vehicle.hydro import FossenHydro, rigid_body_mass
from auvsim.vehicle.navigation import DeadReckoningEKF, DriftModel, NavSensors, TerrainCache
from auvsim.vehicle.params import VehicleParams, VehicleParamsError
from auvsim.vehicle.sim import VehicleSim, whole_multiple
from auvsim.vehicle.thrusters import ThrusterSet

__all__ = [
    "ControlInput",
    "Controller",
    "DeadReckoningEKF",
    "DriftModel",
    "FossenHydro",
    "GuidanceTarget",
    "NavSensors",
    "TerrainCache",
    "ThrusterSet",
    "VehicleParams",
    "VehicleParamsError",
    "VehicleSim",
    "rigid_body_mass",
    "whole_multiple",
]
