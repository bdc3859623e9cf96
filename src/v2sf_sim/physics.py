"""The physics preset and the fish as a MuJoCo model ready to simulate.

Every physical setting of the simulator lives in :class:`PhysicsPreset` (one documented
place); the asset's MJCF (:mod:`v2sf_sim.assets.mjcf`) gives the geometry and masses only.

The paper's position drive (kp 120 N m/rad, kv 6 N m s/rad, armature 0.01 kg m^2) is a set
of absolute numbers: for a 12 g fry they are ~10^6 times stiffer than its bones can
follow at dt = 1/120 s, and the armature outweighs its bones' inertia by 10^5, so that
the joints barely feel the water. Here the drive is the same for every fish *relative to
its own inertia*: each joint's gain is ``kp = (2 pi f_n)^2 I`` with ``I`` the effective
inertia of that joint in the free-floating body (``1 / (M^-1)_jj`` at the rest pose), the
damping keeps the paper's ratio ``kv / kp = 6 / 120 = 0.05 s``, and the armature is a
fraction of ``I``. With ``f_n`` = 8 Hz the drive follows tail beats up to ~5 Hz and
``2 pi f_n dt`` = 0.42 keeps the explicit stiffness term stable at dt = 1/120 s.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import mujoco
import numpy as np

from v2sf_sim.assets.export import MESH_STL, MJCF_FILE, SKELETON_FILE


@dataclass(frozen=True)
class PhysicsPreset:
    """The simulator's physics, the same for every method and every fish."""

    timestep_s: float = 1 / 120
    """Physics step (the paper's)."""
    decimation: int = 4
    """Physics steps per control step: control at 30 Hz, the rate of every behaviour signal."""
    integrator: str = "implicitfast"
    """Euler and RK4 blow up on light bones with actuator damping; implicitfast does not."""
    joint_range_deg: float = 45.0
    """Every hinge (yaw, pitch, roll) is limited to +- this; actions are scaled to it."""
    drive_natural_hz: float = 8.0
    """Natural frequency of every joint's position drive on its own effective inertia."""
    drive_time_constant_s: float = 6.0 / 120.0
    """kv / kp: the paper's 6 / 120."""
    armature_fraction: float = 0.1
    """Joint armature as a fraction of the joint's effective inertia."""
    wet_armature_fraction: float = 0.1
    """In water (a fluid model with added mass): every hinge of a joint gets at least this fraction of the
    largest inertia its hinges move, so that a roll hinge, which moves no water, is not left light beside
    a yaw drive tuned on the water it moves."""
    blowup_joint_speed_rad_s: float = 200.0
    """A joint faster than this (or a non-finite state) ends the episode as a blow-up."""


PAPER_PHYSICS = PhysicsPreset()
WATER_DENSITY = 1000.0
"""kg/m^3: the fish are neutrally buoyant in fresh water."""
INTEGRATORS = {"implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST, "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
               "euler": mujoco.mjtIntegrator.mjINT_EULER, "rk4": mujoco.mjtIntegrator.mjINT_RK4}
ROOT_DOF = 6
"""Degrees of freedom of the free head bone (linear then angular) before the hinges."""


