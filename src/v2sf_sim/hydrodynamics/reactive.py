"""``reactive``: Lighthill's elongated-body theory on the fish's own cross-sections, plus drag.

A slender fish moving sideways through still water carries with it the water's lateral
momentum: per unit length ``p = m_y w_y e_y + m_z w_z e_z``, where ``w_y``, ``w_z`` are the
section's velocity across its lateral axis ``e_y`` and vertical axis ``e_z`` and
``m_y = beta pi/4 rho depth^2``, ``m_z = beta pi/4 rho width^2`` its added masses per
unit length (:mod:`~v2sf_sim.hydrodynamics.sections`). In the large-amplitude form of the
theory (Lighthill 1971), with arc length ``s`` running from the tail to the head and
``tau`` the body's forward tangent, the water pushes each section by

    f = -dp/dt + d/ds (u p - 1/2 (m_y w_y^2 + m_z w_z^2) tau),    u = V . tau,

whose integral over the body is the theory's total reactive force: minus the rate of
change of the momentum held by the water, minus the momentum shed into the wake at the
trailing edge (``u p``), plus the pressure term (``1/2 m w^2 tau``) that is most of a real
fish's thrust.

Discretised on ``stations`` places from the snout to the caudal fin's trailing edge
(each rigid with the bone it lies on), the flux term is exact: section ``k`` between
stations ``k`` and ``k + 1`` gets ``Q_k - Q_{k+1}``, the snout's flux is zero and the
trailing edge's is the momentum shed. The ``-dp/dt`` term depends on the sections'
acceleration, and an added mass as large as the body's own (a deep-bodied fish's is
several times it) cannot be applied explicitly from the last step's acceleration without
feeding back. So it goes into the dynamics: between ``mj_step1`` and ``mj_step2`` the
added inertia ``sum_k ds_k J_k^T A_k J_k`` (``A_k = m_y e_y e_y^T + m_z e_z e_z^T``) is
added to MuJoCo's mass matrix by the composite-rigid-body recursion and the matrix is
factorised again, so that the constraint solver and the implicit integrator solve with
it; only the velocity-product part of ``dp/dt`` (the sections' bias acceleration and the
turning of their axes) is an explicit force. The joints' drives are tuned on their
inertia in water.

The resistive part is the panel model (skin friction along the body, crossflow drag), so
gliding, turning and braking keep their drag. Its per-bone momentum caps apply to the
drag alone; the reactive force is never capped. Its speed cap becomes a runaway guard
at ``max_speed_bl_s`` (far above swimming), counted when it binds.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import mujoco
import numba
import numpy as np
import trimesh

from v2sf_sim.hydrodynamics import library
from v2sf_sim.hydrodynamics.panel import PanelHydrodynamics, PanelPreset, _panel_drag, bone_of_points, data_views
from v2sf_sim.hydrodynamics.sections import CrossSections, cross_sections
from v2sf_sim.physics import WATER_DENSITY, FishModel, apply_preset


@dataclass(frozen=True)
class ReactivePreset:
    """Elongated-body theory plus the resistive panels: one global set for every fish."""

    added_mass_coefficient: float = 1.0
    """Lighthill's beta: added mass per length = beta pi/4 rho depth^2 (1: a flat plate of that span)."""
    density: float = WATER_DENSITY
    stations: int = 48
    """Places from the snout to the trailing edge where the flux is evaluated (sections between them)."""
    resistive: PanelPreset = field(default_factory=lambda: PanelPreset(max_speed_bl_s=10.0))
    """The drag: the paper's panels, with the speed cap raised to a runaway guard (BL/s) far above swimming."""


REACTIVE = ReactivePreset()


@dataclass(frozen=True)
class Stations:
    """Where the reactive force acts: points rigid with the bones, in each bone's frame (metres, kg/m)."""

    bone: np.ndarray
    """(n,) bone index."""
    offset_m: np.ndarray
    """(n, 3) position relative to the bone's centre, on its axis."""
    lateral_kg_m: np.ndarray
    """(n,) added mass per length across the lateral axis (from the depth)."""
    vertical_kg_m: np.ndarray
    """(n,) added mass per length across the vertical axis (from the width)."""
    length_m: np.ndarray
    """(n,) length along the axis that each point stands for (sections; 0 for the flux stations)."""


