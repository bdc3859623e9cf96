"""``reactive``: Lighthill's elongated-body theory on the fish's own cross-sections, plus drag.

A slender fish moving across its own axis carries water with it: per unit length a
momentum ``m V_perp``, where ``V_perp`` is a section's velocity across the body's
tangent ``tau`` and ``m = beta pi/4 rho depth^2`` its added mass per unit length
(:mod:`~v2sf_sim.hydrodynamics.sections`: the depth includes the dorsal fin and, behind
the fin base, the caudal fin's span). Two things follow (Lighthill 1971, in its
large-amplitude form):

- The water's kinetic energy ``T = 1/2 sum ds m |V_perp|^2`` enters the fish's dynamics as
  added inertia, with the forces that keep energy exact: on each section ``-d(m V_perp)/dt``
  and the Munk moment ``ds m V_perp x V`` (the water's energy turning with the section).
  Tested equal to Lagrange's equations of ``T`` (finite differences of the added mass).
- At the caudal fin's trailing edge the water's momentum is shed into the wake: a force
  ``-(u m V_perp - 1/2 m |V_perp|^2 tau)`` with ``u = V . tau``, applied while the water leaves
  there (``u > 0``, the fish moving head first). Its ``1/2 m w^2`` is most of a real fish's
  thrust, and its power, ``-1/2 u m |V_perp|^2``, is never positive: the wake only takes energy.

How it is computed, and why:

- The acceleration part of ``-d(m V_perp)/dt`` cannot be applied from the last step's
  acceleration: the added mass of a deep-bodied fish is several times its own, and such a
  force feeds back and diverges. It goes into the dynamics instead: between ``mj_step1`` and
  ``mj_step2`` the added inertia ``sum ds J^T m (I - tau tau^T) J`` is added to MuJoCo's mass
  matrix by the composite-rigid-body recursion and the matrix is factorised again, so that
  the constraint solver and the implicit integrator solve with it. Only the velocity
  products (the sections' bias acceleration, the turning of their tangent, the Munk
  moment) are explicit forces.
- Sections lie on the bones' axes (the theory's forces act on the backbone line), about
  three per bone from the snout to the trailing edge.
- A section rolling about the body's axis carries water too (``pi/8 rho (depth/2)^4`` per length,
  a flat section of that span; version 1.2): added to the mass matrix as a rotational inertia
  about the bone's axis, with its gyroscopic couple. Without it a bone's roll moved no water, and
  the light roll directions, coupled to the heavy sideways water, diverged first.
- The added mass is taken the same across both cross-axes (the section's depth sets it
  for vertical motion too, where a flat section's own width would give a smaller value):
  with a small vertical added mass the velocity products couple the bones' light pitch
  and roll hinges to the large sideways momentum of the tail fin, and the explicit step
  diverged within a tenth of a second; fish swim in the horizontal plane, where the
  model is exact.
- The joints' drives are tuned on what each joint swings in water, body and water behind
  it, and every hinge of a joint carries a tenth of the largest as armature
  (``physics.apply_preset`` with the added mass): tuned on the free body's inertia, the
  drives lagged the wave by up to 170 degrees against the water.
- One MuJoCo step per physics step while no bone turns faster than ``max_turn_rad`` per step, else
  ``substeps`` (version 1.3): the added inertia's dependence on the pose and the velocity products are
  explicit in the positions, and where a bone turns a tenth of a radian or more per 1/120 s (uniform random
  hinge targets; swimming turns its bones by 0.05 at most) one step diverged on the long body plans. Swimming
  is therefore stepped at ``panel``'s cost per MuJoCo step, and the wild states as finely as 1.2 stepped all
  of them (``docs/simulation.md``: what else was tried, and why an implicit velocity term made it worse).

The resistive part is the panel model with its normal term from the crossflow only (skin
friction along the body, pressure drag from the flow across it, as in Taylor's resistive
theory; the paper's panels also make a gliding fish's nose and tail drag like plates), so
gliding, turning and braking keep their drag. Its per-bone momentum caps apply to the
drag alone; the reactive force is never capped. Its speed cap becomes a runaway guard at
``max_speed_bl_s`` (far above swimming), counted when it binds.
"""

