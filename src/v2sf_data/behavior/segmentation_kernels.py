"""The segmentation of one search window as one compiled pass (numba).

:func:`v2sf_data.behavior.segmentation.find_fish` finds the fish coarse to fine: candidate regions on
every ``step``-th pixel of a window (background minus frame above the noise threshold, 8-connected
regions), the choice of one, its contrast (P90), then that region's box at full resolution (the
body threshold, the outer contours, the largest one, its moments and bounding box). Through OpenCV
and NumPy that is a dozen calls a frame, each allocating its result and reading the last one's
from memory; here it is one call that reads the frame's window once (strided) and its body box
once, and keeps everything else in small buffers.

Every step gives what the OpenCV/NumPy path (``compiled=False`` of ``find_fish``, the reference)
gives, bit for bit (``tests/v2sf_data/behavior/test_segmentation_kernels.py``):

- the regions are OpenCV's 8-connected components, in OpenCV's label order (by the first 2 x 2
  block, in raster order, holding a pixel of the region: its block-based labelling), found here as
  runs of candidate pixels per row joined by union-find;
- the outer contours are OpenCV's border following (Suzuki and Abe's, OpenCV's marks and its
  order of directions; ``RETR_EXTERNAL``, every point kept), so the points, their order and the
  start point are the same; the largest by area wins, the last found among equals (OpenCV lists
  the outer contours last found first, and ``max`` keeps the first);
- the contour's area and moments are OpenCV's integer-point formulas, summed in its order.

Also here: :func:`histogram_median`, ``np.median`` of values given by their histogram (the
background's noise).
"""

from __future__ import annotations

import numba
import numpy as np

# border following: the 8 directions (0 = +u, counter-clockwise in the image: 2 = -v), twice over
_DU = np.array([1, 1, 0, -1, -1, -1, 0, 1] * 2, np.int64)
_DV = np.array([0, -1, -1, -1, 0, 1, 1, 1] * 2, np.int64)
_MARK_RIGHT = -126
"""OpenCV's mark of a border pixel whose right neighbour is outside (``2 | -128`` as a signed byte)."""
_MARK_BORDER = 2
_BYTES = np.uint64(0x0101010101010101)
"""A byte's value times this: the word of eight such bytes."""


@numba.njit(cache=True, nogil=True)
def _find(parent, i):  # pragma: no cover - compiled
    while parent[i] != i:
        parent[i] = parent[parent[i]]
        i = parent[i]
    return i


@numba.njit(cache=True, nogil=True)
def _limit(threshold):  # pragma: no cover - compiled
    """The int16 ``limit`` such that ``b - f > limit`` (unsaturated, in [-255, 255]) is OpenCV's
    ``threshold(subtract(b, f), threshold)`` (saturated at 0; an 8-bit threshold is floored): below 0
    every pixel passes, even one brighter than the background."""
    if threshold < 0:
        return np.int16(-256)
    return np.int16(min(np.floor(threshold), 255.0))


