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
- Two MuJoCo steps per physics step (``substeps``): with one, uniform random actions still
  diverged on some body plans. A linearised implicit step of the explicit forces (``implicit``:
  ``-dt`` times the symmetric part of their exact velocity derivative added to the matrix MuJoCo's
  implicit integrator solves with) does not remove the need, it makes it worse: that symmetric
  part is indefinite (the velocity products feed energy into the light head and roll directions
  faster than the step), and the divergence of one step grows from the configuration dependence
  of the added inertia, not from the velocity derivative (``docs/simulation.md``). Off by default.

The resistive part is the panel model with its normal term from the crossflow only (skin
friction along the body, pressure drag from the flow across it, as in Taylor's resistive
theory; the paper's panels also make a gliding fish's nose and tail drag like plates), so
gliding, turning and braking keep their drag. Its per-bone momentum caps apply to the
drag alone; the reactive force is never capped. Its speed cap becomes a runaway guard at
``max_speed_bl_s`` (far above swimming), counted when it binds.
"""

from __future__ import annotations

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
    """MuJoCo steps per physics step of the preset: the added inertia's dependence on the pose and the
    velocity products, both explicit in the positions, need a finer step than the drag (at 1/120 s uniform
    random actions diverge on the long body plans; ``docs/simulation.md``)."""
    implicit: bool = False
    """Experimental, off (``docs/simulation.md``: it made uniform random actions diverge more, not less): the
    symmetric part of the reactive forces' derivative in the joint velocities goes into the matrix the
    implicit integrator solves with (a linearised implicit step of the velocity products and the wake)."""
    drag_once: bool = False
    """Experimental, off (``docs/simulation.md``, "Throughput"): the drag computed once per physics step, at
    its first MuJoCo step, and held over the others (as ``panel`` holds it over its one step of the same
    length), its momentum caps sized for the physics step; the reactive forces and added inertia stay per
    MuJoCo step."""
    pivot_floor: float = 0.5
    """The implicit term is halved (then dropped) while a pivot of the factorised matrix falls below this
    fraction of the dry body's: where the forces feed energy in faster than the step, the matrix would lose
    its definiteness."""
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
def _add_congruent(out, arm, s, scale, work):  # pragma: no cover - compiled
    """``out += scale T^T s T`` for a (6, 6) ``s`` in a point's [angular; linear] velocity and [couple; force],
    with ``T`` the map from com-based spatial velocity to the point at ``arm``: ``V = v - arm x w``."""
    for row in range(6):  # work = s T: T's columns are [e_k; -arm x e_k] (k < 3) and [0; e_k]
        for k in range(3):
            e = (1.0 if k == 0 else 0.0, 1.0 if k == 1 else 0.0, 1.0 if k == 2 else 0.0)
            lever = _cross(arm, e)
            work[row, k] = s[row, k] - s[row, 3] * lever[0] - s[row, 4] * lever[1] - s[row, 5] * lever[2]
            work[row, 3 + k] = s[row, 3 + k]
    for col in range(6):  # out += scale T^T work
        for k in range(3):
            e = (1.0 if k == 0 else 0.0, 1.0 if k == 1 else 0.0, 1.0 if k == 2 else 0.0)
            lever = _cross(arm, e)
            out[k, col] += scale * (work[k, col] - lever[0] * work[3, col] - lever[1] * work[4, col]
                                    - lever[2] * work[5, col])
            out[3 + k, col] += scale * work[3 + k, col]


@numba.njit(nogil=True, cache=True)
def _reactive(xipos, xmat, cvel, com, qvel, cdof, cdof_dot, mass_matrix, body_ids, dof_bone, row_adr, row_nnz,
              col_ind, edge_bone, edge_offset, edge_mass, sec_bone, sec_offset, sec_mass, sec_length, sec_roll,
              implicit_dt, implicit_part, out):  # pragma: no cover - compiled
    """Add the reactive forces to ``out`` (nbody, 6) and the added inertia to ``mass_matrix`` (MuJoCo's sparse
    lower triangle, refactorised by the caller); with ``implicit_dt`` > 0 add to ``implicit_part`` (the same
    layout) ``-implicit_dt`` times the symmetric part of the forces' derivative in the joint velocities (the
    linearised implicit step's term)."""
    n_bones, nv = body_ids.shape[0], qvel.shape[0]
    implicit = implicit_dt > 0.0
    # bias (zero joint acceleration) spatial acceleration of each bone, com-based [rot; lin]: the chain's sum
    bias = np.zeros((n_bones, 6))
    for j in range(nv):
        for k in range(6):
            bias[dof_bone[j], k] += cdof_dot[j, k] * qvel[j]
    for i in range(1, n_bones):
        for k in range(6):
            bias[i, k] += bias[i - 1, k]
    composite = np.zeros((n_bones, 6, 6))
    # -dt sym(dQ/dqdot) of the forces at fixed bias, per bone (spatial); allocated only when used
    damping = np.zeros((n_bones if implicit else 1, 6, 6))
    local = np.zeros((6, 6))
    work = np.zeros((6, 6))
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
        if implicit:
            # symmetric part of d[couple; force]/d[w; V] at fixed bias: m/2 [[0, -[V]x P], [P [V]x, tau t^T + t tau^T]]
            # with t = w x tau, P = I - tau tau^T
            for k in range(3):
                e = (1.0 if k == 0 else 0.0, 1.0 if k == 1 else 0.0, 1.0 if k == 2 else 0.0)
                ve = _cross(v, e)  # [V]x e_k
                pve = (ve[0] - _dot(tau, ve) * tau[0], ve[1] - _dot(tau, ve) * tau[1], ve[2] - _dot(tau, ve) * tau[2])
                for row in range(3):
                    local[3 + row, k] = 0.5 * m * pve[row]  # P [V]x
                    local[k, 3 + row] = 0.5 * m * pve[row]  # its transpose
                    local[3 + row, 3 + k] = 0.5 * m * (tau[row] * tau_dot[k] + tau_dot[row] * tau[k])
                    local[row, k] = -0.5 * roll * (tau_dot[row] * tau[k] + tau[row] * tau_dot[k])  # the roll's
            _add_congruent(damping[i], arm, local, -implicit_dt, work)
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
        if implicit:  # its derivative's symmetric part is the damping -u m (I - tau tau^T)
            for e in (lateral, vertical):
                g0 = _cross(arm, e)
                g = (g0[0], g0[1], g0[2], e[0], e[1], e[2])
                for row in range(6):
                    for col in range(6):
                        damping[i, row, col] += implicit_dt * u * m * g[row] * g[col]
    if implicit:
        # the bias term -A_i b_i: d b_i / d qdot_l = cdof_l x c_i + 2 cdof_dot_l (c_i the bone's velocity), whose
        # first part gives -dt sym(A_i X(c_i)) here (X the motion cross product), the second the loop below
        for i in range(n_bones):
            b = body_ids[i]
            wx, wy, wz, vx, vy, vz = cvel[b, 0], cvel[b, 1], cvel[b, 2], cvel[b, 3], cvel[b, 4], cvel[b, 5]
            for row in range(6):
                a = composite[i, row]
                # (A X(c))[row, :] with X(c) = [[w]x, 0], [[v]x, [w]x]]
                x0 = a[1] * wz - a[2] * wy + a[4] * vz - a[5] * vy
                x1 = a[2] * wx - a[0] * wz + a[5] * vx - a[3] * vz
                x2 = a[0] * wy - a[1] * wx + a[3] * vy - a[4] * vx
                x3 = a[4] * wz - a[5] * wy
                x4 = a[5] * wx - a[3] * wz
                x5 = a[3] * wy - a[4] * wx
                xs = (x0, x1, x2, x3, x4, x5)
                for col in range(6):
                    work[row, col] = xs[col]
            for row in range(6):
                for col in range(6):
                    damping[i, row, col] -= 0.5 * implicit_dt * (work[row, col] + work[col, row])
    for i in range(n_bones - 2, -1, -1):  # the chain's subtrees: each bone and every bone behind it
        for row in range(6):
            for col in range(6):
                composite[i, row, col] += composite[i + 1, row, col]
                if implicit:
                    damping[i, row, col] += damping[i + 1, row, col]
    # the free joint's rotations (dofs 3-5) take cdof_dot from the translation only: their d b / d qdot lacks
    # cdof_l x (rotation part of the head's velocity), a correction y_l = X(v_rot) cdof_l
    correction = np.zeros((6, 6))  # rows 3-5: y_l; and S_A(head) y_l in `head_y`
    head_y = np.zeros((6, 6))
    if implicit:
        rotation = np.zeros(6)
        for l in range(3, 6):
            for k in range(6):
                rotation[k] += cdof[l, k] * qvel[l]
        for l in range(3, 6):
            y = _cross((rotation[0], rotation[1], rotation[2]), (cdof[l, 0], cdof[l, 1], cdof[l, 2]))
            y2a = _cross((rotation[0], rotation[1], rotation[2]), (cdof[l, 3], cdof[l, 4], cdof[l, 5]))
            y2b = _cross((rotation[3], rotation[4], rotation[5]), (cdof[l, 0], cdof[l, 1], cdof[l, 2]))
            yl = (y[0], y[1], y[2], y2a[0] + y2b[0], y2a[1] + y2b[1], y2a[2] + y2b[2])
            for k in range(6):
                correction[l, k] = yl[k]
            for row in range(6):
                for k in range(6):
                    head_y[l, row] += composite[0, row, k] * yl[k]
    buf, buf_damp, buf_dot = np.zeros(6), np.zeros(6), np.zeros(6)
    for i in range(nv):  # M(i, j) += cdof_j . (S_subtree(i) cdof_i) over the ancestors j of dof i
        c = composite[dof_bone[i]]
        d = damping[dof_bone[i] if implicit else 0]
        for row in range(6):
            buf[row] = 0.0
            buf_damp[row] = 0.0
            buf_dot[row] = 0.0
            for col in range(6):
                buf[row] += c[row, col] * cdof[i, col]
                if implicit:
                    buf_damp[row] += d[row, col] * cdof[i, col]
                    buf_dot[row] += c[row, col] * cdof_dot[i, col]
        for adr in range(row_adr[i], row_adr[i] + row_nnz[i]):
            j = col_ind[adr]
            mass_matrix[adr] += (cdof[j, 0] * buf[0] + cdof[j, 1] * buf[1] + cdof[j, 2] * buf[2]
                                 + cdof[j, 3] * buf[3] + cdof[j, 4] * buf[4] + cdof[j, 5] * buf[5])
            if implicit:
                extra = 0.0
                for k in range(6):
                    extra += (cdof[j, k] * buf_damp[k]
                              + implicit_dt * (cdof_dot[j, k] * buf[k] + cdof[j, k] * buf_dot[k]))
                    if 3 <= j < 6:  # D(i, j) += -buf . y_j
                        extra += 0.5 * implicit_dt * buf[k] * correction[j, k]
                    if 3 <= i < 6:  # D(j, i) += -cdof_j . S_A y_i
                        extra += 0.5 * implicit_dt * cdof[j, k] * head_y[i, k]
                implicit_part[adr] += extra


