"""The canonical frame: the front-view frame closest to the fish's resting pose, and its crop.

Every measured front-view frame is scored by an explainable rule, a product of four
fractions in [0, 1]:

- ``lateral``: how much of the fish's length lies along the tank at that instant (the
  synchronised top-view midline; 1 = exactly side-on);
- ``straight_front`` and ``straight_top``: end-to-end distance of the front and top
  midlines over their length (1 = straight in both planes);
- ``area``: the silhouette's area over the largest one seen (a fish seen whole and flat).

Frames cut by the image border or without a midline score 0. The frame with the highest
score is the canonical frame; its crop is the padded bounding box of the fish's
background-subtracted silhouette, stored as an RGB image and two masks: the body (the
segmentation's body threshold, as tracking) and the faint silhouette (a low threshold:
the body with its translucent fins, from which the asset's fins are measured).

A :class:`~v2sf_data.behavior.frame_scorers.FrameScorer` may have the last word
(:func:`scored_canonical`): the rule's best ``CanonicalPreset.n_candidates`` frames, at
least ``min_separation_s`` apart, are cropped and the scorer's best becomes the canonical
frame, its score and written reason recorded in ``canonical.json``. The default scorer is
the rule itself (one crop, the rule's best frame); a VLM scorer is opt-in.
"""

from __future__ import annotations

import bisect
import json
import os
from collections.abc import Mapping
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import av
import cv2
import numpy as np

from v2sf_data.behavior.frame_scorers import Candidate, FrameScorer, GeometricScorer, ScorerError
from v2sf_data.behavior.profiles import lateral_fraction, straightness, top_frame_at
from v2sf_data.behavior.segmentation import DEFAULT_SEGMENTATION, Background, SegmentationPreset, find_fish, view_mask
from v2sf_data.behavior.tracking import ViewTrack
from v2sf_data.files import partial_path, write_text_atomic
from v2sf_data.recording import Camera, Tank
from v2sf_data.video import VideoFile, rgb_and_luma, sample_luma

CANONICAL_FILE, CROP_FILE, MASK_FILE = "canonical.json", "canonical.png", "canonical_mask.png"
FAINT_MASK_FILE = "canonical_faint_mask.png"
"""The canonical crop's faint silhouette: body and translucent fins."""
CROP_PADDING = 0.05
"""The crop extends the silhouette's box by this fraction of its longer side on every side."""


@dataclass(frozen=True)
class CanonicalFrame:
    index: int
    """Front-video frame index."""
    t_s: float
    score: float
    lateral: float
    straight_front: float
    straight_top: float
    area: float
    crop_box_px: tuple[int, int, int, int] | None = None
    """(left, top, right, bottom) of the crop in the front image, right and bottom exclusive."""
    scorer: str = "geometric"
    """Who chose the frame among the candidates (``FrameScorer.name``)."""
    scorer_score: float | None = None
    """The chooser's score of this frame, in [0, 1] (the rule's ``score`` for the geometric rule)."""
    reason: str = ""
    """The chooser's written reason."""

    def save(self, path: str | os.PathLike) -> None:
        write_text_atomic(path, json.dumps(asdict(self), indent=2) + "\n")


@dataclass(frozen=True)
class CanonicalPreset:
    n_candidates: int = 4
    """Frames a scorer other than the geometric rule chooses among: the rule's best ones."""
    min_separation_s: float = 1.0
    """Candidates lie at least this far apart in time, so that they show different poses."""
    kept_frames: int = 8
    """Decoded front-view frames kept while tracking (:class:`CandidateKeeper`; about 7.5 MB each at
    2736 x 1824): a chosen frame among them is not decoded again."""


DEFAULT_CANONICAL = CanonicalPreset()


@dataclass(frozen=True)
class FaintPreset:
    """The faint silhouette: the body with its translucent fins (``canonical_faint_mask.png``)."""

    fraction: float = 0.08
    """Pixels darker than the background by this fraction of the body's contrast (P90) are faint parts
    (the body's own threshold is 0.45; the synthetic fins, drawn at opacity 0.25, reach about a
    quarter of it)."""
    fin_level: float = 0.5
    """The fins' edge: this fraction of the fins' own contrast (half way down a blurred edge)."""
    clearance_px: float = 2.0
    """The fins' contrast is measured this far from the body at least (its blurred rim is not a fin)."""
    smoothing_px: float = 1.0
    """Gaussian smoothing of the difference image before the thresholds (pixels; sensor noise)."""


