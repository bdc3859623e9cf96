"""The fish and the vehicle in one MuJoCo model, stepped together under one fluid model.

The combined model is the fish's own MJCF with the vehicle (:mod:`v2sf_sim.rov.vehicle`)
appended, so the fish keeps dofs ``0 .. fish.nv - 1``, its bodies and its actuators
``0 .. fish.nu - 1``; the physics preset is applied to the fish alone and its tuned
values (armature, limits, drives) copied into the combined model, so the fish's part is
the same model bit for bit. The fish's bone boxes collide with the basket's walls and
floor (:data:`~v2sf_sim.rov.vehicle.FISH_CONTYPE`), frictionless, with MuJoCo's default
soft contacts and a 1 cm margin; the vehicle's boxes collide with the tank's walls, floor
and surface (:mod:`v2sf_sim.rov.tank`); nothing else collides. The water:

- the fish: the ``panel`` model, unchanged but for its speed guard (:data:`PREY_PANELS`): the guard
  clipped the fish's velocity every physics step while the basket pushed it faster than
  1.5 BL/s, and that fight with the contact diverged; pushed, the fish moves as fast as
  the wall;
- the vehicle: the same panel kernel on the faces of its boxes (hull, arm links, basket;
  the panel model's own coefficients, each face cut into ``panels_per_edge``^2 panels so
  that turning drags too), the hull's added mass as armature of its free joint (the
  linear dofs of a free joint are world-frame, so surge and sway share their mean; heave
  and the turning ones are the hull's own), and the righting couple of its buoyancy
  above its centre of mass (gravity and buoyancy cancel otherwise: the model has no
  gravity, as for the fish).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import mujoco
import numba
import numpy as np

from v2sf_sim.assets.export import MJCF_FILE
from v2sf_sim.hydrodynamics import DEFAULT_HYDRODYNAMICS, Hydrodynamics, PanelHydrodynamics, library
from v2sf_sim.hydrodynamics.panel import PANEL_ARRAYS, PAPER_PANELS, Panels, _panel_drag
from v2sf_sim.physics import PAPER_PHYSICS, FishModel, PhysicsPreset, load_fish_model
from v2sf_sim.rov.vehicle import (ARM_JOINTS, ARM_LINKS, BASKET, BLUEROV2, CONTACT_CONDIM, FISH_CONTYPE, HULL,
                                  ROOT_JOINT, THRUSTER_PREFIX, RovPreset, add_rov, basket_outer_half)
from v2sf_sim.rov.tank import CAPTURE_TANK, TankPreset, add_tank
from v2sf_sim.simulator import FishSimulator

GRAVITY_M_S2 = 9.81
PANELS_PER_EDGE = 4
"""Each face of the vehicle's boxes is cut into this many x this many panels."""
ROV_MAX_SPEED_M_S = np.inf
"""The panel kernel's speed cap is the fish's guard; the vehicle has none."""
SUPPORTED_HYDRODYNAMICS = ("panel",)
PREY_PANELS = replace(PAPER_PANELS, max_speed_bl_s=np.inf)
"""The fish's panel model in the combined world: the paper's, without the centre-of-mass speed guard (module
docstring)."""


def box_panels(half: np.ndarray, centre: np.ndarray, per_edge: int = PANELS_PER_EDGE) -> tuple[np.ndarray, ...]:
    """The faces of a box of half-extents ``half (3,)`` centred at ``centre (3,)`` (m, body frame), each cut into
    ``per_edge``^2 panels: centres (p, 3), outward normals (p, 3), areas (p,)."""
    centres, normals, areas = [], [], []
    grid = (np.arange(per_edge) + 0.5) / per_edge * 2 - 1
    for axis in range(3):
        u, v = [k for k in range(3) if k != axis]
        area = (2 * half[u] / per_edge) * (2 * half[v] / per_edge)
        for sign in (-1.0, 1.0):
            for a in grid:
                for b in grid:
                    point = np.array(centre, dtype=float)
                    point[axis] += sign * half[axis]
                    point[u] += a * half[u]
                    point[v] += b * half[v]
                    normal = np.zeros(3)
                    normal[axis] = sign
                    centres.append(point)
                    normals.append(normal)
                    areas.append(area)
    return np.array(centres), np.array(normals), np.array(areas)


@numba.njit(nogil=True, cache=True)
def _righting(xmat, xfrc, hull, couple_n_m):  # pragma: no cover - compiled
    """Add the buoyancy couple ``couple (z_hull x e_z)`` (N m) to the hull's applied torque."""
    zx, zy = xmat[hull, 2], xmat[hull, 5]  # the hull's z axis in the world (third column)
    xfrc[hull, 3] += couple_n_m * zy
    xfrc[hull, 4] -= couple_n_m * zx