from __future__ import annotations

import copy
import threading
from collections.abc import Sequence
from dataclasses import dataclass, field

import mujoco
import numba
import numpy as np
import trimesh

from v2sf_sim.hydrodynamics import library
from v2sf_sim.hydrodynamics.panel import PANEL_ARRAYS, PanelHydrodynamics, PanelPreset, _panel_drag, bone_of_points
from v2sf_sim.hydrodynamics.sections import CrossSections, cross_sections
from v2sf_sim.physics import WATER_DENSITY, FishModel, apply_preset


@dataclass(frozen=True)
class ReactivePreset:
    """Elongated-body theory plus the resistive panels: one global set for every fish, from the literature."""

    added_mass_coefficient: float = 1.0
    """Lighthill's beta: added mass per length = beta pi/4 rho depth^2 (1: a flat plate of that span)."""
    roll_coefficient: float = 1.0
    """The sections' own added inertia for rolling about the body's axis, per length: this times
    pi/8 rho (depth/2)^4 (1: a flat plate of that span; 0: none, as in version 1.1)."""
    density: float = WATER_DENSITY
    """kg/m^3."""
    stations: int = 48
    """Cross-sections from the snout to the trailing edge (the reactive sections lie between them)."""
    substeps: int = 2
    """MuJoCo steps of a physics step in which some bone turns faster than ``max_turn_rad`` allows."""
    max_turn_rad: float = 0.1
    """The largest angle (rad) a bone may turn in one physics step, at its angular speed when the step begins,
    for the step to be taken as one MuJoCo step: the explicit pose dependence of the added inertia and the
    velocity products follow a turn that small in one step (swimming turns a bone by at most 0.05 rad per
    1/120 s; uniform random hinge targets by 0.16 in the median, where one step diverged on long body plans)."""
    resistive: PanelPreset = field(default_factory=lambda: PanelPreset(max_speed_bl_s=10.0, crossflow=True))
    """The drag: the paper's panels with their normal term from the crossflow only (slender-body theory's
    resistive force; friction along the body), and the speed cap raised to a runaway guard (BL/s) far above
    swimming."""


REACTIVE = ReactivePreset()


@dataclass(frozen=True)
class Stations:
    """Where the reactive force acts: points on the bones' axes, in each bone's frame."""

    bone: np.ndarray
    """(n,) bone index."""
    offset_m: np.ndarray
    """(n, 3) position relative to the bone's centre, along its axis."""
    added_mass_kg_m: np.ndarray
    """(n,) added mass per length of motion across the body (from the section's depth)."""
    length_m: np.ndarray
    """(n,) length of body each point stands for (0 for the trailing edge)."""
    roll_inertia_kg_m: np.ndarray
    """(n,) added moment of inertia per length for rolling about the body's axis (kg m^2 / m)."""


def reactive_stations(sections: CrossSections, bones: tuple[dict, ...], preset: ReactivePreset = REACTIVE
                      ) -> tuple[Stations, Stations]:
    """The trailing edge (one point) and the sections between the cross-sections."""
    scale = preset.added_mass_coefficient * np.pi / 4 * preset.density
    centres = np.array([bone["centre_m"] for bone in bones])

    roll = preset.roll_coefficient * np.pi / 8 * preset.density / 16  # pi/8 rho (depth/2)^4

    def on_axis(x, added_mass, length, roll_inertia):
        owner = bone_of_points(x, bones)
        offset = np.zeros((len(x), 3))
        offset[:, 0] = x - centres[owner, 0]
        return Stations(owner.astype(np.int64), offset, added_mass, length, roll_inertia)

    depth2 = sections.depth_m ** 2
    edge = on_axis(sections.x_m[-1:], scale * depth2[-1:], np.zeros(1), np.zeros(1))
    section = on_axis(0.5 * (sections.x_m[1:] + sections.x_m[:-1]), scale * 0.5 * (depth2[1:] + depth2[:-1]),
                      np.abs(np.diff(sections.x_m)), roll * 0.5 * (depth2[1:] ** 2 + depth2[:-1] ** 2))
    return edge, section