@numba.njit(cache=True, nogil=True)
def coarse_regions(frame, image, v0, u0, rows, columns, step, threshold):  # pragma: no cover - compiled
    """The candidate search on ``rows x columns`` samples: ``frame[v0 + r step, u0 + c step]`` against
    the background ``image`` there (read in place: a strided copy of it per background and window
    phase cost more than reading it).

    Returns ``coarse (rows, columns) uint8`` (background minus frame, saturated at 0), and the
    8-connected regions of ``coarse > threshold`` in OpenCV's label order: ``runs (n, 4) int64``
    (row, first column, last column, region) and ``stats (m, 7) int64`` per region (area, left,
    top, right, bottom, sum of columns, sum of rows)."""
    coarse = np.empty((rows, columns), np.uint8)
    hits = np.zeros(rows, np.int64)
    limit = _limit(threshold)
    for r in range(rows):  # the samples (each a cache line away from the last: this pass is memory-bound)
        source = frame[v0 + r * step]
        sampled = image[v0 + r * step]
        line = coarse[r]
        count = 0
        for c in range(columns):
            d = max(np.int16(sampled[u0 + c * step]) - np.int16(source[u0 + c * step]), np.int16(0))
            line[c] = d
            count += d > limit
        hits[r] = count
    capacity = hits.sum()  # a run holds a candidate at least (a bound of the whole window's size costs page faults)
    run_row, run_first = np.empty(capacity, np.int64), np.empty(capacity, np.int64)
    run_last, parent = np.empty(capacity, np.int64), np.empty(capacity, np.int64)
    n_runs = 0
    previous_start = previous_end = 0  # the runs of the row before: [previous_start, previous_end)
    for r in range(rows):
        row_start = n_runs
        if hits[r]:
            line = coarse[r]
            inside = False
            for c in range(columns):
                hit = np.int16(line[c]) > limit
                if hit and not inside:
                    run_row[n_runs], run_first[n_runs], parent[n_runs] = r, c, n_runs
                    n_runs += 1
                elif inside and not hit:
                    run_last[n_runs - 1] = c - 1
                inside = hit
            if inside:
                run_last[n_runs - 1] = columns - 1
            j = previous_start  # join each run to the runs above it that touch it (8-connected)
            for i in range(row_start, n_runs):
                while j < previous_end and run_last[j] < run_first[i] - 1:
                    j += 1
                k = j
                while k < previous_end and run_first[k] <= run_last[i] + 1:
                    a, b = _find(parent, i), _find(parent, k)
                    if a != b:
                        parent[max(a, b)] = min(a, b)
                    k += 1
        previous_start, previous_end = row_start, n_runs
    # regions, then OpenCV's order of them (the first 2 x 2 block holding one of their pixels)
    region_of_root = np.full(max(n_runs, 1), -1, np.int64)
    n_regions = 0
    for i in range(n_runs):
        root = _find(parent, i)
        if region_of_root[root] < 0:
            region_of_root[root] = n_regions
            n_regions += 1
    blocks_across = (columns + 1) // 2
    key = np.full(n_regions, np.iinfo(np.int64).max, np.int64)
    stats = np.zeros((n_regions, 7), np.int64)
    stats[:, 1] = stats[:, 2] = np.iinfo(np.int64).max
    stats[:, 3] = stats[:, 4] = -1
    runs = np.empty((n_runs, 4), np.int64)
    for i in range(n_runs):
        region = region_of_root[_find(parent, i)]
        r, first, last = run_row[i], run_first[i], run_last[i]
        key[region] = min(key[region], (r // 2) * blocks_across + first // 2)
        length = last - first + 1
        stats[region, 0] += length
        stats[region, 1] = min(stats[region, 1], first)
        stats[region, 2] = min(stats[region, 2], r)
        stats[region, 3] = max(stats[region, 3], last)
        stats[region, 4] = max(stats[region, 4], r)
        stats[region, 5] += (first + last) * length // 2
        stats[region, 6] += r * length
        runs[i, 0], runs[i, 1], runs[i, 2], runs[i, 3] = r, first, last, region
    order = np.argsort(key)
    rank = np.empty(n_regions, np.int64)
    for position in range(n_regions):
        rank[order[position]] = position
    for i in range(n_runs):
        runs[i, 3] = rank[runs[i, 3]]
    return coarse, runs, stats[order]


@numba.njit(cache=True, nogil=True)
def choose_region(stats, step, u0, v0, tracked, pu, pv, gate_px, min_area_px):  # pragma: no cover - compiled
    """:func:`v2sf_data.behavior.segmentation._choose` on :func:`coarse_regions`' ``stats``: the index of
    the largest region of at least ``min_area_px`` full-resolution pixels (the first among equals) or,
    ``tracked``, the largest of those within ``gate_px`` of ``(pu, pv)`` if one is; -1 if none."""
    best = near = -1
    best_area = near_area = -1
    for label in range(stats.shape[0]):
        size = stats[label, 0]
        if size * step * step < min_area_px:
            continue
        if size > best_area:
            best, best_area = label, size
        if tracked and size > near_area:
            du = stats[label, 5] / size * step + u0 - pu  # OpenCV's centroid: the sum over the area
            dv = stats[label, 6] / size * step + v0 - pv
            if np.sqrt(du * du + dv * dv) <= gate_px:
                near, near_area = label, size
    if best < 0:
        return -1
    return near if near >= 0 else best


@numba.njit(cache=True, nogil=True)
def region_p90(coarse, runs, region):  # pragma: no cover - compiled
    """The ``int(0.9 (n - 1))``-th smallest of the region's ``n`` coarse values (``np.partition``'s)."""
    counts = np.zeros(256, np.int64)
    n = 0
    for i in range(runs.shape[0]):
        if runs[i, 3] == region:
            line = coarse[runs[i, 0]]
            for c in range(runs[i, 1], runs[i, 2] + 1):
                counts[line[c]] += 1
            n += runs[i, 2] - runs[i, 1] + 1
    wanted, seen = int(0.9 * (n - 1)), 0
    for value in range(256):
        seen += counts[value]
        if seen > wanted:
            return value
    return 255


@numba.njit(cache=True, nogil=True)
def body_mask(frame, image, x0, y0, x1, y1, threshold):  # pragma: no cover - compiled
    """``image - frame > threshold`` (saturated at 0) over the box ``[x0, x1) x [y0, y1)`` as int8 0/1,
    with a zero border of at least one pixel (``(h + 2, w + 2)`` and more columns to a multiple of 8),
    and each row's first and last set column in those padded coordinates (first > last: none)."""
    h, w = y1 - y0, x1 - x0
    stride = (w + 2 + 7) // 8 * 8  # rows of whole 8-byte words (the contour scan skips a word at a time)
    mask = np.empty((h + 2, stride), np.int8)
    mask[0], mask[h + 1] = 0, 0
    first, last = np.full(h + 2, stride, np.int64), np.full(h + 2, -1, np.int64)
    limit = _limit(threshold)
    for r in range(h):
        background, source, out = image[y0 + r, x0:x1], frame[y0 + r, x0:x1], mask[r + 1, 1 : w + 1]
        low, high = np.int32(w), np.int32(-1)
        for c in range(np.int32(w)):
            set_ = np.int16(background[c]) - np.int16(source[c]) > limit  # unsaturated: see _limit
            out[c] = set_
            low = min(low, c if set_ else np.int32(w))
            high = max(high, c if set_ else np.int32(-1))
        mask[r + 1, 0] = 0
        mask[r + 1, w + 1 :] = 0
        if high >= 0:
            first[r + 1], last[r + 1] = low + 1, high + 1
    return mask, first, last


@numba.njit(cache=True, nogil=True)
def _follow(flat, width, start, x, y, points):  # pragma: no cover - compiled
    """OpenCV's ``icvFetchContour`` of the outer border starting at ``flat[start]`` (padded box of row
    length ``width``; the point ``(x, y)``), marking the pixels as it does; the first ``len(points)``
    points (box coordinates) go into ``points``. Returns the number of points and twice the signed area."""
    deltas = np.empty(16, np.int64)
    for s in range(16):
        deltas[s] = _DU[s] + _DV[s] * width
    s = s_end = 4
    while True:  # the first neighbour, clockwise from the upper left
        s = (s - 1) & 7
        i1 = start + deltas[s]
        if flat[i1] != 0 or s == s_end:
            break
    if s == s_end:  # a single pixel
        flat[start] = _MARK_RIGHT
        if points.shape[0]:
            points[0, 0], points[0, 1] = x, y
        return 1, 0
    n, twice_area = 0, 0
    i3, i4 = start, start
    first_x, first_y = x, y
    while True:
        s_end = s
        while s < 15:
            s += 1
            i4 = i3 + deltas[s]
            if flat[i4] != 0:
                break
        s &= 7
        if s != 0 and s <= s_end:  # "(unsigned)(s - 1) < (unsigned)s_end": the right neighbour was looked at
            flat[i3] = _MARK_RIGHT
        elif flat[i3] == 1:
            flat[i3] = _MARK_BORDER
        if n < points.shape[0]:
            points[n, 0], points[n, 1] = x, y
        n += 1
        nx, ny = x + _DU[s], y + _DV[s]
        if i4 == start and i3 == i1:
            twice_area += x * first_y - first_x * y  # closing edge: from this (the last) point to the first
            break
        twice_area += x * ny - nx * y
        x, y = nx, ny
        i3 = i4
        s = (s + 4) & 7
    return n, twice_area


@numba.njit(cache=True, nogil=True)
def largest_outer_contour(mask, first, last):  # pragma: no cover - compiled
    """The outer contour of largest area (the last found among equals) of a :func:`body_mask`, as
    ``cv2.findContours(..., RETR_EXTERNAL, CHAIN_APPROX_NONE)`` and ``max(..., key=cv2.contourArea)``
    choose it: ``(k, 2) int64`` points ``(u, v)`` in box coordinates (k = 0: no contour). Marks ``mask``."""
    height, width = mask.shape
    flat = mask.reshape(height * width)
    words = flat.view(np.uint64)  # rows are whole words (body_mask)
    best_area, best_start, best_x, best_y, best_n = -1, -1, 0, 0, 0
    capacity = 4 * (height + width)  # the points of a contour up to this long are kept as it is followed
    current, best = np.empty((capacity, 2), np.int64), np.empty((capacity, 2), np.int64)
    for y in range(1, height - 1):
        if first[y] > last[y]:
            continue
        row = y * width
        previous, border_x = 0, 0  # OpenCV's prev and lnbd.x (this row's last border pixel met)
        x = first[y]
        end = last[y]
        while x <= end:
            if (x & 7) == 0:  # whole words of pixels alike: nothing happens there
                word, alike = (row + x) >> 3, np.uint64(np.uint8(previous)) * _BYTES
                while x <= end and words[word] == alike:
                    x += 8
                    word += 1
                if x > end:
                    break
            p = flat[row + x]
            if p == previous:
                x += 1
                continue
            if not (previous == 0 and p == 1):  # not an outer border's start
                if p == 0 and previous >= 1:  # a hole's: skipped (outer contours only)
                    if previous & -2:
                        border_x = x - 1
                previous = p
                if previous & -2:
                    border_x = x
                x += 1
                continue
            if flat[row + border_x] > 0:  # inside a contour met on this row: not an outer one
                previous = p
                x += 1
                continue
            border_x = x
            n, twice_area = _follow(flat, width, row + x, x - 1, y - 1, current)
            area = abs(twice_area)
            if area >= best_area:
                best_area, best_start, best_x, best_y, best_n = area, row + x, x - 1, y - 1, n
                if n <= capacity:
                    best[:n] = current[:n]
            previous = flat[row + x]
            x += 1
    if best_n <= capacity:
        return best[:best_n].copy()
    points = np.empty((best_n, 2), np.int64)
    _follow(flat, width, best_start, best_x, best_y, points)  # a longer one again, storing (it reads no marks)
    return points


@numba.njit(cache=True, nogil=True)
def contour_moments(points):  # pragma: no cover - compiled
    """``(m00, m10, m01)`` of a closed polygon of integer points ``(k, 2)``: OpenCV's ``contourMoments``,
    summed in its order (the first point's edge from the last)."""
    a00 = a10 = a01 = 0.0
    k = points.shape[0]
    if k == 0:
        return 0.0, 0.0, 0.0
    xp, yp = float(points[k - 1, 0]), float(points[k - 1, 1])
    for i in range(k):
        xi, yi = float(points[i, 0]), float(points[i, 1])
        dxy = xp * yi - xi * yp
        a00 += dxy
        a10 += dxy * (xp + xi)
        a01 += dxy * (yp + yi)
        xp, yp = xi, yi
    if not abs(a00) > np.finfo(np.float32).eps:
        return 0.0, 0.0, 0.0
    half, sixth = (0.5, 1.0 / 6.0) if a00 > 0 else (-0.5, -1.0 / 6.0)
    return a00 * half, a10 * sixth, a01 * sixth


@numba.njit(cache=True, nogil=True)
def segment_window(frame, image, u0, v0, u1, v1, step, threshold, tracked, pu, pv, gate_px,
                   min_area_px, body_fraction):  # pragma: no cover - compiled
    """:func:`v2sf_data.behavior.segmentation._find_in` on the window ``[u0, u1) x [v0, v1)`` of a grey
    ``frame (H, W) uint8`` against the background ``image (H, W) uint8``. Returns ``(contour (k, 2)
    float64 (u, v) px, u_centroid, v_centroid (px), area (px^2), u_min, v_min, u_max, v_max)``; k = 0:
    no fish."""
    rows, columns = -(-(v1 - v0) // step), -(-(u1 - u0) // step)
    nothing = (np.empty((0, 2)), 0.0, 0.0, 0.0, 0, 0, 0, 0)
    if rows <= 0 or columns <= 0:
        return nothing
    coarse, runs, stats = coarse_regions(frame, image, v0, u0, rows, columns, step, threshold)
    chosen = choose_region(stats, step, u0, v0, tracked, pu, pv, gate_px, min_area_px)
    if chosen < 0:
        return nothing
    contrast = region_p90(coarse, runs, chosen)
    pad = step + 2
    height, width = frame.shape
    x0, y0 = max(u0 + stats[chosen, 1] * step - pad, 0), max(v0 + stats[chosen, 2] * step - pad, 0)
    x1 = min(u0 + (stats[chosen, 3] + 1) * step + pad, width)
    y1 = min(v0 + (stats[chosen, 4] + 1) * step + pad, height)
    mask, first, last = body_mask(frame, image, x0, y0, x1, y1, max(threshold, body_fraction * contrast))
    points = largest_outer_contour(mask, first, last)
    m00, m10, m01 = contour_moments(points)
    if points.shape[0] == 0 or m00 <= 0:
        return nothing
    contour = np.empty((points.shape[0], 2))
    u_min, v_min, u_max, v_max = points[0, 0], points[0, 1], points[0, 0], points[0, 1]
    for i in range(points.shape[0]):
        u_min, u_max = min(u_min, points[i, 0]), max(u_max, points[i, 0])
        v_min, v_max = min(v_min, points[i, 1]), max(v_max, points[i, 1])
        contour[i, 0], contour[i, 1] = float(points[i, 0]) + x0, float(points[i, 1]) + y0
    return contour, m10 / m00 + x0, m01 / m00 + y0, m00, u_min + x0, v_min + y0, u_max + x0, v_max + y0


@numba.njit(cache=True, nogil=True)
def histogram_median(counts):  # pragma: no cover - compiled
    """``np.median`` of the values whose ``counts`` are given (the mean of the two middle ones for an even
    count; NaN for none)."""
    n = counts.sum()
    if n == 0:
        return np.nan
    low_rank, high_rank = (n - 1) // 2, n // 2
    low = high = -1
    seen = 0
    for value in range(counts.shape[0]):
        seen += counts[value]
        if low < 0 and seen > low_rank:
            low = value
        if seen > high_rank:
            high = value
            break
    return (low + high) / 2

