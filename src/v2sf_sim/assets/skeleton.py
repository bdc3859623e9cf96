"""The fish's internal skeleton: a chain of box bones inside its skin, head to tail.

Frame: the canonical mesh frame of :mod:`v2sf_sim.assets.mesh` (metres, body axis along
x, snout at +x, tail at -x, centred), where body station ``s`` (0 = snout) lies at
``x = L/2 - s L``. The skin is the lofted body of the fish's :class:`BodyProfiles`: a
point is inside when ``(y / a(x))^2 + (z / b(x))^2 <= 1`` with the half-width ``a`` and
half-height ``b`` at its x.

This module holds the geometry every skeleton stage shares: the body-plan template
choice (the paper's rule, :func:`choose_template`), the first chain a template gives, the
geometric verifier (:func:`fit_inside`: snap to the centreline, shrink until contained),
the deterministic structural completion R (:func:`complete`) and the stage-1
verification report (:func:`verify`).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, replace
from functools import cache
from importlib.resources import files

import numpy as np

from v2sf_data.behavior.profiles import BodyProfiles


@dataclass(frozen=True)
class SkeletonPreset:
    """The paper's skeleton rules, in body lengths."""

    first_span: tuple[float, float] = (0.25, 0.75)
    """Stations a template's first chain spans (the paper's expert chains: 38-64% of BL)."""
    bone_fill: float = 0.6
    """A new bone's half-width and half-height as a fraction of the skin's at its ends."""
    max_gap_bl: float = 0.02
    """Completion fills inner gaps wider than this."""
    head_threshold: float = 0.15
    """Completion extends toward the skull while the cross-section is >= this fraction of its maximum ..."""
    tail_threshold: float = 0.03
    """... and toward the caudal-fin base while it is >= this fraction."""
    max_bones: int = 22
    min_end_fraction: float = 0.5
    """Extension never adds an end bone shorter than this fraction of the median bone: it stretches
    the end bone instead. (A 0.16 mm sliver at a fry's skull, with ~10^-14 kg m^2 of inertia
    under the skull's drag, made the simulation diverge.)"""
    margin: float = 0.98
    """A fitted bone's corners reach at most this fraction of the way to the skin."""


PAPER_SKELETON = SkeletonPreset()
CONTAINMENT_TOLERANCE_M = 1e-6
"""A corner counts as outside the skin only beyond this (a fitted corner may touch it)."""


@dataclass(frozen=True)
class Bone:
    """An axis-aligned box: centre (m) and half-extents along x (length), y (width), z (height)."""

    centre: tuple[float, float, float]
    half_extents: tuple[float, float, float]

    @property
    def x_range(self) -> tuple[float, float]:
        return self.centre[0] - self.half_extents[0], self.centre[0] + self.half_extents[0]

    @property
    def corners(self) -> np.ndarray:
        """(8, 3) corner points."""
        signs = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)], float)
        return np.asarray(self.centre) + signs * np.asarray(self.half_extents)

    @property
    def volume(self) -> float:
        return float(8 * np.prod(self.half_extents))


@dataclass(frozen=True)
class Template:
    name: str
    bones: int
    length_height_ratio: float


@cache
def templates() -> tuple[Template, ...]:
    """The paper's 14 hand-built body plans (``reference/skeleton_templates.json``)."""
    data = json.loads(files("v2sf_sim").joinpath("reference/skeleton_templates.json").read_text())
    return tuple(Template(name, entry["bones"], entry["size_lht"][0] / entry["size_lht"][1])
                 for name, entry in data["templates"].items())


def choose_template(length_height_ratio: float, name: str | None = None) -> Template:
    """The paper's rule: a template of that name if there is one; otherwise the bone-count band of
    the body's length/height ratio (>= 3.2: 7-8 bones, >= 2.6: 6-7, >= 2.15: 5-6, else 5), then the
    nearest length/height ratio within it (over all templates if the band has none)."""
    for template in templates():
        if template.name == name:
            return template
    bands = ((3.2, (7, 8)), (2.6, (6, 7)), (2.15, (5, 6)), (0.0, (5, 5)))
    low, high = next(band for limit, band in bands if length_height_ratio >= limit)
    candidates = [t for t in templates() if low <= t.bones <= high] or list(templates())
    return min(candidates, key=lambda t: (abs(t.length_height_ratio - length_height_ratio), t.name))