def frame_scores(top: ViewTrack, front: ViewTrack, sync_offset_s: float) -> dict[str, np.ndarray]:
    """The rule's components and their product, one value per front-view frame."""
    area = np.where(front.measured, np.nan_to_num(front.area_px), 0.0)
    components = {
        "lateral": lateral_fraction(top, front, sync_offset_s),
        "straight_front": straightness(front),
        "straight_top": straightness(top)[top_frame_at(top, front, sync_offset_s)],
        "area": area / area.max() if area.max() > 0 else area,
    }
    components["score"] = np.prod(np.stack(list(components.values())), axis=0)
    return components


def choose_canonical(top: ViewTrack, front: ViewTrack, sync_offset_s: float) -> CanonicalFrame | None:
    """The best-scoring front-view frame (None when no frame scores above 0)."""
    scores = frame_scores(top, front, sync_offset_s)
    best = int(np.argmax(scores["score"]))
    if scores["score"][best] <= 0:
        return None
    return CanonicalFrame(best, float(front.t_s[best]), **{name: float(values[best]) for name, values in scores.items()})


def candidate_frames(top: ViewTrack, front: ViewTrack, sync_offset_s: float,
                     preset: CanonicalPreset = DEFAULT_CANONICAL) -> list[CanonicalFrame]:
    """The rule's best frames, best first: at most ``preset.n_candidates``, each at least
    ``preset.min_separation_s`` from every better one, all scoring above 0."""
    if preset.n_candidates < 1:
        raise ValueError(f"n_candidates must be at least 1, got {preset.n_candidates}")
    scores = frame_scores(top, front, sync_offset_s)
    chosen: list[int] = []
    for index in np.argsort(-scores["score"], kind="stable"):
        if scores["score"][index] <= 0 or len(chosen) == preset.n_candidates:
            break
        if all(abs(front.t_s[index] - front.t_s[other]) >= preset.min_separation_s for other in chosen):
            chosen.append(int(index))
    return [CanonicalFrame(index, float(front.t_s[index]), **{name: float(values[index]) for name, values in scores.items()})
            for index in chosen]


class CandidateKeeper:
    """Keeps, while the front view is tracked, the decoded frames most likely to be chosen, so the
    canonical crop needs no second decode of the video (a single-keyframe video would be decoded
    again up to the chosen frame: half of it on average).

    Pass :meth:`offer` as ``track_fish(..., on_measured=...)`` of the front view, after the top
    view is tracked. A frame's rule score is known up to two things only the finished track
    gives: the largest area (a common factor) and whether the frame is a fragment (score 0), so
    the ``n_keep`` frames of highest ``lateral x straight_front x straight_top x area_px`` hold
    the rule's best ones. :func:`crop_frames` decodes only a chosen frame that is not kept.
    Memory: ``n_keep`` decoded frames (about 7.5 MB each at 2736 x 1824).
    """

    def __init__(self, top: ViewTrack, sync_offset_s: float, n_keep: int) -> None:
        self._top_t_s, self._sync_offset_s, self.n_keep = top.t_s, sync_offset_s, n_keep
        self._top_factor = lateral_fraction(top, top, 0.0) * straightness(top)  # the top track against itself
        """(top frames,) the top view's two factors of the rule at each top frame."""
        self._kept: list[tuple[float, int, av.VideoFrame]] = []
        """Ascending by score."""

    def offer(self, index: int, t_s: float, midline_px: np.ndarray, area_px: float, decoded: av.VideoFrame) -> None:
        """One measured front-view frame: kept if among the ``n_keep`` best so far."""
        top = min(int(np.searchsorted(self._top_t_s, t_s - self._sync_offset_s)), len(self._top_t_s) - 1)
        length = float(np.linalg.norm(np.diff(midline_px, axis=0), axis=1).sum())
        chord = float(np.linalg.norm(midline_px[-1] - midline_px[0])) / length if length > 0 else 0.0
        score = float(self._top_factor[top]) * chord * float(area_px)
        if len(self._kept) == self.n_keep and score <= self._kept[0][0]:
            return
        bisect.insort(self._kept, (score, index, decoded), key=lambda kept: kept[:2])
        del self._kept[: len(self._kept) - self.n_keep]

    @property
    def frames(self) -> dict[int, av.VideoFrame]:
        """The kept decoded frames by front-view frame index."""
        return {index: decoded for _, index, decoded in self._kept}


