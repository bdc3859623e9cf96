"""Finding the fish in a top-view frame: background, tank mask, foreground, blob choice.

All thresholds are relative (to the frame's own noise or to the fish's own contrast) and
all sizes are relative to the blob, so the same settings work from a 1.5 cm fry at one
third resolution to a 31 cm catfish at full resolution.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from v2sf_data.recording import Camera, Tank


@dataclass(frozen=True)
class SegmentationPreset:
    noise_threshold: float = 6.0
    """A pixel is a candidate when darker than the background by this many noise sigmas."""
    body_fraction: float = 0.45
    """Final threshold as a fraction of the blob's own contrast (translucent fins fall below)."""
    min_area_px: int = 12
    """Smaller blobs are noise, whatever the scale."""
    gate_bl: float = 1.0
    """A blob whose centroid moved more than this many body lengths since the last frame is not taken
    while a closer one exists."""


DEFAULT_SEGMENTATION = SegmentationPreset()


def grey(frame: np.ndarray) -> np.ndarray:
    """Float32 grey levels ``(H, W)`` of an RGB frame ``(H, W, 3)``."""
    return frame.astype(np.float32).mean(axis=2)


def median_background(frames: list[np.ndarray]) -> np.ndarray:
    """Per-pixel median of grey frames ``[(H, W), ...]``: the empty tank where the fish keeps moving."""
    if len(frames) < 3:
        raise ValueError(f"a median background needs at least 3 frames, got {len(frames)}")
    return np.median(np.stack(frames), axis=0).astype(np.float32)


def tank_mask(camera: Camera, tank: Tank) -> np.ndarray:
    """Pixels ``(H, W) bool`` of the top view that look into the tank (the walls and what lies beyond excluded)."""
    v, u = np.mgrid[0 : camera.height, 0 : camera.width]
    world = camera.unproject(np.column_stack([u.ravel(), v.ravel()])).reshape(camera.height, camera.width, 3)
    return (world[..., 0] > 0) & (world[..., 0] < tank.length_m) & (world[..., 1] > 0) & (world[..., 1] < tank.width_m)


def noise_sigma(difference: np.ndarray, roi: np.ndarray) -> float:
    """Robust standard deviation (MAD) of a background difference inside ``roi``."""
    values = difference[roi]
    return float(1.4826 * np.median(np.abs(values - np.median(values)))) + 1e-3


@dataclass(frozen=True)
class Blob:
    """One connected dark region: its mask (in its bounding box), contour and centroid, in pixels."""

    mask: np.ndarray
    """(h, w) bool inside the box."""
    origin: tuple[int, int]
    """(u, v) of the box's top-left pixel."""
    contour: np.ndarray
    """(k, 2) outer contour points (u, v), in image pixels."""
    centroid: np.ndarray
    """(2,) area centroid (u, v)."""
    area: int


def find_fish(frame_grey: np.ndarray, background: np.ndarray, roi: np.ndarray,
              previous: np.ndarray | None = None, body_length_px: float | None = None,
              preset: SegmentationPreset = DEFAULT_SEGMENTATION) -> Blob | None:
    """The fish in one frame: the largest dark blob inside the tank (or, once the fish is
    being tracked, the largest one near its previous centroid). None if there is none."""
    darker = np.where(roi, background - frame_grey, 0.0).astype(np.float32)
    sigma = noise_sigma(darker, roi)
    candidates = (darker > preset.noise_threshold * sigma).astype(np.uint8)
    count, labels, stats, centroids = cv2.connectedComponentsWithStats(candidates, connectivity=8)
    order = [i for i in np.argsort(-stats[1:, cv2.CC_STAT_AREA]) + 1 if stats[i, cv2.CC_STAT_AREA] >= preset.min_area_px]
    if not order:
        return None
    chosen = order[0]
    if previous is not None and body_length_px:
        near = [i for i in order if np.linalg.norm(centroids[i] - previous) <= preset.gate_bl * body_length_px]
        chosen = near[0] if near else chosen
    x, y, w, h = (int(stats[chosen, k]) for k in (cv2.CC_STAT_LEFT, cv2.CC_STAT_TOP, cv2.CC_STAT_WIDTH, cv2.CC_STAT_HEIGHT))
    pad = 2
    x0, y0 = max(x - pad, 0), max(y - pad, 0)
    x1, y1 = min(x + w + pad, frame_grey.shape[1]), min(y + h + pad, frame_grey.shape[0])
    box = darker[y0:y1, x0:x1]
    region = labels[y0:y1, x0:x1] == chosen
    contrast = float(np.percentile(box[region], 90))
    body = (box > preset.body_fraction * contrast) & cv2.dilate(region.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    count, sub_labels, sub_stats, _ = cv2.connectedComponentsWithStats(body.astype(np.uint8), connectivity=8)
    if count < 2:
        return None
    largest = 1 + int(np.argmax(sub_stats[1:, cv2.CC_STAT_AREA]))
    mask = sub_labels == largest
    contours, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    contour = max(contours, key=len)[:, 0, :].astype(float) + [x0, y0]
    v, u = np.nonzero(mask)
    return Blob(mask, (x0, y0), contour, np.array([u.mean() + x0, v.mean() + y0]), int(mask.sum()))
