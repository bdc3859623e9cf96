"""The fish as a MuJoCo model (MJCF): box bones in a head-to-tail chain, 3 hinges per joint.

The first (head) bone carries a free joint; every following bone hangs from the one in
front by three hinges at their shared face (yaw about z: lateral bending; pitch about y;
roll about x), each limited to +-45 deg and driven by a position actuator. Masses follow
the paper's rule: the body's ellipsoid volume (pi/6 x length x height x thickness) at
1000 kg/m^3, split over the bones by bone volume, each bone's inertia that of its box.
The skin mesh is a visual only (no collisions, no mass). The physics settings here are the
paper's preset as the asset needs it to load and hold still; the simulator owns the full
preset (hydrodynamics, control).
"""

from __future__ import annotations

from dataclasses import dataclass
from xml.etree import ElementTree

import numpy as np

from v2sf_data.behavior.profiles import BodyProfiles
from v2sf_sim.assets.skeleton import Bone

WATER_DENSITY = 1000.0
"""kg/m^3 (neutrally buoyant fish)."""


@dataclass(frozen=True)
class ExportPreset:
    """The paper's joint and integration settings, as written into the MJCF."""

    joint_range_deg: float = 45.0
    kp: float = 120.0
    kv: float = 6.0
    armature: float = 0.01
    timestep_s: float = 1 / 120
    integrator: str = "implicitfast"


PAPER_EXPORT = ExportPreset()
HINGE_AXES = {"yaw": (0, 0, 1), "pitch": (0, 1, 0), "roll": (1, 0, 0)}


def body_mass_kg(profiles: BodyProfiles) -> float:
    """The paper's mass rule: 1000 kg/m^3 x pi/6 x L x H x T (H, T: the body's full height and thickness)."""
    length = profiles.body_length_m
    height, thickness = 2 * profiles.half_height_bl.max() * length, 2 * profiles.half_width_bl.max() * length
    return float(WATER_DENSITY * np.pi / 6 * length * height * thickness)


def bone_masses(bones: list[Bone], profiles: BodyProfiles) -> np.ndarray:
    """(n,) kg: the body mass split by bone volume."""
    volumes = np.array([bone.volume for bone in bones])
    return body_mass_kg(profiles) * volumes / volumes.sum()


def _vector(values) -> str:
    return " ".join(f"{float(v):.9g}" for v in values)


def fish_mjcf(fish_id: str, bones: list[Bone], profiles: BodyProfiles, mesh_file: str | None = "mesh.stl",
              preset: ExportPreset = PAPER_EXPORT) -> str:
    """The MJCF text of the fish. ``mesh_file`` (relative to the XML; None for none) is the skin,
    in the same canonical frame as the bones."""
    if len(bones) < 2:
        raise ValueError(f"a fish needs at least 2 bones, got {len(bones)}")
    root = ElementTree.Element("mujoco", model=fish_id)
    ElementTree.SubElement(root, "compiler", angle="radian", autolimits="true")
    ElementTree.SubElement(root, "option", timestep=f"{preset.timestep_s:.9g}", gravity="0 0 0",
                           integrator=preset.integrator)
    ElementTree.SubElement(root, "default").append(
        ElementTree.Element("joint", armature=f"{preset.armature:g}", range=_vector([-np.radians(preset.joint_range_deg),
                                                                                      np.radians(preset.joint_range_deg)])))
    if mesh_file:
        ElementTree.SubElement(ElementTree.SubElement(root, "asset"), "mesh", name="skin", file=mesh_file)
    world = ElementTree.SubElement(root, "worldbody")
    masses = bone_masses(bones, profiles)
    parent, parent_centre = world, np.zeros(3)
    actuated = []
    for index, (bone, mass) in enumerate(zip(bones, masses)):
        centre = np.asarray(bone.centre)
        body = ElementTree.SubElement(parent, "body", name=f"bone_{index:02d}", pos=_vector(centre - parent_centre))
        half = np.asarray(bone.half_extents)
        inertia = mass / 3 * np.array([half[1] ** 2 + half[2] ** 2, half[0] ** 2 + half[2] ** 2, half[0] ** 2 + half[1] ** 2])
        ElementTree.SubElement(body, "inertial", pos="0 0 0", mass=f"{mass:.9g}", diaginertia=_vector(inertia))
        if index == 0:
            ElementTree.SubElement(body, "freejoint", name="root")
            if mesh_file:
                ElementTree.SubElement(body, "geom", name="skin", type="mesh", mesh="skin", pos=_vector(-centre),
                                       contype="0", conaffinity="0", group="1", rgba="0.55 0.6 0.65 0.4")
        else:
            for axis_name, axis in HINGE_AXES.items():
                name = f"joint_{index:02d}_{axis_name}"
                ElementTree.SubElement(body, "joint", name=name, type="hinge", axis=_vector(axis),
                                       pos=_vector([half[0], 0, 0]))
                actuated.append(name)
        ElementTree.SubElement(body, "geom", name=f"bone_{index:02d}", type="box", size=_vector(half),
                               contype="0", conaffinity="0", group="2", rgba="0.9 0.5 0.3 1")
        parent, parent_centre = body, centre
    actuators = ElementTree.SubElement(root, "actuator")
    for name in actuated:
        ElementTree.SubElement(actuators, "position", name=name, joint=name, kp=f"{preset.kp:g}", kv=f"{preset.kv:g}",
                               ctrlrange=_vector([-np.radians(preset.joint_range_deg), np.radians(preset.joint_range_deg)]))
    ElementTree.indent(root)
    return ElementTree.tostring(root, encoding="unicode") + "\n"