Crop = tuple[CanonicalFrame, np.ndarray, np.ndarray, np.ndarray]
"""A frame with its crop box, the crop ``(h, w, 3) uint8`` RGB, the body mask and the faint mask ``(h, w) bool``."""


def crop_canonical(video: str | os.PathLike, camera: Camera, tank: Tank, canonical: CanonicalFrame,
                   preset: SegmentationPreset = DEFAULT_SEGMENTATION) -> Crop:
    """The canonical frame's crop ``(h, w, 3) uint8``, its body mask ``(h, w) bool`` (background
    subtraction against the median background, the segmentation's body threshold) and faint mask
    (body and translucent fins, :func:`faint_silhouette`), and the frame with its crop box: the
    padded box of the faint mask, so the fins are inside."""
    return crop_frames(video, camera, tank, [canonical], preset)[0]


def crop_frames(video: str | os.PathLike, camera: Camera, tank: Tank, chosen: list[CanonicalFrame],
                preset: SegmentationPreset = DEFAULT_SEGMENTATION, faint: FaintPreset | None = None,
                background: Background | None = None, kept: Mapping[int, av.VideoFrame] | None = None) -> list[Crop]:
    """:func:`crop_canonical` of each frame of ``chosen``, against one median background (luma, as
    tracking; ``background``, e.g. the tracker's own, saves sampling the video again). Frames in
    ``kept`` (decoded frames by index, :class:`CandidateKeeper`) are not decoded again."""
    if background is None:
        background = Background.from_frames(sample_luma(video, preset.background_samples), view_mask(camera, tank), preset)
    kept = kept or {}
    decoded = {c.index: rgb_and_luma(kept[c.index]) for c in chosen if c.index in kept}
    missing = sorted({c.index for c in chosen} - set(decoded))
    if missing:
        with VideoFile(video) as reader:  # in file order: one forward decode, however sparse the keyframes
            decoded |= {index: reader.colour_and_luma(index) for index in missing}
    images = [decoded[canonical.index] for canonical in chosen]
    return [_crop(pair, background, canonical, video, preset, faint or FaintPreset()) for pair, canonical in zip(images, chosen)]


def _crop(images: tuple[np.ndarray, np.ndarray], background: Background, canonical: CanonicalFrame,
          video: str | os.PathLike, preset: SegmentationPreset, faint: FaintPreset
          ) -> Crop:
    """One frame's crop: the body found again on its luma (as tracking segments it), the faint
    silhouette around it, the box padded around the latter."""
    rgb, luma = images
    blob = find_fish(luma, background, preset=preset)
    if blob is None:
        raise ValueError(f"{video}: no fish found again in the canonical frame {canonical.index}")
    mask = np.zeros(luma.shape, np.uint8)
    cv2.fillPoly(mask, [np.round(blob.contour).astype(np.int32)], 1)
    full = faint_silhouette(luma, background, mask.astype(bool), faint)
    rows, cols = np.flatnonzero(full.any(axis=1)), np.flatnonzero(full.any(axis=0))
    left, top, right, bottom = cols[0], rows[0], cols[-1], rows[-1]
    pad = int(np.ceil(CROP_PADDING * max(right - left, bottom - top)))
    box = (max(left - pad, 0), max(top - pad, 0), min(right + 1 + pad, luma.shape[1]), min(bottom + 1 + pad, luma.shape[0]))
    x0, y0, x1, y1 = box
    return (CanonicalFrame(**{**asdict(canonical), "crop_box_px": tuple(int(v) for v in box)}), rgb[y0:y1, x0:x1].copy(),
            mask[y0:y1, x0:x1].astype(bool), full[y0:y1, x0:x1].copy())


