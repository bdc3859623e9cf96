"""``panel``: the paper's resistive panel model.

The skin mesh is cut into panels (each triangle goes to the bone along whose length it
lies; triangles are merged per bone by direction, ``sectors`` around the body axis x
``lean_bins`` of their angle to it, and by place, ``slices_per_bone`` along it). Every
physics step each panel ``p`` with outward normal ``n``, area ``A`` and velocity ``v``
feels quadratic drag

    f_p = -1/2 rho A (C_n |v_n| v_n n + C_t |v_t| v_t),   v_n = v . n,  v_t = v - v_n n,

summed into one force and torque per bone (applied through ``xfrc_applied``). Each
bone's force is capped at ``momentum_cap`` x its momentum per step (torque likewise with
its angular momentum), and the body's centre-of-mass speed at ``max_speed_bl_s`` body
lengths per second: all relative to the fish, none in absolute units. The drag is
computed by a numba kernel between ``mj_step1`` and ``mj_step2``; :meth:`advance` runs a
whole control step of a batch (MuJoCo's own C functions called from numba, through its
shared library) in one compiled call that holds no GIL, so threads step in parallel.

The model is resistive only: it has no added-mass reactive force, and its strides come
out far below real fish (``docs/simulation.md``); ``reactive`` adds that force.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numba
import numpy as np
import trimesh

from v2sf_sim.hydrodynamics import library
from v2sf_sim.physics import WATER_DENSITY, FishModel


@dataclass(frozen=True)
class PanelPreset:
    """The paper's panel model."""

    normal_coefficient: float = 1.0
    tangential_coefficient: float = 0.01
    density: float = WATER_DENSITY
    crossflow: bool = False
    """The normal term from the flow across each bone's axis only (the crossflow principle of slender-body
    theory: flow along the body makes friction, not pressure); the paper's panels take it from the whole flow,
    so a gliding fish's nose and tail panels drag like plates facing the flow."""
    momentum_cap: float = 0.5
    """A bone's drag force is at most this fraction of its momentum per physics step."""
    max_speed_bl_s: float = 1.5
    """The body's centre of mass moves at most this fast (BL/s)."""
    sectors: int = 12
    """Panels per bone around the body axis ..."""
    slices_per_bone: int = 2
    """... times this along it ..."""
    lean_bins: int = 12
    """... times this many bins of the normal's angle to the body axis (15 degrees each)."""

    def kernel_constants(self, max_speed_m_s: float, timestep_s: float) -> tuple[np.ndarray, np.ndarray]:
        """The compiled drag kernel's ``coefficients`` (density, C_n, C_t, crossflow) and ``caps`` (momentum cap,
        centre-of-mass speed cap in m/s, physics step in s), in its argument order."""
        return (np.array([self.density, self.normal_coefficient, self.tangential_coefficient, float(self.crossflow)]),
                np.array([self.momentum_cap, max_speed_m_s, timestep_s]))


PAPER_PANELS = PanelPreset()


@dataclass(frozen=True)
class Panels:
    """A fish's panels, in the frame of the bone each belongs to."""

    bone: np.ndarray
    """(p,) bone index (0 = head)."""
    centre_m: np.ndarray
    """(p, 3) panel centre relative to its bone's centre (canonical axes; bones are not rotated at rest)."""
    normal: np.ndarray
    """(p, 3) outward unit normal."""
    area_m2: np.ndarray
    """(p,)"""


def bone_of_points(x: np.ndarray, bones: tuple[dict, ...]) -> np.ndarray:
    """(n,) index of the bone whose x-extent is nearest to each canonical ``x`` (n,) (0 inside it)."""
    centres = np.array([bone["centre_m"][0] for bone in bones])
    halves = np.array([bone["half_extents_m"][0] for bone in bones])
    distance = np.maximum(np.abs(x[:, None] - centres[None, :]) - halves[None, :], 0.0)
    return np.argmin(distance + 1e-9 * np.abs(x[:, None] - centres[None, :]), axis=1)


