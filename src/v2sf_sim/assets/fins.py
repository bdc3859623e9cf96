"""Thin caudal and dorsal fins, measured from the canonical frame's faint silhouette.

The body mask (the segmentation's body threshold) holds the body alone; the faint mask
(a low threshold, ``canonical_faint_mask.png``) holds the body and its translucent fins.
Both are turned so the body's principal axis runs along the image with the head to the
right (the end whose column heights match the measured height profile's snout). The
faint mask's fins end where their own contrast halves (extraction's
:func:`~v2sf_data.behavior.canonical.faint_silhouette`), but it also has a thin rim around
the body (its blurred edge); the rim's width is measured along the belly (the median
excess over the body mask; the synthetic and most real fish carry no median fin there)
and along the back (a low percentile, the dorsal fin aside; a darker back has a wider
rim), and a fin must reach beyond it. Then:

- the caudal fin is what lies beyond the body's tail end (the caudal-fin base);
- the dorsal fin is what lies above the body's top outline.

A fin is made when it reaches at least ``FinPreset.min_extent_bl`` (and
``min_extent_px``) beyond the rim; otherwise the reason is recorded. A fin's outline
(side view, canonical frame: x along the body with the snout at +BL/2, z up) is
extruded ``thickness_bl`` thick across y into a closed prism, its base sunk
``overlap_bl`` into the body. Fins are visual: the mass rule and the skeleton keep to the
body.

>>> square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
>>> mesh = fin_mesh(Fin("caudal", square, 1.0, 1.0), 0.1)
>>> bool(mesh.is_watertight), round(float(mesh.volume), 6)
(True, 0.1)
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import trimesh

from v2sf_data.behavior.profiles import BodyProfiles

FIN_NAMES = ("caudal", "dorsal")
RIM_PERCENTILE = 25
"""The rim along the back is this percentile of the faint mask's excess above the body: a dorsal fin
raises the excess along up to three quarters of the body without moving it."""


@dataclass(frozen=True)
class FinPreset:
    thickness_bl: float = 0.02
    """Thickness of a fin surface across the body (BL)."""
    min_extent_bl: float = 0.03
    """A fin must reach this far beyond the faint mask's rim around the body (BL) to be made..."""
    min_extent_px: float = 2.0
    """...and this many pixels; a dorsal fin's length counts the columns where it clears the rim by as
    much (the rim itself wavers by a pixel)."""
    overlap_bl: float = 0.01
    """A fin's base is sunk this far into the body (BL) so the two meet."""
    simplify_px: float = 0.5
    """Tolerance of the outline's polygon simplification (pixels)."""


DEFAULT_FINS = FinPreset()


@dataclass(frozen=True)
class Fin:
    name: str
    """``caudal`` or ``dorsal``."""
    outline_m: np.ndarray
    """(k, 2) the fin's side-view outline (x, z) in the canonical frame (m), counter-clockwise."""
    length_bl: float
    """Extent along the body axis beyond (caudal) or along (dorsal) the body (BL)."""
    height_bl: float
    """Caudal: the fin's full vertical span; dorsal: its height above the body's outline (BL)."""


@dataclass(frozen=True)
class FinMeasurement:
    fins: tuple[Fin, ...]
    absent: dict[str, str]
    """Why a fin was not made, by name."""

    @classmethod
    def none(cls, reason: str) -> FinMeasurement:
        """No fin measured, for ``reason``."""
        return cls((), {name: reason for name in FIN_NAMES})

    def meshes(self, body_length_m: float, preset: FinPreset = DEFAULT_FINS) -> list[trimesh.Trimesh]:
        """One closed thin prism per fin made (m)."""
        return [fin_mesh(fin, preset.thickness_bl * body_length_m) for fin in self.fins]

    def report(self, thickness_m: float) -> dict[str, dict]:
        """``skeleton.json``'s ``fins``: per fin, what was made or why not."""
        made = {fin.name: {"made": True, "length_bl": fin.length_bl, "height_bl": fin.height_bl,
                           "thickness_m": thickness_m, "side_area_m2": polygon_area(fin.outline_m)} for fin in self.fins}
        return {name: made.get(name) or {"made": False, "reason": self.absent[name]} for name in FIN_NAMES}