if library.LIBRARY is not None:
    from v2sf_sim.hydrodynamics.library import STEP1, STEP2

    @numba.njit(nogil=True)
    def _capture_steps(model, datas, active, steps, xipos, xmat, cvel, com, qvel, xfrc, fish, vehicle, couple,
                       guarded):  # pragma: no cover - compiled
        for _ in range(steps):
            for e in range(datas.shape[0]):
                if not active[e]:
                    continue
                STEP1(model, datas[e])
                guarded[e] += _panel_drag(xipos[e], xmat[e], cvel[e], com[e][fish[0]], qvel[e], fish[1], fish[2],
                                          fish[3], fish[4], fish[5], fish[6], fish[7], fish[8], fish[9], xfrc[e])
                _panel_drag(xipos[e], xmat[e], cvel[e], com[e][vehicle[0]], qvel[e], vehicle[1], vehicle[2],
                            vehicle[3], vehicle[4], vehicle[5], vehicle[6], vehicle[7], vehicle[8], vehicle[9], xfrc[e])
                _righting(xmat[e], xfrc[e], vehicle[0], couple)
                STEP2(model, datas[e])


class CaptureHydrodynamics:
    """The fish's panel model and the vehicle's (module docstring) on one combined model."""

    name = "panel+rov"
    version = "1.0"

    def __init__(self, fish: FishModel, rov: RovPreset = BLUEROV2) -> None:
        self.fish_water = PanelHydrodynamics(fish, PREY_PANELS)
        model = fish.model
        self._model = model
        names = (HULL,) + ARM_LINKS + (BASKET,)
        body_ids = np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name) for name in names], np.int64)
        boxes = [np.asarray(rov.hull_size_m) / 2] + [
            np.array([rov.link_length_m, rov.link_thickness_m, rov.link_thickness_m]) / 2] * 2 + [basket_outer_half(rov)]
        centres = [np.zeros(3)] * 3 + [np.array([0.0, 0.0, -rov.basket_wall_m / 2])]
        parts = [box_panels(half, centre) for half, centre in zip(boxes, centres)]
        self.panels = Panels(bone=np.concatenate([np.full(len(p[2]), i, np.int64) for i, p in enumerate(parts)]),
                             centre_m=np.vstack([p[0] for p in parts]), normal=np.vstack([p[1] for p in parts]),
                             area_m2=np.concatenate([p[2] for p in parts]))
        coefficients, caps = PAPER_PANELS.kernel_constants(ROV_MAX_SPEED_M_S, model.opt.timestep)
        self.vehicle_arguments = (int(body_ids[0]), body_ids, model.body_mass[body_ids].copy(),
                                  model.body_inertia[body_ids].copy(), self.panels.bone, self.panels.centre_m,
                                  self.panels.normal, self.panels.area_m2, coefficients, caps)
        rov_mass = float(model.body_subtreemass[body_ids[0]])
        self.couple_n_m = rov_mass * GRAVITY_M_S2 * rov.metacentric_height_m
        """Buoyancy x metacentric height: the righting couple per unit of sin(tilt) (N m)."""
        self._views = library.BatchViews(PANEL_ARRAYS)

    def vehicle_drag(self, data: mujoco.MjData) -> None:
        """Write the vehicle's drag and righting couple of ``data``'s state (after ``mj_step1``) into its
        ``xfrc_applied``."""
        root, *constants = self.vehicle_arguments
        _panel_drag(data.xipos, data.xmat, data.cvel, data.subtree_com[root], data.qvel, *constants, data.xfrc_applied)
        _righting(data.xmat, data.xfrc_applied, root, self.couple_n_m)

    def physics_step(self, data: mujoco.MjData) -> int:
        mujoco.mj_step1(self._model, data)
        capped = self.fish_water.drag(data)
        self.vehicle_drag(data)
        mujoco.mj_step2(self._model, data)
        return capped

    def advance(self, data: Sequence[mujoco.MjData], steps: int, active: np.ndarray | None = None) -> np.ndarray:
        """As :meth:`PanelHydrodynamics.advance`, for the fish and the vehicle together."""
        active = library.active_mask(active, len(data))
        if not library.compiled():
            return library.python_steps(self, data, steps, active)
        addresses, *arrays = self._views(data)
        guarded = np.zeros(len(data), np.int64)
        _capture_steps(self._model._address, addresses, active, steps, *arrays, self.fish_water.drag_arguments,
                       self.vehicle_arguments, self.couple_n_m, guarded)
        return guarded


def combined_model(asset_dir: str | os.PathLike, rov: RovPreset = BLUEROV2,
                   preset: PhysicsPreset = PAPER_PHYSICS, tank: TankPreset = CAPTURE_TANK) -> FishModel:
    """The fish of ``asset_dir``, the vehicle and the tank in one model (module docstring), as the fish's
    :class:`FishModel` whose ``nv`` and ``nu`` mark the fish's part."""
    fish = load_fish_model(asset_dir, preset)
    spec = mujoco.MjSpec.from_file(str(Path(asset_dir) / MJCF_FILE))
    for index in range(len(fish.bone_body_ids)):
        spec.geom(f"bone_{index:02d}").contype = FISH_CONTYPE
        spec.geom(f"bone_{index:02d}").condim = CONTACT_CONDIM
    add_rov(spec, rov)
    add_tank(spec, tank)
    model = spec.compile()
    alone = fish.model
    model.opt.timestep, model.opt.integrator = alone.opt.timestep, alone.opt.integrator
    model.opt.gravity[:] = alone.opt.gravity
    model.opt.density, model.opt.viscosity = alone.opt.density, alone.opt.viscosity
    model.dof_armature[:alone.nv] = alone.dof_armature
    model.jnt_range[:alone.njnt] = alone.jnt_range
    model.actuator_gainprm[:alone.nu] = alone.actuator_gainprm
    model.actuator_biasprm[:alone.nu] = alone.actuator_biasprm
    model.actuator_ctrlrange[:alone.nu] = alone.actuator_ctrlrange
    root = model.jnt_dofadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, ROOT_JOINT)]
    surge_sway = float(np.mean(rov.added_mass_kg[:2]))
    model.dof_armature[root:root + 6] = (surge_sway, surge_sway, rov.added_mass_kg[2]) + tuple(rov.added_inertia_kg_m2)
    return replace(fish, model=model, nv=alone.nv, nu=alone.nu)


