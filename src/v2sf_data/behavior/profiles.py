"""The fish's body shape from its two views: half-width along the body (top view) and
half-height along the body (front view), in body lengths.

Both come from the tracked silhouettes (:class:`v2sf_data.behavior.tracking.ViewTrack`):
at each midline point the half cross-section of the silhouette, resampled to
``N_PROFILE_STATIONS`` stations by the midline's own arc length and divided by its length,
so the profile is scale-free. The top view gives the half-width; the front view, where
the midline is the body's lateral centreline, the half-height. A profile is the median
over the nearly straight measured frames (end-to-end distance over length >= ``min_chord``);
for the front view only frames where the fish is seen side-on (the synchronised
top-view midline lies along the tank) count, since an oblique fish looks short and thick.

The silhouette's outline (OpenCV's contour) runs through the centres of its boundary
pixels, so a cross-section measured between two outline points is one pixel short of the
silhouette it bounds, and the midline from tip to tip one pixel short of the fish: every
half cross-section and each end get ``ProfilePreset.edge_px`` (half a pixel) back. On a
blurred bar of known half-width (2-16 px, blur sigma 0.7 px, thresholded at 45% of its
contrast as segmentation does) the outline's half-width is 0.5 px short at every size;
a wider blur lets the 45% threshold move the edge out by about 0.13 sigma (0.3 px short
at sigma 1.4 px), which is left uncorrected. Half a pixel is nothing on a 20 px
half-width and 15% of a 3 px one: it is what the small fish of a 1/3-scale video lose.

>>> stations = np.linspace(0, 1, 5)
>>> BodyProfiles(stations, np.full(5, 0.1), np.full(5, 0.2), 0.1).volume_m3 > 0
True
"""

from __future__ import annotations

import os
from dataclasses import dataclass, fields

import numpy as np

from v2sf_data.behavior.tracking import ViewTrack
from v2sf_data.files import load_npz, save_npz_atomic
from v2sf_data.planar import arc_length

PROFILES_FILE = "profiles.npz"
"""Where extraction keeps a fish's profiles, beside ``behavior.parquet``."""

N_PROFILE_STATIONS = 101
"""Stations of a profile along the body, snout (0) to caudal-fin base (1)."""


@dataclass(frozen=True)
class ProfilePreset:
    min_chord: float = 0.9
    """A frame counts only when its midline is this straight (end-to-end distance / length)."""
    min_lateral: float = 0.9
    """Front view: only frames whose top-view midline lies this much along the tank (side-on within
    about 25 degrees, as for the body length)."""
    min_frames: int = 15
    """Fewer qualifying frames than this and the profile is not measured."""
    edge_px: float = 0.5
    """Pixels between the outline (through the boundary pixels' centres) and the silhouette's edge,
    added to every half cross-section and to each end of the midline."""


DEFAULT_PROFILES = ProfilePreset()


@dataclass(frozen=True)
class BodyProfiles:
    """Half-extents of the body (BL) at ``stations``, and the body length that scales them."""

    stations: np.ndarray
    """(n,) fractions of the body length, 0 = snout."""
    half_width_bl: np.ndarray
    """(n,) half the body's width seen from above (BL)."""
    half_height_bl: np.ndarray
    """(n,) half the body's height seen from the side (BL)."""
    body_length_m: float

    def save(self, path: str | os.PathLike) -> None:
        save_npz_atomic(path, {field.name: getattr(self, field.name) for field in fields(self)})

    @classmethod
    def load(cls, path: str | os.PathLike) -> BodyProfiles:
        values = load_npz(path, [field.name for field in fields(cls)], "body profiles")
        return cls(**{**values, "body_length_m": float(values["body_length_m"])})

    @property
    def volume_m3(self) -> float:
        """Volume of the body with elliptical cross-sections of these half-axes (m^3)."""
        area = np.pi * self.half_width_bl * self.half_height_bl
        return float(np.trapezoid(area, self.stations) * self.body_length_m**3)


def half_extent_profile(track: ViewTrack, frames: np.ndarray, stations: np.ndarray, edge_px: float = 0.0) -> np.ndarray:
    """(n,) BL: median over ``frames`` ((T,) bool) of the silhouette's half cross-section at
    ``stations`` ((n,) fractions of each frame's length), divided by that length. ``edge_px``
    (px, >= 0) extends each half cross-section and each end of the midline (the outline's
    half-pixel, module docstring); the tips stay 0."""
    if edge_px < 0:
        raise ValueError(f"edge_px must be >= 0 pixels, got {edge_px}")
    profiles = []
    for index in np.flatnonzero(frames):
        points = track.midline_px[index]
        along = arc_length(points)
        half = np.where(track.half_width_px[index] > 0, track.half_width_px[index] + edge_px, 0.0)
        length = along[-1] + 2 * edge_px
        profiles.append(np.interp(stations * length - edge_px, along, half) / length)
    if not profiles:
        raise ValueError("no frames to measure a profile from")
    return np.median(profiles, axis=0)


def top_frame_at(top: ViewTrack, front: ViewTrack, sync_offset_s: float) -> np.ndarray:
    """(front frames,) index of the top-view frame at (or just after) each front-view frame's instant."""
    return np.clip(np.searchsorted(top.t_s, front.t_s - sync_offset_s), 0, len(top.t_s) - 1)


def lateral_fraction(top: ViewTrack, front: ViewTrack, sync_offset_s: float) -> np.ndarray:
    """(front frames,) how much of the fish's length lies along the tank (x) at each front-view
    frame, from the synchronised top-view midline (1 = seen exactly side-on; 0 where unknown)."""
    span = np.abs(top.midline_px[:, -1, 0] - top.midline_px[:, 0, 0])
    with np.errstate(invalid="ignore", divide="ignore"):
        lateral = np.where(top.measured, span / top.midline_length_px, 0.0)
    return np.nan_to_num(lateral[top_frame_at(top, front, sync_offset_s)])


def straightness(track: ViewTrack) -> np.ndarray:
    """(frames,) end-to-end distance of the midline over its length (1 = straight; 0 where not measured)."""
    with np.errstate(invalid="ignore", divide="ignore"):
        chord = np.linalg.norm(track.midline_px[:, -1] - track.midline_px[:, 0], axis=1) / track.midline_length_px
    return np.where(track.measured, np.nan_to_num(chord), 0.0)


def measure_profiles(top: ViewTrack, front: ViewTrack, body_length_m: float, sync_offset_s: float = 0.0,
                     preset: ProfilePreset = DEFAULT_PROFILES) -> BodyProfiles:
    """The fish's width and height profiles from its tracked top and front views."""
    stations = np.linspace(0.0, 1.0, N_PROFILE_STATIONS)
    top_frames = straightness(top) >= preset.min_chord
    front_frames = (straightness(front) >= preset.min_chord) & (lateral_fraction(top, front, sync_offset_s) >= preset.min_lateral)
    for view, frames in (("top", top_frames), ("front", front_frames)):
        if frames.sum() < preset.min_frames:
            raise ValueError(f"{view} view: {int(frames.sum())} straight{' side-on' if view == 'front' else ''} frames, "
                             f"a profile needs at least {preset.min_frames}")
    return BodyProfiles(stations, half_extent_profile(top, top_frames, stations, preset.edge_px),
                        half_extent_profile(front, front_frames, stations, preset.edge_px), float(body_length_m))
