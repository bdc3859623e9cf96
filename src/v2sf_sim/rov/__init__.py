"""The case study's vehicle: a BlueROV2-class ROV with an arm and a basket, in one model with the prey fish.

:mod:`v2sf_sim.rov.vehicle` builds the vehicle into a MuJoCo spec; :mod:`v2sf_sim.rov.world`
makes the combined model and steps it (:class:`~v2sf_sim.rov.world.CaptureSimulator`).
The task on top is :mod:`v2sf_sim.tasks.rov_capture`.
"""

from v2sf_sim.rov.vehicle import BLUEROV2, RovPreset, Thruster
from v2sf_sim.rov.world import CaptureHydrodynamics, CaptureSimulator, combined_model

__all__ = ["BLUEROV2", "CaptureHydrodynamics", "CaptureSimulator", "RovPreset", "Thruster", "combined_model"]
