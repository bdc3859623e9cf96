"""How well the mesh matches the fish: the paper's silhouette IoU protocol.

The mesh's lateral orthographic silhouette (seen along y: x along the image, z up) is
compared with the segmented canonical frame (``canonical_mask.png`` from extraction).
The silhouette is first aligned by a similarity (4 DOF: rotation, uniform scale,
translation) from the two masks' moments, trying the four head/belly orientations; then
refined by an affine (6 DOF) maximising the correlation of the two masks (OpenCV's ECC).
The IoU after each alignment is reported; the paper's mean affine IoU is 0.88 on its
eight cleanest fish.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import trimesh

from v2sf_data.planar import rotation_2d

SILHOUETTE_PX = 400
"""Length of the rendered silhouette (px) before alignment."""
_SUBPIXEL_BITS = 4
_SUBPIXEL = 1 << _SUBPIXEL_BITS


@dataclass(frozen=True)
class SilhouetteFit:
    similarity_iou: float
    affine_iou: float


def lateral_silhouette(mesh: trimesh.Trimesh, length_px: int = SILHOUETTE_PX) -> np.ndarray:
    """(h, w) bool: the mesh seen from the side (x to the right, z up), ``length_px`` long."""
    xz = mesh.vertices[:, [0, 2]] * np.array([1.0, -1.0])  # image rows grow downwards
    scale = length_px / np.ptp(xz[:, 0])
    pixels = (xz - xz.min(axis=0)) * scale + 2
    size = np.ceil(pixels.max(axis=0)).astype(int) + 3
    image = np.zeros((size[1], size[0]), np.uint8)
    # one triangle at a time (a single fillPoly of all of them leaves holes where triangles overlap
    # or fall between pixel centres: a 600 px catfish came out a quarter empty), sub-pixel vertices
    for triangle in np.round(pixels[mesh.faces] * _SUBPIXEL).astype(np.int32):
        cv2.fillConvexPoly(image, triangle, 1, lineType=cv2.LINE_8, shift=_SUBPIXEL_BITS)
    return image.astype(bool)


def iou(a: np.ndarray, b: np.ndarray) -> float:
    union = np.logical_or(a, b).sum()
    return float(np.logical_and(a, b).sum() / union) if union else 0.0


def _moments(mask: np.ndarray) -> tuple[np.ndarray, float, float]:
    m = cv2.moments(mask.astype(np.uint8), binaryImage=True)
    centre = np.array([m["m10"], m["m01"]]) / m["m00"]
    angle = 0.5 * np.arctan2(2 * m["mu11"], m["mu20"] - m["mu02"])
    return centre, angle, m["m00"]


def _similarity(source: np.ndarray, target: np.ndarray, flip_x: bool, flip_y: bool) -> np.ndarray:
    """2x3 affine mapping ``source`` pixels onto ``target``'s by moments (with optional flips)."""
    (cs, angle_s, area_s), (ct, angle_t, area_t) = _moments(source), _moments(target)
    scale = np.sqrt(area_t / area_s)
    rotation = angle_t - angle_s
    flip = np.diag([-1.0 if flip_x else 1.0, -1.0 if flip_y else 1.0])
    turn = rotation_2d(angle_s)
    flip_in_axes = turn @ flip @ turn.T  # flips about the source's own principal axes
    rotate = rotation_2d(rotation)
    linear = scale * rotate @ flip_in_axes
    return np.column_stack([linear, ct - linear @ cs])


def _warp(mask: np.ndarray, matrix: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    return cv2.warpAffine(mask.astype(np.float32), matrix, (shape[1], shape[0]), flags=cv2.INTER_LINEAR) > 0.5


def silhouette_fit(mesh: trimesh.Trimesh, mask: np.ndarray) -> SilhouetteFit:
    """IoU of the mesh's lateral silhouette with ``mask`` after similarity, then affine alignment."""
    mask = np.asarray(mask, bool)
    if mask.sum() == 0:
        raise ValueError("the canonical mask is empty")
    rendered = lateral_silhouette(mesh, max(int(np.ptp(np.flatnonzero(mask.any(axis=0)))) + 1, 16))
    candidates = [_similarity(rendered, mask, fx, fy) for fx in (False, True) for fy in (False, True)]
    scored = [(iou(_warp(rendered, matrix, mask.shape), mask), matrix) for matrix in candidates]
    best_iou, best = max(scored, key=lambda item: item[0])
    target = cv2.GaussianBlur(mask.astype(np.float32), (0, 0), 1.0)
    # ECC warps the input into the template's frame with the inverse map: start from the inverse similarity
    warp = cv2.invertAffineTransform(best).astype(np.float32)
    source = cv2.GaussianBlur(rendered.astype(np.float32), (0, 0), 1.0)
    try:
        _, warp = cv2.findTransformECC(target, source, warp, cv2.MOTION_AFFINE,
                                       (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 100, 1e-6), None, 1)
        refined = cv2.warpAffine(rendered.astype(np.float32), warp, (mask.shape[1], mask.shape[0]),
                                 flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP) > 0.5
        affine_iou = max(iou(refined, mask), best_iou)
    except cv2.error:  # ECC did not converge: the similarity stands
        affine_iou = best_iou
    return SilhouetteFit(best_iou, affine_iou)