def polygon_area(points: np.ndarray) -> float:
    """Signed area (positive counter-clockwise) of a polygon ``(k, 2)``."""
    x, y = np.asarray(points, float).T
    return float(0.5 * (np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


def _upright(body: np.ndarray, faint: np.ndarray, half_height_bl: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Both masks turned about the body's centroid so its principal axis is horizontal, and
    mirrored if need be so the head is on the right: the orientation whose column heights match
    the body's measured height profile ``half_height_bl`` ((n,) BL, snout first) better."""
    moments = cv2.moments(body.astype(np.uint8), binaryImage=True)
    centre = (moments["m10"] / moments["m00"], moments["m01"] / moments["m00"])
    angle = 0.5 * np.degrees(np.arctan2(2 * moments["mu11"], moments["mu20"] - moments["mu02"]))
    size = 2 * int(np.ceil(np.hypot(*body.shape))) + 4  # room for any point, whatever the centroid
    turn = cv2.getRotationMatrix2D(centre, angle, 1.0)
    turn[:, 2] += (size / 2 - centre[0], size / 2 - centre[1])
    body_up, faint_up = (cv2.warpAffine(mask.astype(np.uint8), turn, (size, size), flags=cv2.INTER_NEAREST) > 0
                         for mask in (body, faint))
    columns = np.arange(*np.flatnonzero(body_up.any(axis=0))[[0, -1]] + (0, 1))
    heights = body_up[:, columns].sum(axis=0) / len(columns)  # BL
    from_snout = np.interp(np.linspace(1, 0, len(columns)), np.linspace(0, 1, len(half_height_bl)), 2 * half_height_bl)
    if np.sum((heights - from_snout[::-1]) ** 2) < np.sum((heights - from_snout) ** 2):  # the snout is on the left
        body_up, faint_up = body_up[:, ::-1], faint_up[:, ::-1]
    return body_up, faint_up


def _outline(region: np.ndarray, preset: FinPreset) -> np.ndarray:
    """(k, 2) outline (column, up = -row; pixels, counter-clockwise) of the largest part of ``region``,
    simplified, and moved out by half a pixel: the contour runs through the boundary pixels' centres,
    the region's edge lies half a pixel beyond them."""
    contours, _ = cv2.findContours(region.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    contour = max(contours, key=cv2.contourArea)
    points = cv2.approxPolyDP(contour, preset.simplify_px, True)[:, 0, :].astype(float) * (1.0, -1.0)
    points = _without_collinear(points)
    if polygon_area(points) < 0:
        points = points[::-1].copy()
    return grow(points, 0.5)


def grow(polygon: np.ndarray, distance: float) -> np.ndarray:
    """(k, 2): a counter-clockwise ``polygon`` with each vertex moved ``distance`` outward along the
    bisector of its edges' normals (mitred, the miter capped at twice ``distance``)."""
    edges = np.roll(polygon, -1, axis=0) - polygon
    normals = np.column_stack([edges[:, 1], -edges[:, 0]]) / (np.linalg.norm(edges, axis=1, keepdims=True) + 1e-12)
    before, after = np.roll(normals, 1, axis=0), normals
    bisector = before + after
    miter = distance * bisector / np.clip(1 + np.sum(before * after, axis=1, keepdims=True), 0.25, None)
    length = np.linalg.norm(miter, axis=1, keepdims=True)
    return polygon + miter * np.minimum(1.0, 2 * distance / np.maximum(length, 1e-12))


def measure_fins(body: np.ndarray, faint: np.ndarray, profiles: BodyProfiles,
                 preset: FinPreset = DEFAULT_FINS) -> FinMeasurement:
    """The caudal and dorsal fins of the canonical frame's masks (``(h, w) bool`` each, ``faint``
    holding ``body``), placed on the body of ``profiles``."""
    body, faint = np.asarray(body, bool), np.asarray(faint, bool)
    if body.shape != faint.shape:
        raise ValueError(f"the body mask {body.shape} and the faint mask {faint.shape} differ in size")
    if body.sum() < 16:
        raise ValueError(f"the body mask has {int(body.sum())} pixels; fins need a fish of at least 16")
    body, faint = _upright(body, faint | body, profiles.half_height_bl)
    columns = np.flatnonzero(body.any(axis=0))
    tail, head = int(columns[0]), int(columns[-1])
    length_px = head - tail + 1
    rows = np.arange(body.shape[0])[:, None]
    top = np.where(body, rows, body.shape[0]).min(axis=0)  # per column, the body's highest row
    bottom = np.where(body, rows, -1).max(axis=0)
    faint_bottom = np.where(faint, rows, -1).max(axis=0)
    middle = columns[len(columns) // 5 : max(len(columns) * 4 // 5, len(columns) // 5 + 1)]
    faint_top = np.where(faint, rows, body.shape[0]).min(axis=0)
    rim = max(float(np.median(faint_bottom[middle] - bottom[middle])), 0.0)  # the faint mask's rim around the body
    rim_top = max(float(np.percentile(top[middle] - faint_top[middle], RIM_PERCENTILE)), rim)  # a darker back: wider
    fins_only = faint & ~body
    length_m = profiles.body_length_m
    metres_per_px = length_m / length_px
    least_px = max(preset.min_extent_px, preset.min_extent_bl * length_px) + rim
    fins, absent = [], {}

    caudal = fins_only.copy()
    caudal[:, tail:] = False
    reach_px = tail - int(np.flatnonzero(caudal.any(axis=0))[0]) if caudal.any() else 0
    if reach_px < least_px:
        absent["caudal"] = (f"nothing beyond the caudal-fin base reaches {least_px:.1f} px "
                            f"({least_px / length_px:.3f} BL): {reach_px} px")
    else:
        axis_row = float(np.mean((top[tail : tail + 2] + bottom[tail : tail + 2]) / 2))
        outline = _outline(caudal, preset)
        x = -length_m / 2 - (tail - 0.5 - outline[:, 0]) * metres_per_px
        x = np.where(outline[:, 0] >= tail - 1, -length_m / 2 + preset.overlap_bl * length_m, x)  # the root, sunk
        z = (outline[:, 1] + axis_row) * metres_per_px
        span = np.flatnonzero(caudal[:, : tail - 1].any(axis=1))
        fins.append(Fin("caudal", np.column_stack([x, z]), reach_px / length_px, (span[-1] - span[0] + 1) / length_px))

    dorsal = fins_only & (rows < top[None, :] - rim_top)
    dorsal[:, : tail] = dorsal[:, head + 1 :] = False
    above = np.where(dorsal, top[None, :] - rows, 0).max(axis=0)
    if above.max() < least_px - rim + rim_top:
        absent["dorsal"] = (f"nothing above the body's outline reaches {least_px - rim + rim_top:.1f} px "
                            f"({least_px / length_px:.3f} BL): {int(above.max())} px")
    else:
        _, labels, stats, _ = cv2.connectedComponentsWithStats(dorsal.astype(np.uint8), connectivity=8)
        rise_px = np.where(dorsal, top[None, :] - rows, 0)
        tallest = 1 + int(np.argmax([rise_px[labels == k].max() for k in range(1, len(stats))]))
        clear = (labels == tallest) & (rise_px >= rim_top + preset.min_extent_px)  # its columns clear of the rim
        spread = np.flatnonzero(clear.any(axis=0))
        region = np.zeros_like(dorsal)
        region[:, spread] = fins_only[:, spread] & (rows < top[None, spread])  # down to the body, rim included
        outline = _outline(region, preset)
        x = -length_m / 2 + (outline[:, 0] + 0.5 - tail) * metres_per_px
        station = np.clip((length_m / 2 - x) / length_m, 0.0, 1.0)
        skin_top = np.interp(station, profiles.stations, profiles.half_height_bl) * length_m
        edge_up = 0.5 - top[np.clip(np.round(outline[:, 0]).astype(int), tail, head)]  # the body's top edge, up
        rise = outline[:, 1] - edge_up
        z = skin_top + np.where(rise <= 0.5, -preset.overlap_bl * length_m, rise * metres_per_px)  # the root, sunk
        fins.append(Fin("dorsal", np.column_stack([x, z]), len(spread) / length_px,
                        float((top[spread] - np.where(region[:, spread], rows, body.shape[0]).min(axis=0)).max()) / length_px))
    kept = []
    for fin in fins:
        try:
            outline, _ = simple_outline(_without_collinear(fin.outline_m))
        except ValueError as exc:
            absent[fin.name] = str(exc)
            continue
        kept.append(Fin(fin.name, outline, fin.length_bl, fin.height_bl))
    return FinMeasurement(tuple(kept), absent)


def _without_collinear(points: np.ndarray) -> np.ndarray:
    """``points`` without repeated vertices and vertices on a straight line between their neighbours."""
    points = np.asarray(points, float)
    scale = max(float(np.ptp(points, axis=0).max()), 1e-12)
    changed = True
    while changed and len(points) > 3:
        before, after = np.roll(points, 1, axis=0), np.roll(points, -1, axis=0)
        cross = _cross(points - before, after - points)
        flat = np.abs(cross) <= 1e-9 * scale**2
        changed = bool(flat.any())
        if changed:
            points = np.delete(points, int(np.flatnonzero(flat)[0]), axis=0)
    return points


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """z-component of the cross product of 2-D vectors ``(..., 2)``."""
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def triangulate(polygon: np.ndarray) -> np.ndarray:
    """(k - 2, 3) vertex indices: ear-clipping triangulation of a simple counter-clockwise polygon ``(k, 2)``."""
    polygon = np.asarray(polygon, float)
    if polygon.ndim != 2 or polygon.shape[1] != 2 or len(polygon) < 3:
        raise ValueError(f"a polygon is (k >= 3, 2) points, got {polygon.shape}")
    remaining, faces = list(range(len(polygon))), []
    while len(remaining) > 3:
        for position in range(len(remaining)):
            a, b, c = remaining[position - 1], remaining[position], remaining[(position + 1) % len(remaining)]
            pa, pb, pc = polygon[a], polygon[b], polygon[c]
            if _cross(pb - pa, pc - pb) <= 0:
                continue  # reflex (or flat): not an ear
            others = polygon[[k for k in remaining if k not in (a, b, c)]]
            inside = ((_cross(pb - pa, others - pa) >= 0) & (_cross(pc - pb, others - pb) >= 0)
                      & (_cross(pa - pc, others - pc) >= 0))
            if not inside.any():
                faces.append((a, b, c))
                del remaining[position]
                break
        else:
            raise ValueError("the polygon is not simple (it crosses itself) or not counter-clockwise")
    faces.append(tuple(remaining))
    return np.array(faces, int)


def simple_outline(polygon: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``polygon`` ``(k, 2)`` and its triangles ``(k - 2, 3)``; a self-touching outline is replaced by its
    convex hull. ``ValueError`` when not even the hull encloses an area (a fin one pixel thin)."""
    polygon = np.asarray(polygon, float)
    try:
        return polygon, triangulate(polygon)
    except ValueError:
        hull = cv2.convexHull(polygon.astype(np.float64).astype(np.float32))[:, 0, :].astype(float)
        hull = hull if polygon_area(hull) > 0 else hull[::-1].copy()
        if len(hull) < 3 or polygon_area(hull) <= 0:
            raise ValueError(f"the fin's outline of {len(polygon)} points encloses no area") from None
        return hull, triangulate(hull)


def fin_mesh(fin: Fin, thickness_m: float) -> trimesh.Trimesh:
    """A closed prism: ``fin``'s outline at y = +-thickness/2 joined by side walls (m)."""
    if thickness_m <= 0:
        raise ValueError(f"a fin's thickness must be > 0 m, got {thickness_m}")
    outline, faces = simple_outline(fin.outline_m)
    k = len(outline)
    half = thickness_m / 2
    vertices = np.vstack([np.column_stack([outline[:, 0], np.full(k, -half), outline[:, 1]]),
                          np.column_stack([outline[:, 0], np.full(k, half), outline[:, 1]])])
    ring = np.arange(k)
    following = (ring + 1) % k
    walls = np.vstack([np.column_stack([ring, following, k + following]), np.column_stack([ring, k + following, k + ring])])
    mesh = trimesh.Trimesh(vertices, np.vstack([faces, faces[:, ::-1] + k, walls]), process=True)
    mesh.fix_normals()
    return mesh