@numba.njit(nogil=True, cache=True)
def _cross(a, b):  # pragma: no cover - compiled
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@numba.njit(nogil=True, cache=True)
def _dot(a, b):  # pragma: no cover - compiled
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@numba.njit(nogil=True, cache=True)
def _point(b, offset, xipos, xmat, cvel, com):  # pragma: no cover - compiled
    """A point on the axis of body ``b``: world position, arm from the com-frame origin, the body's axes
    (forward tangent, lateral, vertical) and the point's velocity."""
    r = xmat[b]
    lx = offset[0]
    p = (xipos[b, 0] + r[0] * lx, xipos[b, 1] + r[3] * lx, xipos[b, 2] + r[6] * lx)
    arm = (p[0] - com[0], p[1] - com[1], p[2] - com[2])
    turn = _cross((cvel[b, 0], cvel[b, 1], cvel[b, 2]), arm)
    v = (cvel[b, 3] + turn[0], cvel[b, 4] + turn[1], cvel[b, 5] + turn[2])
    return p, arm, (r[0], r[3], r[6]), (r[1], r[4], r[7]), (r[2], r[5], r[8]), v


@numba.njit(nogil=True, cache=True)
def _add_force(out, b, xipos, p, force, couple):  # pragma: no cover - compiled
    """Add ``force`` acting at ``p`` and a ``couple`` to body ``b``'s wrench about its centre of mass."""
    ox, oy, oz = p[0] - xipos[b, 0], p[1] - xipos[b, 1], p[2] - xipos[b, 2]
    out[b, 0] += force[0]
    out[b, 1] += force[1]
    out[b, 2] += force[2]
    out[b, 3] += oy * force[2] - oz * force[1] + couple[0]
    out[b, 4] += oz * force[0] - ox * force[2] + couple[1]
    out[b, 5] += ox * force[1] - oy * force[0] + couple[2]