class CaptureSimulator(FishSimulator):
    """:class:`~v2sf_sim.simulator.FishSimulator` on the combined model: the fish's actuators are set by
    :meth:`step` as ever, the vehicle's (thrust in N, arm targets in rad) by :meth:`set_vehicle_controls`
    before it; a blow-up is the fish's or the vehicle's (an arm hinge or the hull turning faster than the
    preset's joint-speed limit)."""

    def __init__(self, asset_dir: str | os.PathLike, n_envs: int = 1, hydrodynamics: str = DEFAULT_HYDRODYNAMICS,
                 preset: PhysicsPreset = PAPER_PHYSICS, threads: int | None = None, rov: RovPreset = BLUEROV2,
                 tank: TankPreset = CAPTURE_TANK) -> None:
        if hydrodynamics not in SUPPORTED_HYDRODYNAMICS:
            raise ValueError(f"the ROV capture runs under {', '.join(SUPPORTED_HYDRODYNAMICS)} hydrodynamics only, "
                             f"got {hydrodynamics!r}")
        self.rov, self.tank = rov, tank
        super().__init__(asset_dir, n_envs, hydrodynamics, preset, threads)
        model = self.model
        self.root_qpos = int(model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, ROOT_JOINT)])
        self.root_dof = int(model.jnt_dofadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, ROOT_JOINT)])
        arm = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name) for name in ARM_JOINTS]
        self.arm_qpos, self.arm_dofs = model.jnt_qposadr[arm].copy(), model.jnt_dofadr[arm].copy()
        self.thrusters = np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, f"{THRUSTER_PREFIX}{i}")
                                   for i in range(rov.n_thrusters)])
        self.arm_actuators = np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, name) for name in ARM_JOINTS])
        self.hull_body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, HULL)
        self.basket_body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, BASKET)
        self.basket_site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, BASKET)

    def _load(self, asset_dir: str | os.PathLike, preset: PhysicsPreset) -> FishModel:
        return combined_model(asset_dir, self.rov, preset, self.tank)

    def _make_hydrodynamics(self, name: str) -> Hydrodynamics:
        return CaptureHydrodynamics(self.fish, self.rov)

    def _blown_up(self, data: mujoco.MjData) -> bool:
        limit = self.preset.blowup_joint_speed_rad_s
        return super()._blown_up(data) or bool(np.abs(data.qvel[self.fish.nv + 3:]).max(initial=0.0) > limit)

    def set_vehicle_controls(self, thrust_n: np.ndarray, arm_rad: np.ndarray) -> None:
        """Every environment's thrust ``(n_envs, n_thrusters)`` (N, clipped to the T200's limits) and arm targets
        ``(n_envs, 3)`` (rad, clipped to the hinges' ranges), held through the next :meth:`step`."""
        thrust = np.clip(np.asarray(thrust_n, float).reshape(self.n_envs, self.rov.n_thrusters),
                         -self.rov.thrust_reverse_n, self.rov.thrust_forward_n)
        limit = self.rov.arm_range_rad
        arm = np.clip(np.asarray(arm_rad, float).reshape(self.n_envs, len(ARM_JOINTS)), -limit, limit)
        for index, data in enumerate(self.data):
            data.ctrl[self.thrusters] = thrust[index]
            data.ctrl[self.arm_actuators] = arm[index]

    def place_vehicle(self, index: int, position_m: np.ndarray, yaw_rad: float, arm_rad: np.ndarray) -> None:
        """Put environment ``index``'s hull at ``position_m (3,)`` turned by ``yaw_rad`` about z, still, with the arm
        at ``arm_rad (3,)`` (and its targets there); the fish is left as it is."""
        data = self.data[index]
        data.qpos[self.root_qpos:self.root_qpos + 3] = position_m
        data.qpos[self.root_qpos + 3:self.root_qpos + 7] = (np.cos(yaw_rad / 2), 0.0, 0.0, np.sin(yaw_rad / 2))
        data.qpos[self.arm_qpos] = arm_rad
        data.qvel[self.fish.nv:] = 0.0
        data.ctrl[self.arm_actuators] = arm_rad
        data.ctrl[self.thrusters] = 0.0
        mujoco.mj_forward(self.model, data)
