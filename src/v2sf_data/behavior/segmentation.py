"""Finding the fish in a frame: background, view mask, foreground, blob choice.

All thresholds are relative (to the video's own noise or to the fish's own contrast) and
all sizes are relative to the fish, so the same settings work from a 1.5 cm fry at one
third resolution to a 31 cm catfish at full resolution. Frames are grey levels
``(H, W) uint8``; the fish is darker than the tank behind it.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import cv2
import numpy as np

from v2sf_data.behavior.segmentation_kernels import histogram_median, segment_window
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
    window_bl: float = 0.9
    """While tracking, the search window's half-size around the last centroid (BL: the fish's own
    half-extent plus a fast frame-to-frame move); the whole view is searched when the window
    holds no blob or cuts the one it holds."""
    coarse_px_per_bl: int = 100
    """Candidate regions are searched on a grid of about this many pixels per body length (every
    k-th pixel of a large fish); only the chosen region is segmented at full resolution."""
    background_samples: int = 9
    """Frames (spread over the video) whose per-pixel median is the empty tank."""


DEFAULT_SEGMENTATION = SegmentationPreset()
NOISE_SAMPLE_STEP = 7
"""The background noise is measured on every 7th row and column (plenty of pixels, little time)."""


def view_mask(camera: Camera, tank: Tank) -> np.ndarray:
    """Pixels ``(H, W) bool`` of a view that look into the water (walls, air and what lies beyond excluded).

    The view's image plane spans two tank axes (x, y for the top view; x, z for the front
    view); a pixel is inside when both coordinates lie within the water volume.
    """
    origin, right, down = camera.unproject(np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]))  # the map is affine
    u = np.arange(camera.width, dtype=np.float64)[None, :]
    v = np.arange(camera.height, dtype=np.float64)[:, None]
    extent = np.array([tank.length_m, tank.width_m, tank.water_depth_m])
    in_plane = np.flatnonzero(np.abs(np.asarray(camera.rotation)[:2]).sum(axis=0) > 0.5)
    inside = np.ones((camera.height, camera.width), bool)
    for axis in in_plane:
        coordinate = origin[axis]
        for pixels, direction in ((u, right), (v, down)):  # an image axis along which it does not change is left out
            if direction[axis] != origin[axis]:
                coordinate = coordinate + pixels * (direction[axis] - origin[axis])
        inside &= (coordinate > 0) & (coordinate < extent[axis])
    return inside


@dataclass(frozen=True)
class Background:
    """The empty view: median grey levels (0 outside the water) and the candidate threshold."""

    image: np.ndarray
    """(H, W) uint8, 0 where ``mask`` is False (so nothing there is ever darker)."""
    mask: np.ndarray
    """(H, W) bool, pixels that look into the water."""
    threshold: float
    """Grey levels a pixel must be darker than the background by to be a candidate."""
    _grids: dict[tuple[int, int, int], np.ndarray] = field(default_factory=dict, init=False, repr=False,
                                                           compare=False)
    """``image[row::step, column::step]`` by ``(step, row, column)``: the candidate search's strided reads,
    copied once per background instead of once per frame."""

    def strided(self, v0: int, v1: int, u0: int, u1: int, step: int) -> np.ndarray:
        """``image[v0:v1:step, u0:u1:step]`` (rows contiguous), cut from a grid kept for the next frames."""
        key = (step, v0 % step, u0 % step)
        grid = self._grids.get(key)
        if grid is None:
            grid = self._grids[key] = np.ascontiguousarray(self.image[key[1] :: step, key[2] :: step])
        rows, columns = (max(0, -(-(end - begin) // step)) for begin, end in ((v0, v1), (u0, u1)))
        return grid[v0 // step : v0 // step + rows, u0 // step : u0 // step + columns]

    @classmethod
    def from_frames(cls, frames: list[np.ndarray], mask: np.ndarray,
                    preset: SegmentationPreset = DEFAULT_SEGMENTATION) -> Background:
        """Per-pixel median (upper median for an even count) of grey frames ``[(H, W) uint8, ...]``; the threshold from their robust noise."""
        if len(frames) < 3:
            raise ValueError(f"a median background needs at least 3 frames, got {len(frames)}")
        if any(frame.shape != mask.shape for frame in frames):
            raise ValueError(f"frames of {frames[0].shape} do not match the view's {mask.shape} pixels; "
                             "is the calibration in recording.json for this video?")
        median = _median(frames, mask.any(axis=1))  # rows without water stay 0, as the mask leaves them
        grid = (slice(None, None, NOISE_SAMPLE_STEP),) * 2  # every k-th row and column sets the noise
        inside = mask[grid]
        residual = np.stack([frame[grid][inside] for frame in frames]).astype(np.int16) - median[grid][inside]
        counts = np.bincount(np.abs(residual).ravel(), minlength=256)  # np.median's value without sorting 0.6 M values
        sigma = 1.4826 * float(histogram_median(counts)) + 0.5  # MAD; +0.5: quantised grey levels
        image = cv2.bitwise_and(median, median, mask=mask.astype(np.uint8))
        return cls(image, mask, preset.noise_threshold * sigma)


MEDIAN_BAND_ROWS = 32
"""The median runs on bands of this many rows: a band of every frame stays in the CPU cache through
the whole network (a full 2736 x 1824 frame per step does not; measured 5x slower)."""


@functools.lru_cache(maxsize=None)
def _median_network(n: int) -> tuple[tuple[int, int, bool, bool], ...]:
    """The comparators ``(i, j, keep_min, keep_max)`` of the odd-even transposition sort of ``n``
    values that the middle one (index ``n // 2``) depends on; the others are dropped (30 of 36
    for 9 values, and of those only the minimum or the maximum where the other is never read)."""
    comparators = [(i, i + 1) for round_ in range(n) for i in range(round_ % 2, n - 1, 2)]
    needed, kept = {n // 2}, []
    for i, j in reversed(comparators):
        keep_min, keep_max = i in needed, j in needed
        if keep_min or keep_max:
            kept.append((i, j, keep_min, keep_max))
            needed |= {i, j}
    return tuple(reversed(kept))


def _median(frames: list[np.ndarray], rows: np.ndarray | None = None) -> np.ndarray:
    """Per-pixel (upper) median of uint8 frames by a sorting network of element-wise min/max (a few
    times faster than a partition along a stacked axis), band by band (:data:`MEDIAN_BAND_ROWS`);
    with ``rows (H,) bool``, bands holding none of those rows are left 0 (not computed)."""
    median, network = np.empty_like(frames[0]), _median_network(len(frames))
    for start in range(0, median.shape[0], MEDIAN_BAND_ROWS):
        if rows is not None and not rows[start : start + MEDIAN_BAND_ROWS].any():
            median[start : start + MEDIAN_BAND_ROWS] = 0
            continue
        band = [frame[start : start + MEDIAN_BAND_ROWS] for frame in frames]
        for i, j, keep_min, keep_max in network:
            low = cv2.min(band[i], band[j]) if keep_min else band[i]
            band[j] = cv2.max(band[i], band[j]) if keep_max else band[j]
            band[i] = low
        median[start : start + MEDIAN_BAND_ROWS] = band[len(frames) // 2]
    return median


@dataclass(frozen=True)
class Blob:
    """One dark region (the fish's body), in image pixels."""

    contour: np.ndarray
    """(k, 2) outer contour points (u, v), pixel centres."""
    centroid: np.ndarray
    """(2,) area centroid (u, v) of the region the contour encloses."""
    area: float
    """Area enclosed by the contour (px^2)."""
    bbox: tuple[int, int, int, int]
    """(u_min, v_min, u_max, v_max) of the region's pixels, inclusive."""
    cut_by_edge: bool
    """The region touches the image border: part of the fish is out of view."""


def find_fish(frame: np.ndarray, background: Background, previous: np.ndarray | None = None,
              body_length_px: float | None = None, preset: SegmentationPreset = DEFAULT_SEGMENTATION,
              compiled: bool = True) -> Blob | None:
    """The fish in one grey frame: the largest dark blob in the water or, once tracked (``previous``
    centroid and ``body_length_px`` known), the largest one near the previous centroid. None if none.

    ``compiled``: each window's search as one numba pass (:mod:`.segmentation_kernels`, the default);
    False: the same steps through OpenCV and NumPy (the reference; the same blob, bit for bit)."""
    find_in = _find_in_compiled if compiled else _find_in
    if frame.dtype != np.uint8 or frame.shape != background.image.shape:
        raise ValueError(f"frame of {frame.shape} {frame.dtype} does not match the background's "
                         f"{background.image.shape} uint8 grey levels; pass FrameReader(..., luma=True)'s frames")
    if previous is not None and body_length_px:
        half = preset.window_bl * body_length_px
        u0, v0 = (max(int(c - half), 0) for c in previous)
        u1, v1 = min(int(previous[0] + half) + 1, frame.shape[1]), min(int(previous[1] + half) + 1, frame.shape[0])
        if u1 > u0 and v1 > v0:
            blob = find_in(frame, background, (u0, v0, u1, v1), previous, body_length_px, preset)
            if blob is not None and not _touches(blob, (u0, v0, u1, v1), frame.shape):
                return blob
    return find_in(frame, background, (0, 0, frame.shape[1], frame.shape[0]), previous, body_length_px, preset)


def _touches(blob: Blob, window: tuple[int, int, int, int], shape: tuple[int, int]) -> bool:
    """The blob reaches a side of the window that is not the image border (the window may cut it)."""
    u0, v0, u1, v1 = window
    left, top, right, bottom = blob.bbox
    return bool((u0 > 0 and left <= u0) or (v0 > 0 and top <= v0)
                or (u1 < shape[1] and right >= u1 - 1) or (v1 < shape[0] and bottom >= v1 - 1))


def _above(image: np.ndarray, threshold: float) -> np.ndarray:
    """``(image > threshold)`` as uint8 0/1 of a uint8 image, in one pass (OpenCV floors the threshold
    of an 8-bit image, which for integer grey levels is the same test)."""
    return cv2.threshold(image, threshold, 1, cv2.THRESH_BINARY)[1]


def _coarse_step(body_length_px: float | None, shape: tuple[int, int], preset: SegmentationPreset) -> int:
    """Pixel step of the candidate search: about ``coarse_px_per_bl`` samples per body length."""
    if body_length_px:
        return max(1, int(body_length_px // preset.coarse_px_per_bl))
    return max(1, min(shape) // (4 * preset.coarse_px_per_bl))


CHOICE_IN_PYTHON = 64
"""Up to this many regions the choice among them is a loop over Python numbers (a tenth of the time of
the array calls for the few regions of a frame); more go through NumPy."""


def _choose(stats: np.ndarray, centroids: np.ndarray, step: int, origin: tuple[int, int], previous: np.ndarray | None,
            gate_px: float, min_area_px: int) -> int | None:
    """The label of the largest region (the lowest label among equals) whose area (in full-resolution
    pixels) is at least ``min_area_px`` or, with a ``previous`` centroid, the largest one of those within
    ``gate_px`` of it when there is one; None if no region is large enough. ``stats``, ``centroids``:
    OpenCV's connected components on the grid of every ``step``-th pixel from ``origin`` (u, v)."""
    area = stats[1:, cv2.CC_STAT_AREA]
    if len(area) <= CHOICE_IN_PYTHON:
        best = near = -1
        best_area = near_area = -1
        u0, v0 = origin
        pu, pv = (float(previous[0]), float(previous[1])) if previous is not None else (0.0, 0.0)
        for label, (size, (cu, cv)) in enumerate(zip(area.tolist(), centroids[1:].tolist())):
            if size * step * step < min_area_px:
                continue
            if size > best_area:
                best, best_area = label, size
            if previous is not None and size > near_area:
                du, dv = cu * step + u0 - pu, cv * step + v0 - pv
                if math.sqrt(du * du + dv * dv) <= gate_px:
                    near, near_area = label, size
        return None if best < 0 else (near if near >= 0 else best) + 1
    big = area * step**2 >= min_area_px
    if not big.any():
        return None
    chosen = int(np.argmax(np.where(big, area, -1))) + 1
    if previous is not None:
        distance = np.linalg.norm(centroids[1:] * step + origin - previous, axis=1)
        near = big & (distance <= gate_px)
        if near.any():
            chosen = int(np.argmax(np.where(near, area, -1))) + 1
    return chosen


def _find_in(frame: np.ndarray, background: Background, window: tuple[int, int, int, int], previous: np.ndarray | None,
             body_length_px: float | None, preset: SegmentationPreset) -> Blob | None:
    """Coarse to fine: candidate regions on every ``step``-th pixel of the window, then the chosen
    one's box at full resolution (relative body threshold, largest part, outline)."""
    u0, v0, u1, v1 = window
    step = _coarse_step(body_length_px, frame.shape, preset)
    coarse = cv2.subtract(background.strided(v0, v1, u0, u1, step), np.ascontiguousarray(frame[v0:v1:step, u0:u1:step]))
    candidates = _above(coarse, background.threshold)
    # 16-bit labels where they cannot overflow (8-connected regions: at most one per 2 x 2 block): 2.5x faster
    label_type = cv2.CV_16U if -(-coarse.shape[0] // 2) * -(-coarse.shape[1] // 2) < 2**16 else cv2.CV_32S
    _, labels, stats, centroids = cv2.connectedComponentsWithStats(candidates, connectivity=8, ltype=label_type)
    chosen = _choose(stats, centroids, step, (u0, v0), previous if body_length_px else None,
                     preset.gate_bl * (body_length_px or 0.0), preset.min_area_px)
    if chosen is None:
        return None
    x, y, w, h = (int(stats[chosen, k]) for k in (cv2.CC_STAT_LEFT, cv2.CC_STAT_TOP, cv2.CC_STAT_WIDTH, cv2.CC_STAT_HEIGHT))
    pad = step + 2
    height, width = frame.shape
    x0, y0 = max(u0 + x * step - pad, 0), max(v0 + y * step - pad, 0)
    x1, y1 = min(u0 + (x + w) * step + pad, width), min(v0 + (y + h) * step + pad, height)
    inside = coarse[y : y + h, x : x + w][labels[y : y + h, x : x + w] == chosen]
    contrast = float(np.partition(inside, int(0.9 * (len(inside) - 1)))[int(0.9 * (len(inside) - 1))])  # P90
    box = cv2.subtract(background.image[y0:y1, x0:x1], frame[y0:y1, x0:x1])
    body = _above(box, max(background.threshold, preset.body_fraction * contrast))
    contours, _ = cv2.findContours(body, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    if not contours:
        return None
    outline = max(contours, key=cv2.contourArea)  # the largest dark part: the body without loose fin pixels
    moments = cv2.moments(outline)
    if moments["m00"] <= 0:
        return None
    left, top, w, h = cv2.boundingRect(outline)
    bbox = (left + x0, top + y0, left + x0 + w - 1, top + y0 + h - 1)
    cut = bool(bbox[0] == 0 or bbox[1] == 0 or bbox[2] == width - 1 or bbox[3] == height - 1)
    centroid = np.array([moments["m10"], moments["m01"]]) / moments["m00"] + (x0, y0)
    return Blob(outline[:, 0, :].astype(float) + (x0, y0), centroid, float(moments["m00"]), bbox, cut)


def _find_in_compiled(frame: np.ndarray, background: Background, window: tuple[int, int, int, int],
                      previous: np.ndarray | None, body_length_px: float | None,
                      preset: SegmentationPreset) -> Blob | None:
    """:func:`_find_in` as one compiled pass (:func:`.segmentation_kernels.segment_window`)."""
    u0, v0, u1, v1 = window
    step = _coarse_step(body_length_px, frame.shape, preset)
    tracked = previous is not None and bool(body_length_px)
    pu, pv = (float(previous[0]), float(previous[1])) if tracked else (0.0, 0.0)
    contour, cu, cv, area, *bbox = segment_window(frame, background.image, u0, v0, u1, v1, step, background.threshold,
                                                  tracked, pu, pv, preset.gate_bl * (body_length_px or 0.0),
                                                  preset.min_area_px, preset.body_fraction)
    if not len(contour):
        return None
    height, width = frame.shape
    cut = bool(bbox[0] == 0 or bbox[1] == 0 or bbox[2] == width - 1 or bbox[3] == height - 1)
    return Blob(contour, np.array([cu, cv]), area, tuple(bbox), cut)