@numba.njit(nogil=True, cache=True)
def _reactive(xipos, xmat, cvel, com, qvel, cdof, cdof_dot, mass_matrix, body_ids, dof_bone, row_adr, row_nnz,
              col_ind, edge_bone, edge_offset, edge_mass, sec_bone, sec_offset, sec_mass, sec_length, sec_roll,
              out):  # pragma: no cover - compiled
    """Add the reactive forces to ``out`` (nbody, 6) and the added inertia to ``mass_matrix`` (MuJoCo's sparse
    lower triangle, refactorised by the caller)."""
    n_bones, nv = body_ids.shape[0], qvel.shape[0]
    # bias (zero joint acceleration) spatial acceleration of each bone, com-based [rot; lin]: the chain's sum
    bias = np.zeros((n_bones, 6))
    for j in range(nv):
        for k in range(6):
            bias[dof_bone[j], k] += cdof_dot[j, k] * qvel[j]
    for i in range(1, n_bones):
        for k in range(6):
            bias[i, k] += bias[i - 1, k]
    composite = np.zeros((n_bones, 6, 6))
    for s in range(sec_bone.shape[0]):
        i = sec_bone[s]
        b = body_ids[i]
        p, arm, tau, lateral, vertical, v = _point(b, sec_offset[s], xipos, xmat, cvel, com)
        w = (cvel[b, 0], cvel[b, 1], cvel[b, 2])
        turn = _cross((bias[i, 0], bias[i, 1], bias[i, 2]), arm)
        spin = _cross(w, v)
        acc = (bias[i, 3] + turn[0] + spin[0], bias[i, 4] + turn[1] + spin[1], bias[i, 5] + turn[2] + spin[2])
        m = sec_length[s] * sec_mass[s]
        u, tau_dot = _dot(v, tau), _cross(w, tau)
        acc_along, v_along_dot = _dot(acc, tau), _dot(tau_dot, v)
        # -d(m V_perp)/dt without the joint-acceleration part (that one is in the mass matrix):
        # V_perp = V - (V . tau) tau, so its rate is a_perp - u tau' - (tau' . V) tau
        force = (-m * (acc[0] - acc_along * tau[0] - u * tau_dot[0] - v_along_dot * tau[0]),
                 -m * (acc[1] - acc_along * tau[1] - u * tau_dot[1] - v_along_dot * tau[1]),
                 -m * (acc[2] - acc_along * tau[2] - u * tau_dot[2] - v_along_dot * tau[2]))
        across = (v[0] - u * tau[0], v[1] - u * tau[1], v[2] - u * tau[2])
        munk = _cross(across, tau)  # m V_perp x V = m u V_perp x tau
        # the section's roll: the water's angular momentum J (w . tau) tau, its rate without the joint
        # acceleration's part, J ((bias_rot . tau) tau + (w . tau) tau'), as for a rigid inertia J tau tau^T
        roll = sec_length[s] * sec_roll[s]
        bias_along, spin_along = _dot((bias[i, 0], bias[i, 1], bias[i, 2]), tau), _dot(w, tau)
        couple = (m * u * munk[0] - roll * (bias_along * tau[0] + spin_along * tau_dot[0]),
                  m * u * munk[1] - roll * (bias_along * tau[1] + spin_along * tau_dot[1]),
                  m * u * munk[2] - roll * (bias_along * tau[2] + spin_along * tau_dot[2]))
        _add_force(out, b, xipos, p, force, couple)
        for row in range(3):
            for col in range(3):
                composite[i, row, col] += roll * tau[row] * tau[col]
        for e in (lateral, vertical):  # added inertia m (I - tau tau^T): m g g^T per cross-axis, g = [arm x e; e]
            g0 = _cross(arm, e)
            g = (g0[0], g0[1], g0[2], e[0], e[1], e[2])
            for row in range(6):
                for col in range(6):
                    composite[i, row, col] += m * g[row] * g[col]
    # the momentum shed at the trailing edge, while the water leaves there
    i = edge_bone[0]
    b = body_ids[i]
    p, arm, tau, lateral, vertical, v = _point(b, edge_offset[0], xipos, xmat, cvel, com)
    u = _dot(v, tau)
    if u > 0.0:
        m = edge_mass[0]
        across = (v[0] - u * tau[0], v[1] - u * tau[1], v[2] - u * tau[2])
        half_energy = 0.5 * m * _dot(across, across)
        shed = (-u * m * across[0] + half_energy * tau[0], -u * m * across[1] + half_energy * tau[1],
                -u * m * across[2] + half_energy * tau[2])
        _add_force(out, b, xipos, p, shed, (0.0, 0.0, 0.0))
    for i in range(n_bones - 2, -1, -1):  # the chain's subtrees: each bone and every bone behind it
        for row in range(6):
            for col in range(6):
                composite[i, row, col] += composite[i + 1, row, col]
    buf = np.zeros(6)
    for i in range(nv):  # M(i, j) += cdof_j . (S_subtree(i) cdof_i) over the ancestors j of dof i
        c = composite[dof_bone[i]]
        for row in range(6):
            buf[row] = 0.0
            for col in range(6):
                buf[row] += c[row, col] * cdof[i, col]
        for adr in range(row_adr[i], row_adr[i] + row_nnz[i]):
            j = col_ind[adr]
            mass_matrix[adr] += (cdof[j, 0] * buf[0] + cdof[j, 1] * buf[1] + cdof[j, 2] * buf[2]
                                 + cdof[j, 3] * buf[3] + cdof[j, 4] * buf[4] + cdof[j, 5] * buf[5])


@numba.njit(nogil=True, cache=True)
def fastest_turn(cvel, body_ids):  # pragma: no cover - compiled
    """The largest angular speed (rad/s) of the bones ``body_ids``, from ``cvel`` (MjData.cvel, after ``mj_step1``)."""
    fastest = 0.0
    for b in body_ids:
        fastest = max(fastest, cvel[b, 0] ** 2 + cvel[b, 1] ** 2 + cvel[b, 2] ** 2)
    return np.sqrt(fastest)


@numba.njit(nogil=True, cache=True)
def _split(cvel, body_ids, timestep, max_turn, substeps):  # pragma: no cover - compiled
    """The MuJoCo steps a physics step of ``timestep`` s beginning at ``cvel`` is taken as: ``substeps`` where a
    bone would turn more than ``max_turn`` rad in it, else 1."""
    return substeps if fastest_turn(cvel, body_ids) * timestep > max_turn else 1