def faint_silhouette(luma: np.ndarray, background: Background, body: np.ndarray,
                     preset: FaintPreset | None = None) -> np.ndarray:
    """(H, W) bool: the fish with its translucent fins. The fins' own contrast is measured (P90 of the
    lightly smoothed difference from the background over the faint pixels, above ``preset.fraction``
    of the body's contrast, at least ``clearance_px`` from the ``body`` mask ``(H, W) bool``), and
    the fins' edge is where the difference falls to ``preset.fin_level`` of it: the same rule as the
    body's own edge, so a blurred fin is neither grown nor shrunk. The region holding the body."""
    preset = preset or FaintPreset()
    difference = cv2.GaussianBlur(cv2.subtract(background.image, luma).astype(np.float32), (0, 0), preset.smoothing_px)
    body = np.asarray(body, bool)
    contrast = float(np.percentile(difference[body], 90)) if body.any() else 0.0
    clear = cv2.distanceTransform((~body).astype(np.uint8), cv2.DIST_L2, 5) >= preset.clearance_px
    faint = clear & (difference > max(background.threshold, preset.fraction * contrast))
    if not faint.any():
        return body.copy()
    fin_contrast = float(np.percentile(difference[faint], 90))
    candidates = (difference > max(background.threshold, preset.fin_level * fin_contrast)) | body
    _, labels = cv2.connectedComponents(candidates.astype(np.uint8), connectivity=8)
    keep = np.unique(labels[body])
    return np.isin(labels, keep[keep > 0])


def scored_canonical(video: str | os.PathLike, camera: Camera, tank: Tank, top: ViewTrack, front: ViewTrack,
                     sync_offset_s: float, scorer: FrameScorer | None = None, preset: CanonicalPreset = DEFAULT_CANONICAL,
                     segmentation: SegmentationPreset = DEFAULT_SEGMENTATION,
                     kept: Mapping[int, av.VideoFrame] | None = None) -> Crop | None:
    """The canonical frame, its crop and mask, chosen by ``scorer`` (default: the geometric rule) among
    the rule's candidates (:func:`candidate_frames`); None when no frame scores above 0. Ties go to
    the candidate the rule ranks higher. ``kept``: decoded frames by index (:class:`CandidateKeeper`)."""
    scorer = scorer or GeometricScorer()
    frames = candidate_frames(top, front, sync_offset_s, preset)
    if isinstance(scorer, GeometricScorer):
        frames = frames[:1]  # the rule's best frame: no other crop needed
    if not frames:
        return None
    crops = crop_frames(video, camera, tank, frames, segmentation, background=front.background, kept=kept)
    scores = scorer.score([Candidate(frame, crop, mask) for frame, crop, mask, _ in crops])
    if len(scores) != len(crops):
        raise ScorerError(f"scorer {scorer.name!r} gave {len(scores)} scores for {len(crops)} candidates")
    best = max(range(len(crops)), key=lambda k: (scores[k].score, -k))
    frame, crop, mask, faint = crops[best]
    return replace(frame, scorer=scorer.name, scorer_score=scores[best].score, reason=scores[best].reason), crop, mask, faint


def save_canonical(out_dir: str | os.PathLike, canonical: CanonicalFrame, crop: np.ndarray, mask: np.ndarray,
                   faint: np.ndarray) -> None:
    """Write ``canonical.png``, ``canonical_mask.png``, ``canonical_faint_mask.png`` and, last,
    ``canonical.json`` into ``out_dir``."""
    out_dir = Path(out_dir)
    for name, image in ((CROP_FILE, cv2.cvtColor(crop, cv2.COLOR_RGB2BGR)), (MASK_FILE, mask.astype(np.uint8) * 255),
                        (FAINT_MASK_FILE, faint.astype(np.uint8) * 255)):
        partial = partial_path(out_dir / name)
        ok, encoded = cv2.imencode(".png", image)
        if not ok:
            raise ValueError(f"could not encode {name}")
        partial.write_bytes(encoded.tobytes())
        os.replace(partial, out_dir / name)
    canonical.save(out_dir / CANONICAL_FILE)
