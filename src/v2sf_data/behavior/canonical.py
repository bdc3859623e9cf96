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
background-subtracted silhouette, stored as an RGB image and a mask.
"""

from __future__ import annotations

import json
import os
from dataclasses import asdict, dataclass
from pathlib import Path

import cv2
import numpy as np

from v2sf_data.behavior.profiles import lateral_fraction, straightness, top_frame_at
from v2sf_data.behavior.segmentation import DEFAULT_SEGMENTATION, Background, SegmentationPreset, find_fish, view_mask
from v2sf_data.behavior.tracking import ViewTrack
from v2sf_data.files import partial_path, write_text_atomic
from v2sf_data.recording import Camera, Tank
from v2sf_data.video import VideoFile, sample_luma

CANONICAL_FILE, CROP_FILE, MASK_FILE = "canonical.json", "canonical.png", "canonical_mask.png"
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

    def save(self, path: str | os.PathLike) -> None:
        write_text_atomic(path, json.dumps(asdict(self), indent=2) + "\n")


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


def crop_canonical(video: str | os.PathLike, camera: Camera, tank: Tank, canonical: CanonicalFrame,
                   preset: SegmentationPreset = DEFAULT_SEGMENTATION) -> tuple[CanonicalFrame, np.ndarray, np.ndarray]:
    """The canonical frame's crop ``(h, w, 3) uint8`` and silhouette mask ``(h, w) bool`` (background
    subtraction against the median background), and the frame with its crop box."""
    background = Background.from_frames(sample_luma(video, preset.background_samples), view_mask(camera, tank), preset)
    with VideoFile(video) as frames:
        rgb = frames.frame(canonical.index)
    grey = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
    blob = find_fish(grey, background, preset=preset)
    if blob is None:
        raise ValueError(f"{video}: no fish found again in the canonical frame {canonical.index}")
    left, top, right, bottom = blob.bbox
    pad = int(np.ceil(CROP_PADDING * max(right - left, bottom - top)))
    box = (max(left - pad, 0), max(top - pad, 0), min(right + 1 + pad, grey.shape[1]), min(bottom + 1 + pad, grey.shape[0]))
    mask = np.zeros(grey.shape, np.uint8)
    cv2.fillPoly(mask, [np.round(blob.contour).astype(np.int32)], 1)
    x0, y0, x1, y1 = box
    return (CanonicalFrame(**{**asdict(canonical), "crop_box_px": box}), rgb[y0:y1, x0:x1].copy(),
            mask[y0:y1, x0:x1].astype(bool))


def save_canonical(out_dir: str | os.PathLike, canonical: CanonicalFrame, crop: np.ndarray, mask: np.ndarray) -> None:
    """Write ``canonical.png``, ``canonical_mask.png`` and, last, ``canonical.json`` into ``out_dir``."""
    out_dir = Path(out_dir)
    for name, image in ((CROP_FILE, cv2.cvtColor(crop, cv2.COLOR_RGB2BGR)), (MASK_FILE, mask.astype(np.uint8) * 255)):
        partial = partial_path(out_dir / name)
        ok, encoded = cv2.imencode(".png", image)
        if not ok:
            raise ValueError(f"could not encode {name}")
        partial.write_bytes(encoded.tobytes())
        os.replace(partial, out_dir / name)
    canonical.save(out_dir / CANONICAL_FILE)