_REACTIVE_ARRAYS = PANEL_ARRAYS + ("cdof", "cdof_dot", "M")

if library.LIBRARY is not None:
    from v2sf_sim.hydrodynamics.library import FACTOR_M, STEP1, STEP2

    @numba.njit(nogil=True)
    def _reactive_steps(model, fine_model, datas, active, steps, xipos, xmat, cvel, com, qvel, xfrc, cdof, cdof_dot,
                        mass_matrix, root, body_ids, body_mass, body_inertia, panel_bone, panel_centre, panel_normal,
                        panel_area, coefficients, caps, fine_caps, dof_bone, row_adr, row_nnz, col_ind, edge_bone,
                        edge_offset, edge_mass, sec_bone, sec_offset, sec_mass, sec_length, sec_roll, max_turn,
                        substeps, guarded, refined):  # pragma: no cover - compiled
        for _ in range(steps):
            for e in range(datas.shape[0]):
                if not active[e]:
                    continue
                STEP1(model, datas[e])
                n, stepper, step_caps = 1, model, caps
                if _split(cvel[e], body_ids, caps[2], max_turn, substeps) > 1:  # caps[2]: the physics step (s)
                    n, stepper, step_caps = substeps, fine_model, fine_caps
                    refined[e] += 1
                for k in range(n):
                    if n > 1:
                        STEP1(stepper, datas[e])
                    guarded[e] += _panel_drag(xipos[e], xmat[e], cvel[e], com[e][root], qvel[e], body_ids, body_mass,
                                              body_inertia, panel_bone, panel_centre, panel_normal, panel_area,
                                              coefficients, step_caps, xfrc[e])
                    _reactive(xipos[e], xmat[e], cvel[e], com[e][root], qvel[e], cdof[e], cdof_dot[e],
                              mass_matrix[e], body_ids, dof_bone, row_adr, row_nnz, col_ind, edge_bone, edge_offset,
                              edge_mass, sec_bone, sec_offset, sec_mass, sec_length, sec_roll, xfrc[e])
                    FACTOR_M(stepper, datas[e])
                    STEP2(stepper, datas[e])


