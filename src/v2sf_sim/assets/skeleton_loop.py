"""The paper's skeleton loop, offline: an actor proposes one edit per step, the geometric
verifier fits it inside the skin, a critic scores the chain 1-5 with written feedback.

The loop stops when the score reaches ``stop_score`` (4), after ``max_iterations`` (6), or
when a chain comes back that was seen two steps before (a 2-cycle: the actor undoing its
own edit). The actor and the critic are protocols: :class:`RuleActor` and
:class:`GeometricCritic` are the deterministic defaults; a VLM actor or critic (for
example one served by an OpenAI-compatible endpoint) plugs in by implementing the same
two methods. Structural completion (:func:`~v2sf_sim.assets.skeleton.complete`) follows.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from v2sf_data.behavior.profiles import BodyProfiles
from v2sf_sim.assets.skeleton import (PAPER_SKELETON, Bone, SkeletonPreset, Template, Verification, choose_template,
                                      complete, first_chain, fit_inside, skin_half_axes, verify)

EXPERT_COVERAGE = (0.38, 0.64)
"""Fraction of BL the paper's expert chains span, before completion."""
MAX_OFFSET = 0.10
"""A bone centre further off the centreline than this fraction of the local half-axis is off."""


@dataclass(frozen=True)
class Critique:
    score: int
    """1 (unusable) to 5 (nothing to fix)."""
    feedback: tuple[str, ...]
    """One sentence per problem, most important first; empty at 5."""
    problems: tuple[tuple[str, int], ...] = ()
    """Machine-readable: (kind, bone index) per feedback sentence."""


class Critic(Protocol):
    def critique(self, bones: list[Bone], profiles: BodyProfiles) -> Critique: ...


class Actor(Protocol):
    def propose(self, bones: list[Bone], profiles: BodyProfiles, critique: Critique) -> list[Bone]:
        """The chain with one edit (add, remove, reposition or resize one bone)."""
        ...


class GeometricCritic:
    """Scores from measured facts: centreline offset per bone, coverage, gaps, alignment and
    containment; one point off per kind of problem."""

    def __init__(self, preset: SkeletonPreset = PAPER_SKELETON) -> None:
        self.preset = preset

    def critique(self, bones: list[Bone], profiles: BodyProfiles) -> Critique:
        length = profiles.body_length_m
        found: list[tuple[str, int, str]] = []
        for index, bone in enumerate(bones):
            a, b = skin_half_axes(profiles, np.array([bone.centre[0]]))
            off = max(abs(bone.centre[1]) / a[0], abs(bone.centre[2]) / b[0]) if a[0] > 0 and b[0] > 0 else np.inf
            if off > MAX_OFFSET:
                found.append(("offset", index, f"bone {index} sits {off:.0%} of the local half-width off the centreline"))
        for index, (front, back) in enumerate(zip(bones, bones[1:])):
            gap = front.x_range[0] - back.x_range[1]
            if gap > self.preset.max_gap_bl * length:
                found.append(("gap", index, f"a gap of {gap / length:.1%} BL between bones {index} and {index + 1}"))
        report: Verification = verify(bones, profiles)
        if report.corners_outside > 5:
            worst = int(np.argmax([verify([bone], profiles).max_penetration_m for bone in bones]))
            found.append(("outside", worst, f"{report.corners_outside} corners outside the skin, most at bone {worst}"))
        if report.coverage < EXPERT_COVERAGE[0]:
            found.append(("short", len(bones) - 1, f"the chain spans {report.coverage:.0%} of the body, "
                                                    f"less than {EXPERT_COVERAGE[0]:.0%}"))
        elif report.coverage > EXPERT_COVERAGE[1]:
            found.append(("long", len(bones) - 1, f"the chain spans {report.coverage:.0%} of the body, "
                                                   f"more than {EXPERT_COVERAGE[1]:.0%}"))
        if report.mean_alignment_deg >= 15 or report.max_alignment_deg >= 30:
            found.append(("alignment", 0, f"links misaligned (mean {report.mean_alignment_deg:.0f}, max "
                                          f"{report.max_alignment_deg:.0f} deg)"))
        kinds = {kind for kind, _, _ in found}
        return Critique(max(1, 5 - len(kinds)), tuple(text for _, _, text in found),
                        tuple((kind, index) for kind, index, _ in found))