def reactive_stations(sections: CrossSections, bones: tuple[dict, ...], preset: ReactivePreset = REACTIVE
                      ) -> tuple[Stations, Stations]:
    """The flux stations (snout to trailing edge) and the sections between them."""
    scale = preset.added_mass_coefficient * np.pi / 4 * preset.density
    centres = np.array([bone["centre_m"] for bone in bones])

    def rigid(points, lateral, vertical, length):
        # on each bone's axis: the theory's forces act on the backbone line. (Off the axis, a lateral force on a
        # deep section would twist the bone about its roll hinge, whose inertia is tiny, and diverge.)
        owner = bone_of_points(points[:, 0], bones)
        offset = np.zeros((len(points), 3))
        offset[:, 0] = points[:, 0] - centres[owner, 0]
        return Stations(owner.astype(np.int64), offset, lateral, vertical, length)

    depth2, width2 = sections.depth_m ** 2, sections.width_m ** 2
    flux = rigid(sections.centre_m, scale * depth2, scale * width2, np.zeros(len(depth2)))
    middle = 0.5 * (sections.centre_m[1:] + sections.centre_m[:-1])
    section = rigid(middle, scale * 0.5 * (depth2[1:] + depth2[:-1]), scale * 0.5 * (width2[1:] + width2[:-1]),
                    np.abs(np.diff(sections.x_m)))
    return flux, section


@numba.njit(nogil=True, cache=True)
def _point(b, offset, xipos, xmat, cvel, com):  # pragma: no cover - compiled
    """World position, arm from the com-frame origin, axes (tau, e_y, e_z) and velocity of a point on body ``b``."""
    r = xmat[b]
    lx, ly, lz = offset[0], offset[1], offset[2]
    px = xipos[b, 0] + r[0] * lx + r[1] * ly + r[2] * lz
    py = xipos[b, 1] + r[3] * lx + r[4] * ly + r[5] * lz
    pz = xipos[b, 2] + r[6] * lx + r[7] * ly + r[8] * lz
    ax, ay, az = px - com[0], py - com[1], pz - com[2]
    wx, wy, wz = cvel[b, 0], cvel[b, 1], cvel[b, 2]
    vx = cvel[b, 3] + wy * az - wz * ay
    vy = cvel[b, 4] + wz * ax - wx * az
    vz = cvel[b, 5] + wx * ay - wy * ax
    return (px, py, pz), (ax, ay, az), (r[0], r[3], r[6]), (r[1], r[4], r[7]), (r[2], r[5], r[8]), (vx, vy, vz)


