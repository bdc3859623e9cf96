"""The case study's tank: walls, floor and water surface the vehicle collides with.

The recordings' own tank (``recording.json``'s ``tank``: 0.762 x 0.299 m, 0.42 m of water)
is narrower than the vehicle's hull (0.338 m wide), so the capture runs in a declared
arena instead, :data:`CAPTURE_TANK`, a rectangular tank centred in plan on the prey's start
(the episode frame's origin) with the prey at mid-depth. The walls are static boxes that
collide with the vehicle's hull, arm and basket (:data:`VEHICLE_CONTYPE` on those,
:data:`TANK_CONAFFINITY` on the walls) and with nothing of the fish: the prey swims as in
Task 2, which has no walls either; a prey leaving the tank ends the episode.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

TANK_PREFIX = "tank_"
VEHICLE_CONTYPE = 4
"""Collision bit of the vehicle's geoms (their conaffinity: 0 for the hull and arm, the fish's bit for the basket)."""
TANK_CONAFFINITY = VEHICLE_CONTYPE
"""The tank's walls accept the vehicle's bit only (their own contype is 0)."""


@dataclass(frozen=True)
class TankPreset:
    """A rectangular tank (m), centred in plan on the episode frame's origin, the prey's start at mid-depth."""

    length_m: float = 5.0
    """Along the episode frame's x (the prey's start heading)."""
    width_m: float = 5.0
    water_depth_m: float = 2.0
    """Floor to surface; the surface is a lid the vehicle cannot rise through (it stays submerged)."""
    wall_m: float = 0.1

    @property
    def inner_half_m(self) -> np.ndarray:
        """(3,) half-extents of the water volume (m), centred on the origin."""
        return np.array([self.length_m, self.width_m, self.water_depth_m]) / 2

    def contains(self, point_m: np.ndarray) -> bool:
        """Whether ``point_m (3,)`` (episode frame, m) lies in the water."""
        return bool((np.abs(np.asarray(point_m)) < self.inner_half_m).all())


CAPTURE_TANK = TankPreset()
"""The declared arena of the capture (module docstring): 5 x 5 m, 2 m of water."""


def tank_walls(preset: TankPreset = CAPTURE_TANK) -> list[tuple[np.ndarray, np.ndarray]]:
    """The six slabs around the water (floor, surface lid, four walls) as (centre (3,), half-extents (3,)) (m)."""
    inner, wall = preset.inner_half_m, preset.wall_m
    slabs = []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            centre = np.zeros(3)
            centre[axis] = sign * (inner[axis] + wall / 2)
            half = inner + wall
            half[axis] = wall / 2
            slabs.append((centre, half))
    return slabs


def add_tank(spec: mujoco.MjSpec, preset: TankPreset = CAPTURE_TANK) -> None:
    """Append the tank's slabs to ``spec``'s world body (static geoms; after the fish, which keeps its addresses)."""
    for index, (centre, half) in enumerate(tank_walls(preset)):
        spec.worldbody.add_geom(name=f"{TANK_PREFIX}{index}", type=mujoco.mjtGeom.mjGEOM_BOX, size=list(half),
                                pos=list(centre), contype=0, conaffinity=TANK_CONAFFINITY, group=3,
                                rgba=[0.6, 0.7, 0.8, 0.15])