@dataclass(frozen=True)
class FishModel:
    """A fish's MuJoCo model with the preset applied, and what the simulator needs to read it."""

    fish_id: str
    model: mujoco.MjModel
    body_length_m: float
    mass_kg: float
    bone_body_ids: np.ndarray
    """(n_bones,) MuJoCo body ids, head first."""
    lateral_actuators: np.ndarray
    """(n_bones - 1,) actuator indices of the yaw hinges (lateral bending), head to tail."""
    lateral_dofs: np.ndarray
    """(n_bones - 1,) dof indices of the same hinges."""
    yaw_joint_ids: np.ndarray
    """(n_bones - 1,) joint ids of the same hinges (their anchors lie on the midline)."""
    snout_offset_m: np.ndarray
    """(3,) the snout in the head bone's frame."""
    tail_offset_m: np.ndarray
    """(3,) the caudal-fin base in the last bone's frame."""
    bones: tuple[dict, ...]
    """The bones of ``skeleton.json`` (centre and half-extents in the canonical frame)."""
    fins: dict | None
    """``skeleton.json``'s ``fins`` report (per fin: made, length_bl, height_bl, or the reason it was not);
    ``None`` for an asset older than the fins."""
    mesh_path: Path
    preset: PhysicsPreset
    nv: int = -1
    """The fish's own degrees of freedom: dofs ``0 .. nv - 1`` of ``model`` (the fish comes first in a model that
    holds more, :mod:`v2sf_sim.rov`); -1: all of them."""
    nu: int = -1
    """The fish's own actuators: ``0 .. nu - 1`` of ``model``; -1: all of them."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "nv", self.model.nv if self.nv < 0 else self.nv)
        object.__setattr__(self, "nu", self.model.nu if self.nu < 0 else self.nu)

    @property
    def n_bones(self) -> int:
        return len(self.bone_body_ids)

    @property
    def joint_range_rad(self) -> float:
        return float(np.radians(self.preset.joint_range_deg))

    @cached_property
    def lateral_qpos(self) -> np.ndarray:
        """(n_bones - 1,) qpos addresses of the yaw hinges, head to tail."""
        return self.model.jnt_qposadr[self.yaw_joint_ids]

    def com_xy(self, data: mujoco.MjData) -> np.ndarray:
        """(2,) the whole fish's centre of mass seen from above (m)."""
        return data.subtree_com[self.bone_body_ids[0], :2]

    def head_velocity_xy(self, data: mujoco.MjData) -> np.ndarray:
        """(2,) the head bone's velocity seen from above (m/s)."""
        return data.qvel[:2]

    def yaw_rate(self, data: mujoco.MjData) -> float:
        """The head bone's turning rate about the world z axis (rad/s)."""
        return data.xmat[self.bone_body_ids[0], 6:9] @ data.qvel[3:6]  # local angular velocity -> world z

    def lateral_angles(self, data: mujoco.MjData) -> np.ndarray:
        """(n_bones - 1,) the yaw-hinge angles (rad), head to tail."""
        return data.qpos[self.lateral_qpos]

    def bone_poses(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        """Each bone's centre (n_bones, 3) (m) and orientation (n_bones, 4) (w, x, y, z), head first (copies)."""
        return data.xpos[self.bone_body_ids].copy(), data.xquat[self.bone_body_ids].copy()

    def bent_pose(self, lateral_rad: np.ndarray) -> np.ndarray:
        """(nq,) the rest pose with the yaw hinges at ``lateral_rad (n_bones - 1,)`` (rad)."""
        qpos = self.model.qpos0.copy()
        qpos[self.lateral_qpos] = lateral_rad
        return qpos

    @staticmethod
    def turned(qpos: np.ndarray, angle_rad: float) -> np.ndarray:
        """``qpos`` with the free head bone turned by ``angle_rad`` about the world z axis (in place, returned)."""
        quaternion = np.empty(4)
        mujoco.mju_mulQuat(quaternion, np.array([np.cos(angle_rad / 2), 0.0, 0.0, np.sin(angle_rad / 2)]), qpos[3:7])
        qpos[3:7] = quaternion
        return qpos

    @staticmethod
    def shifted(qpos: np.ndarray, offset_xy: np.ndarray) -> np.ndarray:
        """``qpos`` with the free head bone moved by ``offset_xy (2,)`` (m) (in place, returned)."""
        qpos[:2] += offset_xy
        return qpos

    def gliding(self, velocity_xy: np.ndarray) -> np.ndarray:
        """(nv,) the joint velocities of a body gliding unbent at ``velocity_xy (2,)`` (m/s)."""
        qvel = np.zeros(self.model.nv)
        qvel[:2] = velocity_xy
        return qvel

    def midline(self, data: mujoco.MjData) -> np.ndarray:
        """(n_bones + 1, 2) the top-view midline of ``data`` (m): snout, the yaw-hinge anchors, caudal-fin base."""
        head, tail = self.bone_body_ids[0], self.bone_body_ids[-1]
        return np.vstack([(data.xpos[head] + data.xmat[head].reshape(3, 3) @ self.snout_offset_m)[:2],
                          data.xanchor[self.yaw_joint_ids, :2],
                          (data.xpos[tail] + data.xmat[tail].reshape(3, 3) @ self.tail_offset_m)[:2]])


def effective_joint_inertia(model: mujoco.MjModel, added_mass: np.ndarray | None = None,
                            downstream: bool = False) -> np.ndarray:
    """(nv,) inertia each dof feels at the rest pose (kg m^2 for hinges): in the free-floating body,
    1 / (M^-1)_jj, or with ``downstream`` that of everything the dof moves with the rest held, M_jj.
    ``added_mass`` (nv, nv): the water's added inertia in the same coordinates, if any."""
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    mass_matrix = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, mass_matrix)
    if added_mass is not None:
        mass_matrix += added_mass
    return np.diag(mass_matrix).copy() if downstream else 1.0 / np.diag(np.linalg.inv(mass_matrix))


