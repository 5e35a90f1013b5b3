"""The nodes an in-memory run needs, built by their own packages."""

from __future__ import annotations

from fleet.options import RunOptions
from scenario.schema import Scenario
from gcs.build import build_ground_control, leader_trajectory
from sim.build import build_physics
from sim.physics import Physics
from vehicles.build import build_vehicle
from vehicles.node import VehicleNode
from gcs.leader import GroundControl

__all__ = ["leader_trajectory", "physics_for", "vehicle_for", "ground_control_for"]


def physics_for(s: Scenario, options: RunOptions) -> Physics:
    return build_physics(s, options.seed, options.fleet_id)


def vehicle_for(s: Scenario, name: str, options: RunOptions) -> VehicleNode:
    return build_vehicle(s, name, options.fleet_id, options.gains, options.controller, options.quantization)


def ground_control_for(s: Scenario, options: RunOptions) -> GroundControl:
    return build_ground_control(s, options.fleet_id)