def _x_of(profiles: BodyProfiles, station: float | np.ndarray) -> np.ndarray:
    return profiles.body_length_m * (0.5 - np.asarray(station, float))


def skin_half_axes(profiles: BodyProfiles, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Half-width and half-height (m) of the skin at x (m); zero beyond the body."""
    station = 0.5 - np.asarray(x, float) / profiles.body_length_m
    inside = (station >= 0) & (station <= 1)
    scale = profiles.body_length_m
    a = np.where(inside, np.interp(station, profiles.stations, profiles.half_width_bl) * scale, 0.0)
    b = np.where(inside, np.interp(station, profiles.stations, profiles.half_height_bl) * scale, 0.0)
    return a, b


def penetration(profiles: BodyProfiles, points: np.ndarray) -> np.ndarray:
    """How far each point (n, 3) lies outside the skin (m, 0 inside): radially in its cross-section,
    or along x beyond the snout or tail."""
    points = np.asarray(points, float)
    a, b = skin_half_axes(profiles, points[:, 0])
    with np.errstate(divide="ignore", invalid="ignore"):
        radius = np.sqrt((points[:, 1] / a) ** 2 + (points[:, 2] / b) ** 2)
        radial = np.where(radius > 1, (radius - 1) * np.hypot(points[:, 1], points[:, 2]) / radius, 0.0)
    beyond = np.maximum(np.abs(points[:, 0]) - profiles.body_length_m / 2, 0.0)
    radial = np.where((a > 0) & (b > 0), radial, np.hypot(points[:, 1], points[:, 2]) + beyond)
    return np.nan_to_num(radial, nan=0.0) + beyond


def fit_inside(bone: Bone, profiles: BodyProfiles, preset: SkeletonPreset = PAPER_SKELETON) -> Bone:
    """The geometric verifier: snap ``bone`` to the centreline (y = z = 0) and shrink its width and
    height (keeping their ratio) until its corners are inside the skin."""
    x0, x1 = bone.x_range
    _, hw, hh = bone.half_extents
    a, b = skin_half_axes(profiles, np.array([x0, x1]))
    if np.any(a <= 0) or np.any(b <= 0):
        raise ValueError(f"bone from x = {x0:.4f} to {x1:.4f} m reaches past the body")
    reach = np.sqrt(np.max((hw / a) ** 2 + (hh / b) ** 2))
    factor = min(1.0, preset.margin / reach) if reach > 0 else 1.0
    return Bone((bone.centre[0], 0.0, 0.0), (bone.half_extents[0], hw * factor, hh * factor))


def _bone_between(profiles: BodyProfiles, x0: float, x1: float, preset: SkeletonPreset) -> Bone:
    a, b = skin_half_axes(profiles, np.array([x0, x1]))
    box = Bone(((x0 + x1) / 2, 0.0, 0.0), ((x1 - x0) / 2, preset.bone_fill * a.min(), preset.bone_fill * b.min()))
    return fit_inside(box, profiles, preset)


def first_chain(profiles: BodyProfiles, template: Template, preset: SkeletonPreset = PAPER_SKELETON) -> list[Bone]:
    """A template's chain: its number of equal bones over ``preset.first_span``, head first."""
    edges = _x_of(profiles, np.linspace(*preset.first_span, template.bones + 1))
    return [_bone_between(profiles, float(edges[i + 1]), float(edges[i]), preset) for i in range(template.bones)]


def _cross_section(profiles: BodyProfiles) -> np.ndarray:
    return np.pi * profiles.half_width_bl * profiles.half_height_bl


def complete(bones: list[Bone], profiles: BodyProfiles, preset: SkeletonPreset = PAPER_SKELETON) -> list[Bone]:
    """Structural completion R: snap and fit every bone, merge overlapping neighbours, fill inner
    gaps wider than ``max_gap_bl``, extend toward the skull and the caudal-fin base to where the
    cross-section falls below ``head_threshold`` / ``tail_threshold`` of its maximum (bones of the
    median length), and cap the chain at ``max_bones`` (the shortest neighbours merged first)."""
    length = profiles.body_length_m
    spans = sorted((bone.x_range for bone in bones), key=lambda span: -span[1])  # head (+x) first
    merged: list[list[float]] = []
    for x0, x1 in spans:
        if merged and x1 > merged[-1][0] + 1e-9 * length:  # overlaps the previous (more anterior) bone
            merged[-1][0] = min(merged[-1][0], x0)
        else:
            merged.append([x0, x1])
    filled: list[tuple[float, float]] = []
    for x0, x1 in merged:
        if filled and filled[-1][0] - x1 > preset.max_gap_bl * length:
            filled.append((x1, filled[-1][0]))  # a bone across the gap
        filled.append((x0, x1))
    section = _cross_section(profiles)
    reach = section >= preset.head_threshold * section.max()
    head_x = float(_x_of(profiles, profiles.stations[np.argmax(reach)]))
    tail_reach = section >= preset.tail_threshold * section.max()
    tail_x = float(_x_of(profiles, profiles.stations[len(tail_reach) - 1 - np.argmax(tail_reach[::-1])]))
    step = float(np.median([x1 - x0 for x0, x1 in filled]))
    while filled[0][1] + 1e-12 < head_x and len(filled) < preset.max_bones:
        top = filled[0][1]
        if head_x - top < preset.min_end_fraction * step:  # stretch the end bone rather than add a sliver
            filled[0] = (filled[0][0], head_x)
            break
        filled.insert(0, (top, min(top + step, head_x)))
    while filled[-1][0] - 1e-12 > tail_x and len(filled) < preset.max_bones:
        bottom = filled[-1][0]
        if bottom - tail_x < preset.min_end_fraction * step:
            filled[-1] = (tail_x, filled[-1][1])
            break
        filled.append((max(bottom - step, tail_x), bottom))
    while len(filled) > preset.max_bones:
        lengths = [filled[i][1] - filled[i + 1][0] for i in range(len(filled) - 1)]
        i = int(np.argmin(lengths))
        filled[i:i + 2] = [(filled[i + 1][0], filled[i][1])]
    return [_bone_between(profiles, x0, x1, preset) for x0, x1 in filled]


@dataclass(frozen=True)
class Verification:
    """Stage-1 checks of a skeleton (the paper's): containment, coverage, alignment."""

    corners_outside: int
    max_penetration_m: float
    coverage: float
    """Fraction of the body length the chain spans, first bone's front to last bone's back."""
    mean_alignment_deg: float
    max_alignment_deg: float
    n_bones: int

    @property
    def failures(self) -> list[str]:
        problems = []
        if self.corners_outside > 5:
            problems.append(f"{self.corners_outside} bone corners outside the skin (> 5)")
        if self.max_penetration_m >= 0.002:
            problems.append(f"bones reach {self.max_penetration_m * 1000:.1f} mm through the skin (>= 2 mm)")
        if self.mean_alignment_deg >= 15 or self.max_alignment_deg >= 30:
            problems.append(f"bones misaligned with the centreline (mean {self.mean_alignment_deg:.1f}, "
                            f"max {self.max_alignment_deg:.1f} deg)")
        return problems

    @property
    def passed(self) -> bool:
        return not self.failures


def verify(bones: list[Bone], profiles: BodyProfiles) -> Verification:
    """The stage-1 report. Bones are x-aligned boxes and the lofted skin's centreline is the x axis,
    so alignment is the angle of each bone-to-bone link (centre to centre) to the x axis."""
    corners = np.vstack([bone.corners for bone in bones])
    depth = penetration(profiles, corners)
    centres = np.array([bone.centre for bone in bones])
    links = np.diff(centres, axis=0)
    angles = np.degrees(np.arctan2(np.hypot(links[:, 1], links[:, 2]), np.abs(links[:, 0]))) if len(links) else np.zeros(1)
    front, back = bones[0].x_range[1], bones[-1].x_range[0]
    return Verification(int(np.count_nonzero(depth > CONTAINMENT_TOLERANCE_M)), float(depth.max()),
                        float((front - back) / profiles.body_length_m), float(angles.mean()), float(angles.max()),
                        len(bones))


def offset(bone: Bone, dy: float = 0.0, dz: float = 0.0) -> Bone:
    """``bone`` moved across the body (an edit the verifier undoes by snapping)."""
    return replace(bone, centre=(bone.centre[0], bone.centre[1] + dy, bone.centre[2] + dz))