class ReactiveHydrodynamics:
    """Elongated-body reactive forces with added mass in the dynamics, plus resistive panels, on one fish."""

    name = "reactive"
    version = "1.3"

    def __init__(self, fish: FishModel, preset: ReactivePreset = REACTIVE, mesh: trimesh.Trimesh | None = None) -> None:
        self.preset = preset
        mesh = trimesh.load_mesh(fish.mesh_path) if mesh is None else mesh
        self.sections = cross_sections(mesh, fish.body_length_m, fish.fins, fish.fish_id, preset.stations)
        self.trailing_edge, self.section = reactive_stations(self.sections, fish.bones, preset)
        model = self._model = fish.model
        ids = self._body_ids = fish.bone_body_ids.astype(np.int64)
        self._root = int(ids[0])
        if (model.body_parentid[ids[1:]] != ids[:-1]).any() or model.dof_simplenum.any():
            raise ValueError(f"{fish.fish_id}: the reactive model needs the bones as one chain, head first")
        bone_of_body = np.full(model.nbody, -1, np.int64)
        bone_of_body[ids] = np.arange(len(ids))
        self._dof_bone = bone_of_body[model.dof_bodyid]
        self._sparse = (model.M_rowadr.astype(np.int64), model.M_rownnz.astype(np.int64),
                        model.M_colind.astype(np.int64))
        self._views = library.BatchViews(_REACTIVE_ARRAYS)
        apply_preset(model, fish.preset, self.added_mass_matrix())
        self.resistive = PanelHydrodynamics(fish, preset.resistive, mesh)  # its caps sized for the physics step
        self._fine_model = copy.copy(model)  # the same fish, stepped at 1/substeps of the physics step
        self._fine_model.opt.timestep = model.opt.timestep / preset.substeps
        *_, caps = self.resistive.drag_arguments
        self._fine_caps = caps.copy()
        self._fine_caps[2] = self._fine_model.opt.timestep
        self._counting = threading.Lock()  # simulator threads advance their slices at once
        self.refined = 0
        """Physics steps taken as ``substeps`` MuJoCo steps (a bone turned too fast for one), since construction."""

    def _geometry(self) -> tuple:
        edge, section = self.trailing_edge, self.section
        return (self._dof_bone, *self._sparse, edge.bone, edge.offset_m, edge.added_mass_kg_m, section.bone,
                section.offset_m, section.added_mass_kg_m, section.length_m, section.roll_inertia_kg_m)

    def _add_reactive(self, data: mujoco.MjData, mass_matrix: np.ndarray, out: np.ndarray) -> None:
        _reactive(data.xipos, data.xmat, data.cvel, data.subtree_com[self._root], data.qvel, data.cdof, data.cdof_dot,
                  mass_matrix, self._body_ids, *self._geometry(), out)

    def reactive_wrench(self, data: mujoco.MjData) -> np.ndarray:
        """(n_bones, 6) the reactive force and torque on each bone (about its centre of mass, world axes) at the
        state of ``data`` with zero joint acceleration (the part applied as forces)."""
        out = np.zeros_like(data.xfrc_applied)
        self._add_reactive(data, np.zeros_like(data.M), out)
        return out[self._body_ids]

    def added_mass_matrix(self, data: mujoco.MjData | None = None) -> np.ndarray:
        """(nv, nv) the water's added inertia in generalised coordinates at the state of ``data``
        (default: the rest pose)."""
        if data is None:
            data = mujoco.MjData(self._model)
            mujoco.mj_forward(self._model, data)
        sparse = np.zeros_like(data.M)
        self._add_reactive(data, sparse, np.zeros_like(data.xfrc_applied))
        dense = np.zeros((self._model.nv, self._model.nv))
        mujoco.mju_sparse2dense(dense, sparse, self._model.M_rownnz, self._model.M_rowadr, self._model.M_colind)
        return dense + np.tril(dense, -1).T

    def substeps_of(self, data: mujoco.MjData) -> int:
        """The MuJoCo steps the physics step beginning at ``data``'s state (after ``mj_step1``) is taken as."""
        return _split(data.cvel, self._body_ids, self._model.opt.timestep, self.preset.max_turn_rad,
                      self.preset.substeps)

    def physics_step(self, data: mujoco.MjData) -> int:
        """One physics step of one ``MjData`` (one MuJoCo step, or ``substeps`` where a bone turns fast; from
        Python, :meth:`advance` is the fast path); the number of MuJoCo steps at which the runaway guard bound."""
        root, *constants, caps = self.resistive.drag_arguments
        mujoco.mj_step1(self._model, data)
        n = self.substeps_of(data)
        stepper, step_caps = (self._model, caps) if n == 1 else (self._fine_model, self._fine_caps)
        if n > 1:
            with self._counting:
                self.refined += 1
        guarded = 0
        for _ in range(n):
            if n > 1:
                mujoco.mj_step1(stepper, data)
            guarded += _panel_drag(data.xipos, data.xmat, data.cvel, data.subtree_com[root], data.qvel, *constants,
                                   step_caps, data.xfrc_applied)
            self._add_reactive(data, data.M, data.xfrc_applied)
            mujoco.mj_factorM(stepper, data)
            mujoco.mj_step2(stepper, data)
        return guarded

    def advance(self, data: Sequence[mujoco.MjData], steps: int, active: np.ndarray | None = None) -> np.ndarray:
        """``steps`` physics steps of the ``active`` ones (default: all) of ``data``, in one compiled call
        that holds no GIL. Returns (n,) the MuJoCo steps at which each one's runaway guard bound."""
        active = library.active_mask(active, len(data))
        if not library.compiled():
            return library.python_steps(self, data, steps, active)
        addresses, *arrays = self._views(data)
        guarded, refined = np.zeros(len(data), np.int64), np.zeros(len(data), np.int64)
        _reactive_steps(self._model._address, self._fine_model._address, addresses, active, steps, *arrays,
                        *self.resistive.drag_arguments, self._fine_caps, *self._geometry(), self.preset.max_turn_rad,
                        self.preset.substeps, guarded, refined)
        with self._counting:
            self.refined += int(refined.sum())
        return guarded
