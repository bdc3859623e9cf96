"""A fish's midline from its silhouette contour, without skeletonisation.

The two ends of the body are the contour point farthest from the centroid and the point
farthest from that one; the contour splits there into two sides, each resampled to the
same number of points by arc length, and the midline is their average. The head is the
end of the wider half (every species of the benchmark is widest in its front half);
:func:`orient` keeps the head consistent from frame to frame.

Two implementations of the same steps: NumPy (``compiled=False``, the reference) and one
numba kernel (the default: the NumPy one is some forty small array calls on a 1,500-point
outline, 1-2 ms a full-resolution frame, about 10x the kernel's time). They agree to float
rounding (``tests/v2sf_data/behavior/test_contour_midline.py``): the kernel sums in its own
order where NumPy hands a product to BLAS.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numba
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


def midline_from_contour(contour: np.ndarray, centroid: np.ndarray, n_points: int = N_MIDLINE_POINTS,
                         compiled: bool = True) -> Midline:
    """Midline of a closed silhouette contour ``(k, 2)`` (pixels), head first. ``compiled=False``:
    the NumPy reference implementation of the same steps (equal to float rounding)."""
    contour = np.asarray(contour, dtype=float)
    if contour.ndim != 2 or contour.shape[1] != 2:
        raise ValueError(f"contour must be (k, 2) points, got shape {contour.shape}")
    if len(contour) < 8:
        raise ValueError(f"contour has {len(contour)} points; a fish outline needs at least 8")
    if not np.isfinite(contour).all():
        raise ValueError("contour contains NaN or infinite values")
    if n_points < 2 * TIP_ANCHOR + 2:
        raise ValueError(f"a midline needs at least {2 * TIP_ANCHOR + 2} points, got {n_points}")
    sigma = max(1.0, CONTOUR_SMOOTHING * len(contour))
    if compiled:
        points, half_width = np.empty((n_points, 2)), np.empty(n_points)
        centre = np.asarray(centroid, dtype=float)
        if not _midline_kernel(np.ascontiguousarray(contour), _gaussian_weights(sigma), float(centre[0]),
                               float(centre[1]), MAX_OUTLINE_POINTS, TIP_ANCHOR, TIP_FACE, points, half_width):
            raise ValueError("degenerate contour: its two sides could not be separated")
        return Midline(points, half_width)
    perimeter = float(np.hypot(*np.diff(np.vstack([contour, contour[:1]]), axis=0).T).sum())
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


@functools.lru_cache(maxsize=4096)
def _gaussian_weights(sigma: float) -> np.ndarray:
    """The taps ``(2 r + 1,)`` of :func:`scipy.ndimage.gaussian_filter1d` at ``sigma`` (its default
    truncation at 4 sigma), which the kernel applies as that filter does."""
    radius = int(4.0 * sigma + 0.5)
    x = np.arange(-radius, radius + 1)
    weights = np.exp(-0.5 / (sigma * sigma) * x**2)
    weights /= weights.sum()
    weights.setflags(write=False)  # shared by every call at this sigma
    return weights


@numba.njit(cache=True, nogil=True)
def _resample_into(chain, n, out):  # pragma: no cover - compiled
    """:func:`_resample` of ``chain (m, 2)`` into ``out (n, 2)`` (np.interp's rule: exact at the knots)."""
    m = chain.shape[0]
    along = np.empty(m)
    along[0] = 0.0
    for i in range(1, m):
        along[i] = along[i - 1] + np.hypot(chain[i, 0] - chain[i - 1, 0], chain[i, 1] - chain[i - 1, 1])
    step = along[m - 1] / (n - 1)
    j = 0
    for i in range(n):
        target = i * step if i < n - 1 else along[m - 1]
        while j < m - 1 and along[j + 1] <= target:
            j += 1
        for k in range(2):
            if j == m - 1 or along[j] == target:
                out[i, k] = chain[j, k]
            else:
                slope = (chain[j + 1, k] - chain[j, k]) / (along[j + 1] - along[j])
                out[i, k] = slope * (target - along[j]) + chain[j, k]


@numba.njit(cache=True, nogil=True)
def _pairwise_sum(values):  # pragma: no cover - compiled
    """NumPy's sum of a short contiguous array (up to 128 values: eight running sums)."""
    n = values.shape[0]
    if n < 8:
        total = 0.0
        for i in range(n):
            total += values[i]
        return total
    r = values[:8].copy()
    i = 8
    while i < n - n % 8:
        for j in range(8):
            r[j] += values[i + j]
        i += 8
    total = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]))
    while i < n:
        total += values[i]
        i += 1
    return total


