"""A BlueROV2-class vehicle with a three-joint arm and a basket, added to a MuJoCo spec.

The hull, its mass, inertia, added mass and thrusters follow the public figures of the
BlueROV2 (standard six-thruster frame) and of its T200 thrusters; ``docs/case_study.md``
cites each. The arm and the basket are this project's design (the BlueROV2 carries no
arm as sold): three pitch hinges under the hull's bow carry a rigid open box whose opening
faces the basket frame's +z. Everything here is in metres, kilograms and newtons: the
vehicle does not scale with the fish.

The basket's walls and floor collide with the fish's bones, and the vehicle with the tank's
walls (:mod:`v2sf_sim.rov.tank`); nothing else collides (the fish's bones not with one
another, the hull and the arm not with the fish): in the
combined model (:func:`v2sf_sim.rov.world.combined_model`) the bones get
:data:`FISH_CONTYPE` and the basket's walls :data:`BASKET_CONAFFINITY`, so a fish can only
get into the basket through its opening. The fish alone keeps its non-colliding bones.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from v2sf_sim.rov.tank import VEHICLE_CONTYPE

HULL, BASKET = "rov_hull", "rov_basket"
"""Body names of the hull and the basket."""
ROOT_JOINT = "rov_root"
ARM_JOINTS = ("rov_shoulder", "rov_elbow", "rov_wrist")
"""The arm's hinges, hull to basket, all about the hull's y axis (pitch)."""
THRUSTER_PREFIX = "rov_thruster_"
ACTION_SPACE = "rov"
"""The vehicle's action space (its thrusters, then its arm's targets), as policy files name it."""
ARM_LINKS = ("rov_upper_arm", "rov_forearm")
BASKET_WALL_PREFIX = f"{BASKET}_wall_"
FISH_CONTYPE = 2
"""Collision bit of the fish's bones in the combined model (their conaffinity stays 0: no self-contacts)."""
BASKET_CONAFFINITY = FISH_CONTYPE
"""The basket's walls accept that bit (their own contype stays 0), so they touch the fish's bones only."""
CONTACT_CONDIM = 1
"""Fish-on-basket contacts are frictionless (normal force only; a wet wall on scales): with MuJoCo's default
friction the small fish's bones were spun up against the wall until their drag diverged
(``tests/v2sf_sim/test_rov_world.py``'s push)."""


@dataclass(frozen=True)
class Thruster:
    """One thruster: where it sits on the hull and which way it pushes (hull frame)."""

    position_m: tuple[float, float, float]
    direction: tuple[float, float, float]
    """Unit vector of positive (forward) thrust."""


_H = 1 / np.sqrt(2)
BLUEROV2_THRUSTERS = (
    # four vectored horizontal thrusters at 45 degrees (front right, front left, rear right, rear left), in the
    # plane of the centre of mass (an assumption: surge then does not pitch the hull) ...
    Thruster((0.156, -0.111, 0.0), (_H, _H, 0.0)), Thruster((0.156, 0.111, 0.0), (_H, -_H, 0.0)),
    Thruster((-0.156, -0.111, 0.0), (_H, -_H, 0.0)), Thruster((-0.156, 0.111, 0.0), (_H, _H, 0.0)),
    # ... and two vertical ones on the sides (heave and roll)
    Thruster((0.0, -0.218, 0.0), (0.0, 0.0, 1.0)), Thruster((0.0, 0.218, 0.0), (0.0, 0.0, 1.0)))