def panels_from_mesh(mesh: trimesh.Trimesh, bones: tuple[dict, ...], preset: PanelPreset = PAPER_PANELS) -> Panels:
    """Cut the skin ``mesh`` (canonical frame, metres) into per-bone panels."""
    centroids, normals, areas = mesh.triangles_center, mesh.face_normals, mesh.area_faces
    owner = bone_of_points(centroids[:, 0], bones)
    centres = np.array([bone["centre_m"] for bone in bones])
    halves = np.array([bone["half_extents_m"][0] for bone in bones])
    sector = np.floor((np.arctan2(normals[:, 2], normals[:, 1]) + np.pi) / (2 * np.pi) * preset.sectors).astype(int)
    sector = np.clip(sector, 0, preset.sectors - 1)
    along = (centroids[:, 0] - centres[owner, 0]) / (2 * halves[owner]) + 0.5
    piece = np.clip(np.floor(along * preset.slices_per_bone).astype(int), 0, preset.slices_per_bone - 1)
    # the drag is quadratic in v.n: merge only triangles that also lean alike along the body axis
    lean = np.clip(np.floor((np.arcsin(np.clip(normals[:, 0], -1, 1)) / np.pi + 0.5) * preset.lean_bins).astype(int),
                   0, preset.lean_bins - 1)
    key = ((owner * preset.sectors + sector) * preset.slices_per_bone + piece) * preset.lean_bins + lean
    groups, inverse = np.unique(key, return_inverse=True)
    area = np.bincount(inverse, weights=areas)
    summed_normal = np.column_stack([np.bincount(inverse, weights=areas * normals[:, k]) for k in range(3)])
    centre = np.column_stack([np.bincount(inverse, weights=areas * centroids[:, k]) for k in range(3)]) / area[:, None]
    keep = np.linalg.norm(summed_normal, axis=1) > 1e-12 * area
    bone = (groups // (preset.lean_bins * preset.slices_per_bone * preset.sectors))[keep]
    normal = summed_normal[keep] / np.linalg.norm(summed_normal[keep], axis=1, keepdims=True)
    return Panels(bone=bone.astype(np.int64), centre_m=centre[keep] - centres[bone], normal=normal,
                  area_m2=area[keep])


@numba.njit(nogil=True, cache=True)
def _panel_drag(xipos, xmat, cvel, root_com, qvel, body_ids, body_mass, body_inertia, panel_bone, panel_centre,
                panel_normal, panel_area, coefficients, caps, out):  # pragma: no cover - compiled
    """Drag wrench per bone into ``out`` (nbody, 6); caps the centre-of-mass speed through ``qvel``.

    Scalar arithmetic only (no temporary arrays): this runs every physics step. Returns 1 when the
    speed cap bound, else 0."""
    density, c_n, c_t, crossflow = coefficients[0], coefficients[1], coefficients[2], coefficients[3] > 0
    momentum_cap, max_speed, timestep = caps[0], caps[1], caps[2]
    n_bones = body_ids.shape[0]
    linear = np.empty((n_bones, 3))  # velocity of each bone's centre of mass (world)
    cx = cy = cz = total_mass = 0.0
    for i in range(n_bones):
        b = body_ids[i]
        ax, ay, az = xipos[b, 0] - root_com[0], xipos[b, 1] - root_com[1], xipos[b, 2] - root_com[2]
        wx, wy, wz = cvel[b, 0], cvel[b, 1], cvel[b, 2]
        linear[i, 0] = cvel[b, 3] + wy * az - wz * ay
        linear[i, 1] = cvel[b, 4] + wz * ax - wx * az
        linear[i, 2] = cvel[b, 5] + wx * ay - wy * ax
        cx += body_mass[i] * linear[i, 0]
        cy += body_mass[i] * linear[i, 1]
        cz += body_mass[i] * linear[i, 2]
        total_mass += body_mass[i]
    cx, cy, cz = cx / total_mass, cy / total_mass, cz / total_mass
    speed = np.sqrt(cx * cx + cy * cy + cz * cz)
    capped = 0
    if speed > max_speed:
        capped = 1  # a uniform translation of the whole body: the free joint's world-frame velocity
        shrink = 1.0 - max_speed / speed
        ex, ey, ez = cx * shrink, cy * shrink, cz * shrink
        qvel[0] -= ex
        qvel[1] -= ey
        qvel[2] -= ez
        for i in range(n_bones):
            linear[i, 0] -= ex
            linear[i, 1] -= ey
            linear[i, 2] -= ez
    for i in range(n_bones):
        for k in range(6):
            out[body_ids[i], k] = 0.0
    for p in range(panel_bone.shape[0]):
        i = panel_bone[p]
        b = body_ids[i]
        r = xmat[b]
        lx, ly, lz = panel_centre[p, 0], panel_centre[p, 1], panel_centre[p, 2]
        ox = r[0] * lx + r[1] * ly + r[2] * lz
        oy = r[3] * lx + r[4] * ly + r[5] * lz
        oz = r[6] * lx + r[7] * ly + r[8] * lz
        lx, ly, lz = panel_normal[p, 0], panel_normal[p, 1], panel_normal[p, 2]
        nx = r[0] * lx + r[1] * ly + r[2] * lz
        ny = r[3] * lx + r[4] * ly + r[5] * lz
        nz = r[6] * lx + r[7] * ly + r[8] * lz
        wx, wy, wz = cvel[b, 0], cvel[b, 1], cvel[b, 2]
        vx = linear[i, 0] + wy * oz - wz * oy
        vy = linear[i, 1] + wz * ox - wx * oz
        vz = linear[i, 2] + wx * oy - wy * ox
        vn = vx * nx + vy * ny + vz * nz
        tx, ty, tz = vx - vn * nx, vy - vn * ny, vz - vn * nz
        vt = np.sqrt(tx * tx + ty * ty + tz * tz)
        scale = -0.5 * density * panel_area[p]
        if crossflow:  # the normal's part across the bone's axis (not renormalised: the projected area shrinks)
            along = nx * r[0] + ny * r[3] + nz * r[6]
            nx, ny, nz = nx - along * r[0], ny - along * r[3], nz - along * r[6]
            vn = vx * nx + vy * ny + vz * nz
        normal_part = scale * c_n * abs(vn) * vn
        tangential_part = scale * c_t * vt
        fx = normal_part * nx + tangential_part * tx
        fy = normal_part * ny + tangential_part * ty
        fz = normal_part * nz + tangential_part * tz
        out[b, 0] += fx
        out[b, 1] += fy
        out[b, 2] += fz
        out[b, 3] += oy * fz - oz * fy
        out[b, 4] += oz * fx - ox * fz
        out[b, 5] += ox * fy - oy * fx
    for i in range(n_bones):
        b = body_ids[i]
        r = xmat[b]
        limit = momentum_cap * body_mass[i] * np.sqrt(linear[i, 0] ** 2 + linear[i, 1] ** 2 + linear[i, 2] ** 2) / timestep
        magnitude = np.sqrt(out[b, 0] ** 2 + out[b, 1] ** 2 + out[b, 2] ** 2)
        if magnitude > limit:
            for k in range(3):
                out[b, k] *= limit / magnitude
        wx, wy, wz = cvel[b, 0], cvel[b, 1], cvel[b, 2]  # angular momentum |I w| in the bone's frame
        hx = body_inertia[i, 0] * (r[0] * wx + r[3] * wy + r[6] * wz)
        hy = body_inertia[i, 1] * (r[1] * wx + r[4] * wy + r[7] * wz)
        hz = body_inertia[i, 2] * (r[2] * wx + r[5] * wy + r[8] * wz)
        limit = momentum_cap * np.sqrt(hx * hx + hy * hy + hz * hz) / timestep
        magnitude = np.sqrt(out[b, 3] ** 2 + out[b, 4] ** 2 + out[b, 5] ** 2)
        if magnitude > limit:
            for k in range(3, 6):
                out[b, k] *= limit / magnitude
    return capped


if library.LIBRARY is not None:
    from v2sf_sim.hydrodynamics.library import STEP1, STEP2

    # Not cached on disk: the addresses of MuJoCo's functions differ from process to process.
    @numba.njit(nogil=True)
    def _panel_steps(model, datas, active, steps, xipos, xmat, cvel, com, qvel, xfrc, root, body_ids, body_mass,
                     body_inertia, panel_bone, panel_centre, panel_normal, panel_area, coefficients, caps,
                     guarded):  # pragma: no cover - compiled
        for _ in range(steps):
            for e in range(datas.shape[0]):
                if not active[e]:
                    continue
                STEP1(model, datas[e])
                guarded[e] += _panel_drag(xipos[e], xmat[e], cvel[e], com[e][root], qvel[e], body_ids, body_mass,
                                          body_inertia, panel_bone, panel_centre, panel_normal, panel_area,
                                          coefficients, caps, xfrc[e])
                STEP2(model, datas[e])


PANEL_ARRAYS = ("xipos", "xmat", "cvel", "subtree_com", "qvel", "xfrc_applied")
"""The ``MjData`` arrays the compiled panel loop reads and writes, in its argument order."""


class PanelHydrodynamics:
    """The paper's resistive panel model on one fish (see the module docstring)."""

    name = "panel"
    version = "1.0"

    def __init__(self, fish: FishModel, preset: PanelPreset = PAPER_PANELS, mesh: trimesh.Trimesh | None = None) -> None:
        self.preset = preset
        mesh = trimesh.load_mesh(fish.mesh_path) if mesh is None else mesh
        self.panels = panels_from_mesh(mesh, fish.bones, preset)
        model = fish.model
        self._body_ids = fish.bone_body_ids.astype(np.int64)
        self._mass = model.body_mass[self._body_ids].copy()
        self._inertia = model.body_inertia[self._body_ids].copy()
        self._coefficients, self._caps = preset.kernel_constants(preset.max_speed_bl_s * fish.body_length_m,
                                                                 model.opt.timestep)
        self._model = model
        self._root = int(fish.bone_body_ids[0])
        self._views = library.BatchViews(PANEL_ARRAYS)

    @property
    def drag_arguments(self) -> tuple:
        """The fish's constants of the compiled drag kernel, in its argument order (root body to caps)."""
        return (self._root, self._body_ids, self._mass, self._inertia, self.panels.bone, self.panels.centre_m,
                self.panels.normal, self.panels.area_m2, self._coefficients, self._caps)

    def drag(self, data: mujoco.MjData) -> int:
        """Write the drag of ``data``'s state (after ``mj_step1``) into its ``xfrc_applied``; 1 if the speed cap
        bound (and so changed ``qvel``)."""
        root, *constants = self.drag_arguments
        return _panel_drag(data.xipos, data.xmat, data.cvel, data.subtree_com[root], data.qvel, *constants,
                           data.xfrc_applied)

    def physics_step(self, data: mujoco.MjData) -> int:
        """One physics step of one ``MjData`` (from Python; :meth:`advance` is the fast path); 1 if the
        speed cap bound."""
        mujoco.mj_step1(self._model, data)
        capped = self.drag(data)
        mujoco.mj_step2(self._model, data)
        return capped

    def advance(self, data: Sequence[mujoco.MjData], steps: int, active: np.ndarray | None = None) -> np.ndarray:
        """``steps`` physics steps of the ``active`` ones (default: all) of ``data``, in one compiled call
        that holds no GIL. Each thread passes its own fixed slice of the batch. Returns (n,) the physics
        steps at which each one's speed cap bound."""
        active = library.active_mask(active, len(data))
        if not library.compiled():
            return library.python_steps(self, data, steps, active)
        addresses, *arrays = self._views(data)
        guarded = np.zeros(len(data), np.int64)
        _panel_steps(self._model._address, addresses, active, steps, *arrays, *self.drag_arguments, guarded)
        return guarded