class RuleActor:
    """Fixes the first problem of the critique with one edit: repositions an off-centre bone,
    moves a bone forward over a gap, resizes a bone through the skin, adds a bone behind a
    short chain or removes the last of a long one."""

    def __init__(self, preset: SkeletonPreset = PAPER_SKELETON) -> None:
        self.preset = preset

    def propose(self, bones: list[Bone], profiles: BodyProfiles, critique: Critique) -> list[Bone]:
        if not critique.problems:
            return bones
        kind, index = critique.problems[0]
        bones = list(bones)
        if kind == "offset":
            bones[index] = Bone((bones[index].centre[0], 0.0, 0.0), bones[index].half_extents)
        elif kind == "gap":
            front, back = bones[index], bones[index + 1]
            shift = front.x_range[0] - back.x_range[1]
            bones[index + 1] = Bone((back.centre[0] + shift, *back.centre[1:]), back.half_extents)
        elif kind == "outside":
            bone = bones[index]
            bones[index] = Bone(bone.centre, (bone.half_extents[0], 0.5 * bone.half_extents[1], 0.5 * bone.half_extents[2]))
        elif kind == "short":
            last = bones[-1]
            x1 = last.x_range[0]
            bones.append(Bone((x1 - last.half_extents[0], 0.0, 0.0), last.half_extents))
        elif kind == "long" and len(bones) > 2:
            bones.pop()
        return bones


@dataclass(frozen=True)
class LoopResult:
    bones: list[Bone]
    history: list[Critique] = field(default_factory=list)
    """The critique of every chain the loop saw, first to last."""
    stopped_by: str = "score"
    """``score``, ``iterations`` or ``cycle``."""


def _state(bones: list[Bone]) -> tuple:
    return tuple((tuple(np.round(b.centre, 9)), tuple(np.round(b.half_extents, 9))) for b in bones)


def run_loop(bones: list[Bone], profiles: BodyProfiles, actor: Actor, critic: Critic, max_iterations: int = 6,
             stop_score: int = 4, preset: SkeletonPreset = PAPER_SKELETON) -> LoopResult:
    """Actor, verifier and critic in turn from ``bones`` until a stop rule fires."""
    seen = [_state(bones)]
    history = [critic.critique(bones, profiles)]
    for _ in range(max_iterations):
        if history[-1].score >= stop_score:
            return LoopResult(bones, history, "score")
        proposal = actor.propose(bones, profiles, history[-1])
        bones = [fit_inside(bone, profiles, preset) if _within(bone, profiles) else bone for bone in proposal]
        state = _state(bones)
        history.append(critic.critique(bones, profiles))
        if len(seen) >= 2 and state == seen[-2]:
            return LoopResult(bones, history, "cycle")
        seen.append(state)
    return LoopResult(bones, history, "score" if history[-1].score >= stop_score else "iterations")


def _within(bone: Bone, profiles: BodyProfiles) -> bool:
    x0, x1 = bone.x_range
    return -profiles.body_length_m / 2 < x0 and x1 < profiles.body_length_m / 2


@dataclass(frozen=True)
class Skeleton:
    template: Template
    loop: LoopResult
    bones: list[Bone]
    """After structural completion."""
    verification: Verification


def make_skeleton(profiles: BodyProfiles, actor: Actor | None = None, critic: Critic | None = None,
                  template_name: str | None = None, preset: SkeletonPreset = PAPER_SKELETON) -> Skeleton:
    """Template -> first chain -> actor/critic loop -> structural completion -> stage-1 report."""
    template = choose_template(1 / (2 * float(profiles.half_height_bl.max())), template_name)
    loop = run_loop(first_chain(profiles, template, preset), profiles, actor or RuleActor(preset),
                    critic or GeometricCritic(preset), preset=preset)
    bones = complete(loop.bones, profiles, preset)
    return Skeleton(template, loop, bones, verify(bones, profiles))
