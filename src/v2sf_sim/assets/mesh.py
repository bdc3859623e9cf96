"""A watertight, metric body mesh lofted from the two body profiles.

Each profile station becomes an elliptical ring (half-axes: the half-width across, the
half-height up); the snout and the caudal-fin base close in single apex vertices. The
mesh is canonical: the body axis along x with the head at +x, its bounding-box centre at
the origin, metres. Fins are not part of it yet.

>>> from v2sf_data.behavior.profiles import BodyProfiles
>>> xi = np.linspace(0, 1, 41)
>>> half = 0.1 * np.sqrt(np.clip(1 - (2 * xi - 1) ** 2, 0, None))   # an ellipsoid, 1 x 0.2 x 0.2 BL
>>> mesh = body_mesh(BodyProfiles(xi, half, half, 0.2))
>>> bool(mesh.is_watertight), np.round(mesh.extents, 3).tolist()
(True, [0.2, 0.04, 0.04])
"""

from __future__ import annotations

import os

import numpy as np
import trimesh

from v2sf_data.files import partial_path
from v2sf_data.behavior.profiles import BodyProfiles

RING_POINTS = 48
"""Vertices per cross-section."""


def body_mesh(profiles: BodyProfiles, ring_points: int = RING_POINTS) -> trimesh.Trimesh:
    """The body of ``profiles`` as a closed triangle mesh (m), head at +x, bounding box centred."""
    length = profiles.body_length_m
    inner = (profiles.half_width_bl > 0) & (profiles.half_height_bl > 0)
    inner[[0, -1]] = False  # the tips are apexes
    if inner.sum() < 2:
        raise ValueError("profiles need at least two stations with a positive width and height")
    angle = np.linspace(0.0, 2 * np.pi, ring_points, endpoint=False)
    x = (1.0 - profiles.stations[inner]) * length  # snout (station 0) at +x
    rings = np.stack([np.repeat(x[:, None], ring_points, axis=1),
                      profiles.half_width_bl[inner, None] * length * np.cos(angle),
                      profiles.half_height_bl[inner, None] * length * np.sin(angle)], axis=-1)
    snout, tail = np.array([length, 0.0, 0.0]), np.zeros(3)
    vertices = np.vstack([snout, rings.reshape(-1, 3), tail])
    n_rings = len(rings)
    ring = np.arange(ring_points)
    following = (ring + 1) % ring_points
    faces = [np.column_stack([np.zeros(ring_points, int), 1 + following, 1 + ring])]  # snout fan
    for k in range(n_rings - 1):
        a, b = 1 + k * ring_points, 1 + (k + 1) * ring_points
        faces += [np.column_stack([a + ring, a + following, b + ring]),
                  np.column_stack([a + following, b + following, b + ring])]
    last, apex = 1 + (n_rings - 1) * ring_points, len(vertices) - 1
    faces.append(np.column_stack([last + ring, last + following, np.full(ring_points, apex)]))  # tail fan
    mesh = trimesh.Trimesh(vertices, np.vstack(faces), process=True)
    mesh.fix_normals()
    mesh.apply_translation(-mesh.bounds.mean(axis=0))
    return mesh


def save_glb(mesh: trimesh.Trimesh, path: str | os.PathLike) -> None:
    """Write ``mesh`` as binary glTF (``mesh.glb``) through a temporary name and a rename."""
    partial = partial_path(path)
    partial.write_bytes(mesh.export(file_type="glb"))
    os.replace(partial, path)