@numba.njit(cache=True, nogil=True)
def _place_tip_kernel(centre, outline, length, anchor_index, tip_face, reverse):  # pragma: no cover - compiled
    """:func:`_place_tip` in place on ``centre`` (its last point first when ``reverse``)."""
    n = centre.shape[0]
    a = n - 1 - anchor_index if reverse else anchor_index
    b = n - 1 - (2 * anchor_index + 1) if reverse else 2 * anchor_index + 1
    ax, ay = centre[a, 0], centre[a, 1]
    dx, dy = ax - centre[b, 0], ay - centre[b, 1]
    norm = np.sqrt(dx * dx + dy * dy) + 1e-12
    dx, dy = dx / norm, dy / norm
    sx, sy = -dy, dx
    m = outline.shape[0]
    ahead, across = np.empty(m), np.empty(m)
    furthest = -np.inf
    for k in range(m):
        ox, oy = outline[k, 0] - ax, outline[k, 1] - ay
        ahead[k] = ox * dx + oy * dy
        across[k] = ox * sx + oy * sy
        furthest = max(furthest, ahead[k])
    face = across[ahead >= furthest - tip_face * length]
    face.sort()
    middle = (face[(face.shape[0] - 1) // 2] + face[face.shape[0] // 2]) / 2
    reach = max(furthest, 0.0)
    tx, ty = ax + reach * dx + middle * sx, ay + reach * dy + middle * sy
    for i in range(anchor_index + 1):
        fraction = i / anchor_index
        row = n - 1 - i if reverse else i
        centre[row, 0] = tx + fraction * (ax - tx)
        centre[row, 1] = ty + fraction * (ay - ty)


@numba.njit(cache=True, nogil=True)
def _midline_kernel(contour, weights, cx, cy, max_outline, anchor_index, tip_face, points, half_width):  # pragma: no cover
    """:func:`midline_from_contour`'s NumPy steps in one pass: smoothing, ends, sides, cross-sections,
    tips, head. Writes ``points (n, 2)`` and ``half_width (n,)``; False for a degenerate contour."""
    k, n = contour.shape[0], points.shape[0]
    radius = weights.shape[0] // 2
    smooth = np.empty((k, 2))
    line, total = np.empty(k + 2 * radius), np.empty(k)
    for c in range(2):  # scipy.ndimage's correlate1d of a symmetric kernel, periodic ends, in its order of sums
        for i in range(k + 2 * radius):
            line[i] = contour[(i - radius) % k, c]
        centre, middle = line[radius:], weights[radius]
        for i in range(k):
            total[i] = centre[i] * middle
        for j in range(radius, 0, -1):  # term by term over the whole line (the outermost first, as scipy)
            before, after, w = line[radius - j :], line[radius + j :], weights[radius - j]
            for i in range(k):  # on views indexed from 0: no negative-index check, so it vectorises
                total[i] += (before[i] + after[i]) * w
        smooth[:, c] = total
    moves = False  # the perimeter is > 0: some point differs from the next
    for i in range(k):
        if contour[(i + 1) % k, 0] != contour[i, 0] or contour[(i + 1) % k, 1] != contour[i, 1]:
            moves = True
            break
    first, best = 0, -1.0
    for i in range(k):
        d = np.hypot(smooth[i, 0] - cx, smooth[i, 1] - cy)
        if d > best:
            first, best = i, d
    second, best = 0, -1.0
    for i in range(k):
        d = np.hypot(smooth[i, 0] - smooth[first, 0], smooth[i, 1] - smooth[first, 1])
        if d > best:
            second, best = i, d
    start, end = min(first, second), max(first, second)
    side_a = smooth[start : end + 1]
    side_b = np.empty((k - end + start + 1, 2))
    for i in range(side_b.shape[0]):  # smooth[end:], then smooth[:start + 1], reversed
        source = end + i
        side_b[side_b.shape[0] - 1 - i] = smooth[source if source < k else source - k]
    if side_a.shape[0] < 3 or side_b.shape[0] < 3 or not moves:
        return False
    a, b = np.empty((n, 2)), np.empty((n, 2))
    _resample_into(side_a, n, a)
    _resample_into(side_b, n, b)
    outline = np.ascontiguousarray(smooth[:: max(1, k // max_outline)])
    m = outline.shape[0]
    centre = (a + b) / 2
    tangent, steps = np.empty((n, 2)), np.empty(n - 1)
    for _ in range(2):  # _recentre's passes
        for i in range(n):
            lo, hi = max(i - 1, 0), min(i + 1, n - 1)
            for c in range(2):
                tangent[i, c] = (centre[hi, c] - centre[lo, c]) / (2.0 if 0 < i < n - 1 else 1.0)
            norm = np.hypot(tangent[i, 0], tangent[i, 1]) + 1e-12
            tangent[i, 0] /= norm
            tangent[i, 1] /= norm
        middle = np.empty((n, 2))
        for i in range(n):
            tx, ty = tangent[i, 0], tangent[i, 1]
            nx, ny = -ty, tx
            on_t, on_n = tx * centre[i, 0] + ty * centre[i, 1], nx * centre[i, 0] + ny * centre[i, 1]
            left = right = 0
            best_left = best_right = np.inf
            across_left = across_right = 0.0
            first_across = outline[0, 0] * nx + outline[0, 1] * ny - on_n
            for j in range(m):
                along = abs(tx * outline[j, 0] + ty * outline[j, 1] - on_t)
                across = nx * outline[j, 0] + ny * outline[j, 1] - on_n
                if across > 0 and along < best_left:
                    left, best_left, across_left = j, along, across
                elif across < 0 and along < best_right:
                    right, best_right, across_right = j, along, across
            if best_left == np.inf:  # no point on that side: np.argmin of all-inf is the first
                across_left = first_across
            if best_right == np.inf:
                across_right = first_across
            middle[i, 0] = (outline[left, 0] + outline[right, 0]) / 2
            middle[i, 1] = (outline[left, 1] + outline[right, 1]) / 2
            half_width[i] = (across_left - across_right) / 2
        centre[1 : n - 1] = middle[1 : n - 1]
        for i in range(n - 1):
            steps[i] = np.hypot(centre[i + 1, 0] - centre[i, 0], centre[i + 1, 1] - centre[i, 1])
        length = _pairwise_sum(steps)
        _place_tip_kernel(centre, outline, length, anchor_index, tip_face, False)
        _place_tip_kernel(centre, outline, length, anchor_index, tip_face, True)
    half_width[0] = half_width[n - 1] = 0.0
    _resample_into(centre, n, points)
    part = n * 2 // 5
    if _pairwise_sum(half_width[:part]) < _pairwise_sum(half_width[n - part :]):  # the head is the wider end
        points[:] = points[::-1].copy()
        half_width[:] = half_width[::-1].copy()
    return True


def orient(line: Midline, previous_head: np.ndarray | None) -> Midline:
    """``line`` turned so its head is the end nearer the previous frame's head (if known)."""
    if previous_head is None:
        return line
    if np.linalg.norm(line.points[-1] - previous_head) < np.linalg.norm(line.points[0] - previous_head):
        return line.reversed()
    return line