@dataclass(frozen=True)
class RovPreset:
    """The vehicle: hull (BlueROV2), thrusters (T200 at 16 V), arm and basket (this project's)."""

    hull_size_m: tuple[float, float, float] = (0.457, 0.338, 0.254)
    """Length x width x height of the BlueROV2 frame."""
    hull_mass_kg: float = 11.5
    """With its ballast (neutrally buoyant)."""
    hull_inertia_kg_m2: tuple[float, float, float] = (0.16, 0.16, 0.16)
    added_mass_kg: tuple[float, float, float] = (5.5, 12.7, 14.57)
    """Surge, sway, heave added mass (Wu 2018's identified BlueROV2 values)."""
    added_inertia_kg_m2: tuple[float, float, float] = (0.12, 0.12, 0.12)
    metacentric_height_m: float = 0.05
    """Centre of buoyancy above the centre of mass (an assumption: the righting couple of the real ballast)."""
    thrusters: tuple[Thruster, ...] = BLUEROV2_THRUSTERS
    thrust_forward_n: float = 51.5
    """T200 at 16 V: 5.25 kgf forward."""
    thrust_reverse_n: float = 40.2
    """T200 at 16 V: 4.1 kgf reverse."""
    shoulder_m: tuple[float, float, float] = (0.24, 0.0, 0.0)
    """The shoulder hinge, at the bow (hull frame)."""
    link_length_m: float = 0.18
    link_mass_kg: float = 0.25
    link_thickness_m: float = 0.03
    joint_range_deg: tuple[float, float, float] = (90.0, 135.0, 135.0)
    """Each arm hinge is limited to +- this (shoulder, elbow, wrist)."""
    arm_kp_n_m_rad: tuple[float, float, float] = (12.0, 6.0, 3.0)
    arm_kv_n_m_s_rad: tuple[float, float, float] = (2.4, 1.2, 0.6)
    arm_armature_kg_m2: float = 0.01
    basket_inner_m: tuple[float, float, float] = (0.24, 0.24, 0.14)
    """Inside of the basket: length and width of the opening, depth."""
    basket_wall_m: float = 0.006
    basket_mass_kg: float = 0.4
    basket_contact_margin_m: float = 0.01
    """The basket's walls push on a fish's bone from this far off (MuJoCo's geom margin): with none, a bone
    struck at about 1 m/s went 4-14 mm into the 6 mm wall and some passed through."""

    @property
    def n_thrusters(self) -> int:
        return len(self.thrusters)

    @property
    def arm_range_rad(self) -> np.ndarray:
        """(3,) +- limit of each arm hinge (rad)."""
        return np.radians(self.joint_range_deg)


BLUEROV2 = RovPreset()


def _box(body, name: str, half: np.ndarray, pos=(0.0, 0.0, 0.0), rgba=(0.2, 0.3, 0.8, 1.0)) -> None:
    """A massless box of the vehicle, colliding with the tank's walls (:mod:`v2sf_sim.rov.tank`)."""
    body.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_BOX, size=list(half), pos=list(pos), contype=VEHICLE_CONTYPE,
                  conaffinity=0, group=1, rgba=list(rgba), density=0.0)


def _body(parent, name: str, pos, mass_kg: float, half: np.ndarray, inertia=None):
    """A body at its box's centre with its own mass (inertia: the box's, unless given)."""
    body = parent.add_body(name=name, pos=list(pos))
    body.explicitinertial = True
    body.mass = mass_kg
    body.ipos = [0.0, 0.0, 0.0]
    body.inertia = list(inertia if inertia is not None else
                        mass_kg / 3 * np.array([half[1] ** 2 + half[2] ** 2, half[0] ** 2 + half[2] ** 2,
                                                half[0] ** 2 + half[1] ** 2]))
    return body


def basket_walls(preset: RovPreset = BLUEROV2) -> list[tuple[np.ndarray, np.ndarray]]:
    """The basket's five walls as (centre (3,), half-extents (3,)) in the basket frame (m): a bottom and four
    sides around the inside, the opening at +z."""
    inner, wall = np.asarray(preset.basket_inner_m), preset.basket_wall_m
    half = inner / 2
    bottom = (np.array([0.0, 0.0, -half[2] - wall / 2]), np.array([half[0] + wall, half[1] + wall, wall / 2]))
    walls = [bottom]
    for axis in (0, 1):
        for sign in (-1.0, 1.0):
            centre = np.zeros(3)
            centre[axis] = sign * (half[axis] + wall / 2)
            extent = np.array([half[0] + wall, half[1] + wall, half[2]])
            extent[axis] = wall / 2
            walls.append((centre, extent))
    return walls