@numba.njit(nogil=True, cache=True)
def _cross(a, b):  # pragma: no cover - compiled
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@numba.njit(nogil=True, cache=True)
def _dot(a, b):  # pragma: no cover - compiled
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@numba.njit(nogil=True, cache=True)
def _reactive(xipos, xmat, cvel, com, qvel, cdof, cdof_dot, mass_matrix, body_ids, dof_bone, row_adr, row_nnz,
              col_ind, flux_bone, flux_offset, flux_lateral, flux_vertical, sec_bone, sec_offset, sec_lateral,
              sec_vertical, sec_length, out):  # pragma: no cover - compiled
    """Add the reactive force of every section to ``out`` (nbody, 6) and the added inertia to ``mass_matrix``
    (MuJoCo's sparse lower triangle, refactorised by the caller)."""
    n_bones, nv = body_ids.shape[0], qvel.shape[0]
    # bias (zero joint acceleration) spatial acceleration of each bone, com-based [rot; lin]: the chain's sum
    bias = np.zeros((n_bones, 6))
    for j in range(nv):
        for k in range(6):
            bias[dof_bone[j], k] += cdof_dot[j, k] * qvel[j]
    for i in range(1, n_bones):
        for k in range(6):
            bias[i, k] += bias[i - 1, k]
    # the water's momentum flux Q = u p - 1/2 (m_y w_y^2 + m_z w_z^2) tau at every station
    n_flux = flux_bone.shape[0]
    flux = np.empty((n_flux, 3))
    for s in range(n_flux):
        b = body_ids[flux_bone[s]]
        _, _, tau, ey, ez, v = _point(b, flux_offset[s], xipos, xmat, cvel, com)
        u, wy, wz = _dot(v, tau), _dot(v, ey), _dot(v, ez)
        my, mz = flux_lateral[s], flux_vertical[s]
        half_energy = 0.5 * (my * wy * wy + mz * wz * wz)
        for k in range(3):
            flux[s, k] = u * (my * wy * ey[k] + mz * wz * ez[k]) - half_energy * tau[k]
    composite = np.zeros((n_bones, 6, 6))
    for s in range(sec_bone.shape[0]):
        i = sec_bone[s]
        b = body_ids[i]
        p, arm, tau, ey, ez, v = _point(b, sec_offset[s], xipos, xmat, cvel, com)
        w = (cvel[b, 0], cvel[b, 1], cvel[b, 2])
        turn = _cross((bias[i, 0], bias[i, 1], bias[i, 2]), arm)
        spin = _cross(w, v)
        acc = (bias[i, 3] + turn[0] + spin[0], bias[i, 4] + turn[1] + spin[1], bias[i, 5] + turn[2] + spin[2])
        ds = sec_length[s]
        force = np.zeros(3)
        for axis in range(2):
            e = ey if axis == 0 else ez
            m = sec_lateral[s] if axis == 0 else sec_vertical[s]
            e_dot = _cross(w, e)
            we = _dot(v, e)
            # -ds d(m w e)/dt without the joint-acceleration part (that one is in the mass matrix)
            along = m * ds * (_dot(acc, e) + _dot(v, e_dot))
            for k in range(3):
                force[k] -= along * e[k] + m * ds * we * e_dot[k]
            # added inertia of this section: ds m g g^T, g = [arm x e; e] (com-based [rot; lin])
            g0 = _cross(arm, e)
            g = (g0[0], g0[1], g0[2], e[0], e[1], e[2])
            for row in range(6):
                for col in range(6):
                    composite[i, row, col] += ds * m * g[row] * g[col]
        for k in range(3):
            force[k] += flux[s, k] - flux[s + 1, k]
        ox, oy, oz = p[0] - xipos[b, 0], p[1] - xipos[b, 1], p[2] - xipos[b, 2]
        out[b, 0] += force[0]
        out[b, 1] += force[1]
        out[b, 2] += force[2]
        out[b, 3] += oy * force[2] - oz * force[1]
        out[b, 4] += oz * force[0] - ox * force[2]
        out[b, 5] += ox * force[1] - oy * force[0]
    for i in range(n_bones - 2, -1, -1):  # the chain's subtrees: each bone and every bone behind it
        for row in range(6):
            for col in range(6):
                composite[i, row, col] += composite[i + 1, row, col]
    for i in range(nv):  # M(i, j) += cdof_j . (S_subtree(i) cdof_i) over the ancestors j of dof i
        c = composite[dof_bone[i]]
        buf = np.zeros(6)
        for row in range(6):
            for col in range(6):
                buf[row] += c[row, col] * cdof[i, col]
        for adr in range(row_adr[i], row_adr[i] + row_nnz[i]):
            j = col_ind[adr]
            mass_matrix[adr] += (cdof[j, 0] * buf[0] + cdof[j, 1] * buf[1] + cdof[j, 2] * buf[2]
                                 + cdof[j, 3] * buf[3] + cdof[j, 4] * buf[4] + cdof[j, 5] * buf[5])


_REACTIVE_ARRAYS = ("xipos", "xmat", "cvel", "subtree_com", "qvel", "xfrc_applied", "cdof", "cdof_dot", "M")

if library.LIBRARY is not None:
    from v2sf_sim.hydrodynamics.library import FACTOR_M, STEP1, STEP2

    @numba.njit(nogil=True)
    def _reactive_steps(model, datas, active, steps, xipos, xmat, cvel, com, qvel, xfrc, cdof, cdof_dot, mass_matrix,
                        root, body_ids, body_mass, body_inertia, panel_bone, panel_centre, panel_normal, panel_area,
                        coefficients, caps, dof_bone, row_adr, row_nnz, col_ind, flux_bone, flux_offset, flux_lateral,
                        flux_vertical, sec_bone, sec_offset, sec_lateral, sec_vertical, sec_length,
                        guarded):  # pragma: no cover - compiled
        for _ in range(steps):
            for e in range(datas.shape[0]):
                if not active[e]:
                    continue
                STEP1(model, datas[e])
                guarded[e] += _panel_drag(xipos[e], xmat[e], cvel[e], com[e][root], qvel[e], body_ids, body_mass,
                                          body_inertia, panel_bone, panel_centre, panel_normal, panel_area,
                                          coefficients, caps, xfrc[e])
                _reactive(xipos[e], xmat[e], cvel[e], com[e][root], qvel[e], cdof[e], cdof_dot[e], mass_matrix[e],
                          body_ids, dof_bone, row_adr, row_nnz, col_ind, flux_bone, flux_offset, flux_lateral,
                          flux_vertical, sec_bone, sec_offset, sec_lateral, sec_vertical, sec_length, xfrc[e])
                FACTOR_M(model, datas[e])
                STEP2(model, datas[e])