@numba.njit(nogil=True, cache=True)
def _implicit_try(mass_matrix, base, implicit_part, attempt):  # pragma: no cover - compiled
    """Set ``mass_matrix`` to ``base`` plus the implicit term scaled by 1, 1/2, 1/4, 0 at ``attempt`` 0-3."""
    scale = 0.5 ** attempt if attempt < IMPLICIT_TRIES - 1 else 0.0
    for k in range(mass_matrix.shape[0]):
        mass_matrix[k] = base[k] + scale * implicit_part[k]


@numba.njit(nogil=True, cache=True)
def _implicit_accepted(pivot_inverse, dry_pivot_inverse, floor):  # pragma: no cover - compiled
    """Whether every pivot of the factorised matrix is at least ``floor`` times the dry body's."""
    for k in range(pivot_inverse.shape[0]):
        if not (0.0 < pivot_inverse[k] * floor <= dry_pivot_inverse[k]):
            return False
    return True


IMPLICIT_TRIES = 4
"""The implicit term at full, half, a quarter, then none, until the matrix keeps its pivots."""
_REACTIVE_ARRAYS = PANEL_ARRAYS + ("cdof", "cdof_dot", "M", "qLDiagInv")

if library.LIBRARY is not None:
    from v2sf_sim.hydrodynamics.library import FACTOR_M, STEP1, STEP2

    @numba.njit(nogil=True)
    def _reactive_steps(model, datas, active, steps, xipos, xmat, cvel, com, qvel, xfrc, cdof, cdof_dot, mass_matrix,
                        pivot_inverse, root, body_ids, body_mass, body_inertia, panel_bone, panel_centre, panel_normal, panel_area,
                        coefficients, caps, dof_bone, row_adr, row_nnz, col_ind, edge_bone, edge_offset, edge_mass,
                        sec_bone, sec_offset, sec_mass, sec_length, sec_roll, implicit_dt, floor, hold, guarded,
                        fallbacks):  # pragma: no cover - compiled
        base, implicit_part = np.empty(mass_matrix[0].shape[0]), np.empty(mass_matrix[0].shape[0])
        dry = np.empty(pivot_inverse[0].shape[0])
        held = np.empty((datas.shape[0], body_ids.shape[0], 6))  # the drag, held over ``hold`` MuJoCo steps
        for step in range(steps):
            for e in range(datas.shape[0]):
                if not active[e]:
                    continue
                STEP1(model, datas[e])
                if step % hold == 0:
                    guarded[e] += _panel_drag(xipos[e], xmat[e], cvel[e], com[e][root], qvel[e], body_ids, body_mass,
                                              body_inertia, panel_bone, panel_centre, panel_normal, panel_area,
                                              coefficients, caps, xfrc[e])
                    for i in range(body_ids.shape[0]):
                        for k in range(6):
                            held[e, i, k] = xfrc[e][body_ids[i], k]
                else:
                    for i in range(body_ids.shape[0]):
                        for k in range(6):
                            xfrc[e][body_ids[i], k] = held[e, i, k]
                dry[:] = pivot_inverse[e]
                implicit_part[:] = 0.0
                _reactive(xipos[e], xmat[e], cvel[e], com[e][root], qvel[e], cdof[e], cdof_dot[e], mass_matrix[e],
                          body_ids, dof_bone, row_adr, row_nnz, col_ind, edge_bone, edge_offset, edge_mass, sec_bone,
                          sec_offset, sec_mass, sec_length, sec_roll, implicit_dt, implicit_part, xfrc[e])
                if implicit_dt > 0.0:
                    base[:] = mass_matrix[e]
                    for attempt in range(IMPLICIT_TRIES):
                        _implicit_try(mass_matrix[e], base, implicit_part, attempt)
                        FACTOR_M(model, datas[e])
                        if attempt == IMPLICIT_TRIES - 1 or _implicit_accepted(pivot_inverse[e], dry, floor):
                            break
                        fallbacks[e] += 1
                else:
                    FACTOR_M(model, datas[e])
                STEP2(model, datas[e])