def apply_preset(model: mujoco.MjModel, preset: PhysicsPreset = PAPER_PHYSICS, added_mass: np.ndarray | None = None
                 ) -> None:
    """Set the integration options and the size-relative drives, armature and limits of ``model`` in place.

    ``added_mass`` (nv, nv): a fluid model's added inertia at the rest pose. In water each drive is tuned on
    what its joint actually swings, body and water behind it with the rest held (``M_jj``), not on the free
    body's ``1 / (M^-1)_jj``: against a large added mass the free-body tuning lags the wave by up to 170
    degrees (``docs/simulation.md``); every hinge of a joint then gets ``wet_armature_fraction`` of the
    largest of its hinges' inertias as armature at least."""
    model.opt.timestep = preset.timestep_s
    model.opt.integrator = INTEGRATORS[preset.integrator]
    model.opt.gravity[:] = 0.0
    model.opt.density, model.opt.viscosity = 0.0, 0.0
    hinges = np.arange(ROOT_DOF, model.nv)
    model.dof_armature[hinges] = 0.0
    own = effective_joint_inertia(model)[hinges]
    moved, armature = own, preset.armature_fraction * own
    if added_mass is not None:
        moved = effective_joint_inertia(model, added_mass, downstream=True)[hinges]
        joint = model.dof_bodyid[hinges]  # a joint's three hinges hang from one body
        largest = np.array([moved[joint == body].max() for body in joint])
        armature = np.maximum(armature, preset.wet_armature_fraction * largest)
    model.dof_armature[hinges] = armature
    kp = (2 * np.pi * preset.drive_natural_hz) ** 2 * (moved + preset.armature_fraction * own)
    limit = np.radians(preset.joint_range_deg)
    model.jnt_range[1:] = (-limit, limit)
    dof_of_actuator = model.jnt_dofadr[model.actuator_trnid[:, 0]]
    gains = kp[dof_of_actuator - ROOT_DOF]
    model.actuator_gainprm[:, 0] = gains
    model.actuator_biasprm[:, :3] = np.column_stack([np.zeros_like(gains), -gains, -preset.drive_time_constant_s * gains])
    model.actuator_ctrlrange[:] = (-limit, limit)


def load_fish_model(asset_dir: str | os.PathLike, preset: PhysicsPreset = PAPER_PHYSICS) -> FishModel:
    """The fish of an asset folder (``fish.xml``, ``skeleton.json``, ``mesh.stl``) with ``preset`` applied."""
    asset_dir = Path(asset_dir)
    for name in (MJCF_FILE, SKELETON_FILE, MESH_STL):
        if not (asset_dir / name).is_file():
            raise FileNotFoundError(f"{asset_dir}: no {name}; make the fish's asset with `v2sf-data assets` "
                                    f"or `v2sf-data build` first")
    skeleton = json.loads((asset_dir / SKELETON_FILE).read_text())
    model = mujoco.MjModel.from_xml_path(str(asset_dir / MJCF_FILE))
    apply_preset(model, preset)
    bones = tuple(skeleton["bones"])
    names = [f"bone_{index:02d}" for index in range(len(bones))]
    body_ids = np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name) for name in names])
    yaw = np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"joint_{index:02d}_yaw")
                    for index in range(1, len(bones))])
    actuators = np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, f"joint_{index:02d}_yaw")
                          for index in range(1, len(bones))])
    if (body_ids < 0).any() or (yaw < 0).any() or (actuators < 0).any():
        raise ValueError(f"{asset_dir / MJCF_FILE}: bones or yaw hinges are not named as the asset export names "
                         f"them (bone_NN, joint_NN_yaw); remake the asset")
    length = float(skeleton["body_length_m"])
    head, tail = np.asarray(bones[0]["centre_m"]), np.asarray(bones[-1]["centre_m"])
    return FishModel(
        fish_id=str(skeleton["fish_id"]), model=model, body_length_m=length, mass_kg=float(skeleton["mass_kg"]),
        bone_body_ids=body_ids, lateral_actuators=actuators, lateral_dofs=model.jnt_dofadr[yaw], yaw_joint_ids=yaw,
        snout_offset_m=np.array([length / 2 - head[0], 0.0, 0.0]),
        tail_offset_m=np.array([-length / 2 - tail[0], 0.0, 0.0]),
        bones=bones, fins=skeleton.get("fins"), mesh_path=asset_dir / MESH_STL, preset=preset)