class ReactiveHydrodynamics:
    """Elongated-body reactive forces with added mass in the dynamics, plus resistive panels, on one fish."""

    name = "reactive"
    version = "1.0"

    def __init__(self, fish: FishModel, preset: ReactivePreset = REACTIVE, mesh: trimesh.Trimesh | None = None) -> None:
        self.preset = preset
        mesh = trimesh.load_mesh(fish.mesh_path) if mesh is None else mesh
        self.sections = cross_sections(mesh, fish.body_length_m, fish.fins, fish.fish_id, preset.stations)
        self.flux, self.section = reactive_stations(self.sections, fish.bones, preset)
        self.resistive = PanelHydrodynamics(fish, preset.resistive, mesh)
        model = self._model = fish.model
        ids = fish.bone_body_ids
        if (model.body_parentid[ids[1:]] != ids[:-1]).any() or model.dof_simplenum.any():
            raise ValueError(f"{fish.fish_id}: the reactive model needs the bones as one chain, head first")
        bone_of_body = np.full(model.nbody, -1, np.int64)
        bone_of_body[ids] = np.arange(len(ids))
        self._dof_bone = bone_of_body[model.dof_bodyid]
        self._sparse = (model.M_rowadr.astype(np.int64), model.M_rownnz.astype(np.int64),
                        model.M_colind.astype(np.int64))
        self._views: dict[tuple, tuple] = {}
        apply_preset(model, fish.preset, self.added_mass_matrix())

    @property
    def fin_source(self) -> str:
        """Where the trailing edge's span came from: ``measured`` or ``absent: <reason>``."""
        return self.sections.fin_source

    def _geometry(self) -> tuple:
        f, s = self.flux, self.section
        return (self._dof_bone, *self._sparse, f.bone, f.offset_m, f.lateral_kg_m, f.vertical_kg_m, s.bone,
                s.offset_m, s.lateral_kg_m, s.vertical_kg_m, s.length_m)

    def _add_reactive(self, data: mujoco.MjData, mass_matrix: np.ndarray, out: np.ndarray) -> None:
        r = self.resistive
        _reactive(data.xipos, data.xmat, data.cvel, data.subtree_com[r._root], data.qvel, data.cdof, data.cdof_dot,
                  mass_matrix, r._body_ids, *self._geometry(), out)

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

    def physics_step(self, data: mujoco.MjData) -> int:
        """One physics step of one ``MjData`` (from Python; :meth:`advance` is the fast path); 1 if the
        runaway guard bound."""
        r = self.resistive
        mujoco.mj_step1(self._model, data)
        guarded = _panel_drag(data.xipos, data.xmat, data.cvel, data.subtree_com[r._root], data.qvel, r._body_ids,
                              r._mass, r._inertia, r.panels.bone, r.panels.centre_m, r.panels.normal,
                              r.panels.area_m2, r._coefficients, r._caps, data.xfrc_applied)
        self._add_reactive(data, data.M, data.xfrc_applied)
        mujoco.mj_factorM(self._model, data)
        mujoco.mj_step2(self._model, data)
        return guarded

    def advance(self, data: Sequence[mujoco.MjData], steps: int, active: np.ndarray | None = None) -> np.ndarray:
        """``steps`` physics steps of the ``active`` ones (default: all) of ``data``, in one compiled call
        that holds no GIL. Returns (n,) the physics steps at which each one's runaway guard bound."""
        active = library.active_mask(active, len(data))
        if not library.compiled():
            return library.python_steps(self, data, steps, active)
        key = tuple(id(item) for item in data)
        views = self._views.get(key)
        if views is None:  # MjData buffers never move: their views are made once per slice
            views = self._views[key] = (library.addresses(data),) + data_views(data, _REACTIVE_ARRAYS)
        addresses, *arrays = views
        r = self.resistive
        guarded = np.zeros(len(data), np.int64)
        _reactive_steps(self._model._address, addresses, active, steps, *arrays, r._root, r._body_ids, r._mass,
                        r._inertia, r.panels.bone, r.panels.centre_m, r.panels.normal, r.panels.area_m2,
                        r._coefficients, r._caps, *self._geometry(), guarded)
        return guarded