class ReactiveHydrodynamics:
    """Elongated-body reactive forces with added mass in the dynamics, plus resistive panels, on one fish."""

    name = "reactive"
    version = "1.2"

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
        if preset.drag_once:  # held over the physics step: its caps per physics step
            self.resistive = PanelHydrodynamics(fish, preset.resistive, mesh)
        model.opt.timestep = fish.preset.timestep_s / preset.substeps
        self._implicit_dt = model.opt.timestep if preset.implicit else 0.0
        self._hold = preset.substeps if preset.drag_once else 1
        self.fallbacks = 0
        """Factorisations retried with a smaller implicit term (the matrix lost a pivot), since construction."""
        if not preset.drag_once:
            self.resistive = PanelHydrodynamics(fish, preset.resistive, mesh)  # after the step: its caps are per step

    def _geometry(self) -> tuple:
        edge, section = self.trailing_edge, self.section
        return (self._dof_bone, *self._sparse, edge.bone, edge.offset_m, edge.added_mass_kg_m, section.bone,
                section.offset_m, section.added_mass_kg_m, section.length_m, section.roll_inertia_kg_m)

    def _add_reactive(self, data: mujoco.MjData, mass_matrix: np.ndarray, out: np.ndarray, implicit_dt: float = 0.0,
                      implicit_part: np.ndarray | None = None) -> None:
        implicit_part = mass_matrix if implicit_part is None else implicit_part
        _reactive(data.xipos, data.xmat, data.cvel, data.subtree_com[self._root], data.qvel, data.cdof, data.cdof_dot,
                  mass_matrix, self._body_ids, *self._geometry(), implicit_dt, implicit_part, out)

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
        return self._dense(data, 0.0)

    def implicit_matrix(self, data: mujoco.MjData) -> np.ndarray:
        """(nv, nv) what a physics step adds to the mass matrix besides the added inertia at the state of
        ``data``: ``-dt`` times the symmetric part of the derivative of the reactive generalised forces in the
        joint velocities (zero when the preset is not ``implicit``)."""
        return self._dense(data, self._implicit_dt) - self._dense(data, 0.0)

    def _dense(self, data: mujoco.MjData, implicit_dt: float) -> np.ndarray:
        sparse = np.zeros_like(data.M)
        self._add_reactive(data, sparse, np.zeros_like(data.xfrc_applied), implicit_dt)
        dense = np.zeros((self._model.nv, self._model.nv))
        mujoco.mju_sparse2dense(dense, sparse, self._model.M_rownnz, self._model.M_rowadr, self._model.M_colind)
        return dense + np.tril(dense, -1).T

    def physics_step(self, data: mujoco.MjData) -> int:
        """One physics step of one ``MjData`` (``substeps`` MuJoCo steps, from Python; :meth:`advance` is the
        fast path); the number of MuJoCo steps at which the runaway guard bound."""
        guarded, held = 0, None
        for substep in range(self.preset.substeps):
            mujoco.mj_step1(self._model, data)
            if substep % self._hold == 0:
                guarded += self.resistive.drag(data)
                held = data.xfrc_applied[self._body_ids].copy()
            else:
                data.xfrc_applied[self._body_ids] = held
            dry, implicit_part = data.qLDiagInv.copy(), np.zeros_like(data.M)
            self._add_reactive(data, data.M, data.xfrc_applied, self._implicit_dt, implicit_part)
            if self._implicit_dt > 0.0:
                base = data.M.copy()
                for attempt in range(IMPLICIT_TRIES):
                    _implicit_try(data.M, base, implicit_part, attempt)
                    mujoco.mj_factorM(self._model, data)
                    if attempt == IMPLICIT_TRIES - 1 or _implicit_accepted(data.qLDiagInv, dry,
                                                                            self.preset.pivot_floor):
                        break
                    self.fallbacks += 1
            else:
                mujoco.mj_factorM(self._model, data)
            mujoco.mj_step2(self._model, data)
        return guarded

    def advance(self, data: Sequence[mujoco.MjData], steps: int, active: np.ndarray | None = None) -> np.ndarray:
        """``steps`` physics steps of the ``active`` ones (default: all) of ``data``, in one compiled call
        that holds no GIL. Returns (n,) the MuJoCo steps at which each one's runaway guard bound."""
        active = library.active_mask(active, len(data))
        if not library.compiled():
            return library.python_steps(self, data, steps, active)
        addresses, *arrays = self._views(data)
        guarded, fallbacks = np.zeros(len(data), np.int64), np.zeros(len(data), np.int64)
        _reactive_steps(self._model._address, addresses, active, steps * self.preset.substeps, *arrays,
                        *self.resistive.drag_arguments, *self._geometry(), self._implicit_dt, self.preset.pivot_floor,
                        self._hold, guarded, fallbacks)
        self.fallbacks += int(fallbacks.sum())
        return guarded
