"""A fish's midline from its silhouette contour, without skeletonisation.

The two ends of the body are the contour point farthest from the centroid and the point
farthest from that one; the contour splits there into two sides, each resampled to the
same number of points by arc length, and the midline is their average. The head is the
end of the wider half (every species of the benchmark is widest in its front half);
:func:`orient` keeps the head consistent from frame to frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import gaussian_filter1d

N_MIDLINE_POINTS = 41
CONTOUR_SMOOTHING = 0.01
"""Gaussian smoothing of the contour, as a fraction of its perimeter."""
MAX_OUTLINE_POINTS = 200
"""Cross-sections are found on at most this many outline points (every k-th of a long contour)."""
TIP_ANCHOR = 2
"""Midline points from each end to this index are re-placed on a line from the end face (2 of 40
steps: 5% of the length)."""
TIP_FACE = 0.01
"""Outline points within this fraction of the length of the furthest one form an end's face."""


@dataclass(frozen=True)
class Midline:
    """An ordered midline ``points (n, 2)`` and the body's half-width ``(n,)`` along it (pixels)."""

    points: np.ndarray
    half_width: np.ndarray

    def reversed(self) -> Midline:
        return Midline(self.points[::-1].copy(), self.half_width[::-1].copy())

    @property
    def length(self) -> float:
        return float(np.linalg.norm(np.diff(self.points, axis=0), axis=1).sum())


def _resample(chain: np.ndarray, n: int) -> np.ndarray:
    step = np.hypot(*np.diff(chain, axis=0).T)
    along = np.concatenate([[0.0], np.cumsum(step)])
    target = np.linspace(0.0, along[-1], n)
    return np.column_stack([np.interp(target, along, chain[:, k]) for k in (0, 1)])


def midline_from_contour(contour: np.ndarray, centroid: np.ndarray, n_points: int = N_MIDLINE_POINTS) -> Midline:
    """Midline of a closed silhouette contour ``(k, 2)`` (pixels), head first."""
    contour = np.asarray(contour, dtype=float)
    if len(contour) < 8:
        raise ValueError(f"contour has {len(contour)} points; a fish outline needs at least 8")
    perimeter = float(np.hypot(*np.diff(np.vstack([contour, contour[:1]]), axis=0).T).sum())
    sigma = max(1.0, CONTOUR_SMOOTHING * len(contour))
    smooth = gaussian_filter1d(contour, sigma, axis=0, mode="wrap")
    first = int(np.argmax(np.hypot(*(smooth - centroid).T)))
    second = int(np.argmax(np.hypot(*(smooth - smooth[first]).T)))
    start, end = sorted((first, second))
    side_a = smooth[start : end + 1]
    side_b = np.vstack([smooth[end:], smooth[: start + 1]])[::-1]
    if len(side_a) < 3 or len(side_b) < 3 or perimeter <= 0:
        raise ValueError("degenerate contour: its two sides could not be separated")
    a, b = _resample(side_a, n_points), _resample(side_b, n_points)
    outline = smooth[:: max(1, len(smooth) // MAX_OUTLINE_POINTS)]
    centre, half_width = _recentre((a + b) / 2, outline)
    line = Midline(centre, half_width)
    front, back = line.half_width[: n_points * 2 // 5].mean(), line.half_width[-(n_points * 2 // 5) :].mean()
    return line if front >= back else line.reversed()


def _recentre(centre: np.ndarray, outline: np.ndarray, passes: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """Move each inner midline point to the middle of the body's cross-section through it
    (perpendicular to the midline), then re-place the two tips (:func:`_place_tip`).
    Returns the points and the half-width at each."""
    centre = centre.copy()
    half_width = np.zeros(len(centre))
    for _ in range(passes):
        tangent = np.gradient(centre, axis=0)
        tangent /= np.hypot(tangent[:, 0], tangent[:, 1])[:, None] + 1e-12
        normal = np.column_stack([-tangent[:, 1], tangent[:, 0]])
        # (outline_k - centre_n) . t_n for every pair, as two small matrix products
        along = np.abs(tangent @ outline.T - np.sum(tangent * centre, axis=1, keepdims=True))
        across = normal @ outline.T - np.sum(normal * centre, axis=1, keepdims=True)
        left = np.argmin(np.where(across > 0, along, np.inf), axis=1)
        right = np.argmin(np.where(across < 0, along, np.inf), axis=1)
        rows = np.arange(len(centre))
        inner = slice(1, len(centre) - 1)
        middle = (outline[left] + outline[right]) / 2
        half_width = (across[rows, left] - across[rows, right]) / 2
        centre[inner] = middle[inner]
        length = float(np.hypot(*np.diff(centre, axis=0).T).sum())
        centre = _place_tip(centre, outline, length)
        centre = _place_tip(centre[::-1], outline, length)[::-1]
    half_width[[0, -1]] = 0.0
    return _resample(centre, len(centre)), half_width


def _place_tip(centre: np.ndarray, outline: np.ndarray, length: float) -> np.ndarray:
    """Put the first point at the middle of the body's end face and the points between it and
    ``TIP_ANCHOR`` on the straight line to there.

    Near a blunt end the cross-sections run into the end face instead of the sides, so the
    points there are not trusted: the end direction comes from the anchor and a point further
    in, and the tip is the centre of the outline points that lie furthest ahead along it
    (within ``TIP_FACE`` of the midline's ``length``), which for a pointed end is the apex and
    for a blunt one the middle of its face.
    """
    anchor, inner = centre[TIP_ANCHOR], centre[2 * TIP_ANCHOR + 1]
    direction = anchor - inner
    direction /= np.linalg.norm(direction) + 1e-12
    side = np.array([-direction[1], direction[0]])
    ahead = (outline - anchor) @ direction
    across = (outline - anchor) @ side
    face = ahead >= ahead.max() - TIP_FACE * length
    middle = np.sort(across[face])  # the median of a few points (np.median costs 10x here)
    centre_of_face = (middle[(len(middle) - 1) // 2] + middle[len(middle) // 2]) / 2
    tip = anchor + max(float(ahead.max()), 0.0) * direction + float(centre_of_face) * side
    fraction = np.linspace(0.0, 1.0, TIP_ANCHOR + 1)[:, None]
    placed = centre.copy()
    placed[: TIP_ANCHOR + 1] = tip + fraction * (anchor - tip)
    return placed


def orient(line: Midline, previous_head: np.ndarray | None) -> Midline:
    """``line`` turned so its head is the end nearer the previous frame's head (if known)."""
    if previous_head is None:
        return line
    if np.linalg.norm(line.points[-1] - previous_head) < np.linalg.norm(line.points[0] - previous_head):
        return line.reversed()
    return line