def basket_outer_half(preset: RovPreset = BLUEROV2) -> np.ndarray:
    """(3,) half-extents of the basket's outer box (m), centred at the inside's centre plus half a wall down."""
    inner, wall = np.asarray(preset.basket_inner_m), preset.basket_wall_m
    return np.array([inner[0] / 2 + wall, inner[1] / 2 + wall, inner[2] / 2 + wall / 2])


def add_rov(spec: mujoco.MjSpec, preset: RovPreset = BLUEROV2) -> None:
    """Append the vehicle to ``spec`` (after whatever it holds: the fish keeps its dof, body and actuator
    addresses): the hull on a free joint, its thrusters as motors on sites (ctrl in newtons), the arm's
    position drives (ctrl in rad)."""
    hull_half = np.asarray(preset.hull_size_m) / 2
    hull = _body(spec.worldbody, HULL, (0.0, 0.0, 0.0), preset.hull_mass_kg, hull_half, preset.hull_inertia_kg_m2)
    hull.add_freejoint(name=ROOT_JOINT)
    _box(hull, HULL, hull_half, rgba=(0.15, 0.25, 0.7, 0.6))
    for index, thruster in enumerate(preset.thrusters):
        hull.add_site(name=f"{THRUSTER_PREFIX}{index}", pos=list(thruster.position_m), size=[0.02, 0, 0])
        spec.add_actuator(name=f"{THRUSTER_PREFIX}{index}", target=f"{THRUSTER_PREFIX}{index}",
                          trntype=mujoco.mjtTrn.mjTRN_SITE, gear=list(thruster.direction) + [0.0, 0.0, 0.0],
                          ctrlrange=[-preset.thrust_reverse_n, preset.thrust_forward_n], ctrllimited=True)
    link_half = np.array([preset.link_length_m / 2, preset.link_thickness_m / 2, preset.link_thickness_m / 2])
    parent, anchor = hull, np.asarray(preset.shoulder_m)
    for joint, link in zip(ARM_JOINTS[:2], ARM_LINKS):
        body = _body(parent, link, anchor + np.array([link_half[0], 0.0, 0.0]), preset.link_mass_kg, link_half)
        body.add_joint(name=joint, type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 1, 0], pos=[-link_half[0], 0, 0])
        _box(body, link, link_half, rgba=(0.7, 0.7, 0.7, 1.0))
        parent, anchor = body, np.array([link_half[0], 0.0, 0.0])
    outer = basket_outer_half(preset)
    centre = anchor + np.array([outer[0], 0.0, 0.0])
    basket = _body(parent, BASKET, centre, preset.basket_mass_kg, outer)
    basket.add_joint(name=ARM_JOINTS[2], type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 1, 0], pos=[-outer[0], 0, 0])
    for index, (wall_centre, wall_half) in enumerate(basket_walls(preset)):
        _box(basket, f"{BASKET_WALL_PREFIX}{index}", wall_half, wall_centre, rgba=(0.9, 0.8, 0.2, 0.8))
        spec.geom(f"{BASKET_WALL_PREFIX}{index}").conaffinity = BASKET_CONAFFINITY
        spec.geom(f"{BASKET_WALL_PREFIX}{index}").margin = preset.basket_contact_margin_m
        spec.geom(f"{BASKET_WALL_PREFIX}{index}").condim = CONTACT_CONDIM
    basket.add_site(name=BASKET, pos=[0.0, 0.0, 0.0], size=[0.01, 0, 0])
    for joint, limit, kp, kv in zip(ARM_JOINTS, preset.arm_range_rad, preset.arm_kp_n_m_rad, preset.arm_kv_n_m_s_rad):
        spec.joint(joint).range = [-limit, limit]
        spec.joint(joint).armature = preset.arm_armature_kg_m2
        actuator = spec.add_actuator(name=joint, target=joint, trntype=mujoco.mjtTrn.mjTRN_JOINT,
                                     ctrlrange=[-limit, limit], ctrllimited=True)
        actuator.set_to_position(kp=kp, kv=kv)
