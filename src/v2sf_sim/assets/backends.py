"""Where the fish's mesh comes from: the geometric reconstruction, or a mesh you bring.

A :class:`MeshBackend` turns the fish's measured profiles (and, for image-based services,
its canonical crop) into a mesh. :class:`GeometricBackend` (the default) lofts the
profiles; :class:`MeshFileBackend` reads a mesh file (for example the output of an
external image-to-3D service), cleans it (:func:`clean_components`) and canonicalises it
(:func:`canonicalise`). Whatever the backend, the skeleton is built inside the skin the
mesh describes: :func:`profiles_from_mesh` measures its half-width and half-height along
the body axis.
"""

from __future__ import annotations

import os
from typing import Protocol

import numpy as np
import trimesh

from v2sf_data.behavior.profiles import N_PROFILE_STATIONS, BodyProfiles
from v2sf_sim.assets.mesh import body_mesh

SPURIOUS_FRACTION = 0.01
"""Components with less than this fraction of the largest component's area are dropped."""


class MeshBackend(Protocol):
    def mesh(self, profiles: BodyProfiles, crop: np.ndarray | None = None) -> trimesh.Trimesh:
        """The fish's skin (m), canonical: body axis x, head at +x, bounding-box centre at the origin."""
        ...


class GeometricBackend:
    """The default: the body lofted from the two measured profiles."""

    def mesh(self, profiles: BodyProfiles, crop: np.ndarray | None = None) -> trimesh.Trimesh:
        return body_mesh(profiles)


class MeshFileBackend:
    """A mesh from a file (any format trimesh reads), cleaned, canonicalised and scaled to the body length."""

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = path

    def mesh(self, profiles: BodyProfiles, crop: np.ndarray | None = None) -> trimesh.Trimesh:
        loaded = trimesh.load(self.path, force="mesh")
        return canonicalise(clean_components(loaded), profiles.body_length_m)


def clean_components(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """The paper's component cleaner: weld duplicate vertices, split into connected components,
    drop spurious ones (< ``SPURIOUS_FRACTION`` of the largest's area) and join the rest."""
    mesh = mesh.copy()
    mesh.merge_vertices()
    parts = mesh.split(only_watertight=False)
    if not parts:
        raise ValueError("the mesh has no faces")
    largest = max(part.area for part in parts)
    kept = [part for part in parts if part.area >= SPURIOUS_FRACTION * largest]
    return trimesh.util.concatenate(kept) if len(kept) > 1 else kept[0]


def canonicalise(mesh: trimesh.Trimesh, body_length_m: float) -> trimesh.Trimesh:
    """First principal axis -> x, head (the thicker half) at +x, up kept (of the other two
    principal axes the one nearer the file's own z becomes z), scaled so its x extent is the
    body length, bounding-box centre at the origin."""
    mesh = mesh.copy()
    mesh.apply_translation(-mesh.vertices.mean(axis=0))
    _, vectors = np.linalg.eigh(np.cov(mesh.vertices.T))
    along = vectors[:, 2]  # the largest variance
    up = max((vectors[:, 0], vectors[:, 1]), key=lambda axis: abs(axis[2]))
    up = up * np.sign(up[2] or 1.0)
    axes = np.column_stack([along, np.cross(up, along), up])
    transform = np.eye(4)
    transform[:3, :3] = axes.T
    mesh.apply_transform(transform)
    x = mesh.vertices[:, 0]
    front, back = x > np.median(x), x < np.median(x)
    spread = np.hypot(mesh.vertices[:, 1], mesh.vertices[:, 2])
    if spread[back].mean() > spread[front].mean():  # fish are thicker in front: turn the head to +x
        mesh.apply_transform(trimesh.transformations.rotation_matrix(np.pi, [0, 0, 1]))
    mesh.apply_scale(body_length_m / np.ptp(mesh.vertices[:, 0]))
    mesh.apply_translation(-mesh.bounds.mean(axis=0))
    return mesh


def profiles_from_mesh(mesh: trimesh.Trimesh, body_length_m: float, n_stations: int = N_PROFILE_STATIONS) -> BodyProfiles:
    """Half-width and half-height (BL) of a canonical mesh's cross-sections along x, snout first."""
    stations = np.linspace(0.0, 1.0, n_stations)
    x0, x1 = mesh.bounds[:, 0]
    half_width, half_height = np.zeros(n_stations), np.zeros(n_stations)
    for index, station in enumerate(stations[1:-1], start=1):
        section = mesh.section(plane_origin=[x1 - station * (x1 - x0), 0.0, 0.0], plane_normal=[1.0, 0.0, 0.0])
        if section is None:
            continue
        points = section.vertices
        half_width[index] = (points[:, 1].max() - points[:, 1].min()) / 2 / body_length_m
        half_height[index] = (points[:, 2].max() - points[:, 2].min()) / 2 / body_length_m
    return BodyProfiles(stations, half_width, half_height, float(body_length_m))
