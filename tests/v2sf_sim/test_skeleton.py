"""Skeleton geometry: the template rule, the verifier, structural completion, stage-1 checks."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from v2sf_data.contracts import SPECIES
from v2sf_data.synth import BODY_PLANS
from v2sf_data.behavior.profiles import BodyProfiles
from v2sf_sim.assets.skeleton import (PAPER_SKELETON, Bone, choose_template, complete, first_chain, fit_inside, offset,
                                      penetration, templates, verify)

STATIONS = np.linspace(0, 1, 101)


def plan_profiles(species: str, length_m: float) -> BodyProfiles:
    plan = BODY_PLANS[species]
    return BodyProfiles(STATIONS, plan.width(STATIONS), plan.height(STATIONS), length_m)


def test_templates_and_the_papers_rule():
    assert len(templates()) == 14 and {t.name for t in templates()} >= {"carp", "salmon", "zander"}
    assert choose_template(9.0, name="carp").name == "carp"  # a name match wins
    assert choose_template(4.0).bones in (7, 8)
    assert choose_template(2.8).bones in (6, 7)
    assert choose_template(2.3).bones in (5, 6)
    assert choose_template(1.5).bones == 5
    ratio = 2.8
    band = [t for t in templates() if 6 <= t.bones <= 7]
    assert choose_template(ratio) == min(band, key=lambda t: abs(t.length_height_ratio - ratio))


@settings(max_examples=40, deadline=None)
@given(st.sampled_from(SPECIES), st.floats(0.015, 0.31), st.floats(0.05, 0.9), st.floats(0.01, 0.08),
       st.floats(0.0, 0.2), st.floats(-0.1, 0.1))
def test_the_verifier_leaves_every_corner_inside(species, length, station, half_length_bl, size_bl, off_bl):
    profiles = plan_profiles(species, length)
    x = length * (0.5 - station)
    half = min(half_length_bl * length, 0.49 * length - abs(x), 0.45 * length)
    if half <= 0:
        return
    bone = offset(Bone((x, 0.0, 0.0), (half, size_bl * length, size_bl * length)), off_bl * length, -off_bl * length)
    fitted = fit_inside(bone, profiles)
    assert fitted.centre[1:] == (0.0, 0.0)
    assert penetration(profiles, fitted.corners).max() <= 1e-9
    assert fitted.half_extents[1] <= bone.half_extents[1] and fitted.half_extents[0] == bone.half_extents[0]


@pytest.mark.parametrize("species", SPECIES)
@pytest.mark.parametrize("length", [0.015, 0.12, 0.31])
def test_completion_gives_a_contained_gapless_chain(species, length):
    profiles = plan_profiles(species, length)
    template = choose_template(1 / (2 * BODY_PLANS[species].height.peak))
    chain = first_chain(profiles, template)
    assert len(chain) == template.bones
    assert verify(chain, profiles).coverage == pytest.approx(0.5, abs=1e-9)
    bones = complete(chain, profiles)
    report = verify(bones, profiles)
    assert report.passed, report.failures
    assert report.corners_outside == 0 and 10 <= report.n_bones <= PAPER_SKELETON.max_bones
    assert 0.64 <= report.coverage <= 1.0
    spans = [bone.x_range for bone in bones]
    gaps = [front[0] - back[1] for front, back in zip(spans, spans[1:])]
    assert max(gaps) <= PAPER_SKELETON.max_gap_bl * length + 1e-12 and min(gaps) >= -1e-12  # no gaps, no overlaps


def test_completion_merges_overlaps_fills_gaps_and_caps_the_chain():
    profiles = plan_profiles("brown_trout", 0.2)
    a = Bone((0.02, 0, 0), (0.01, 0.002, 0.002))
    b = Bone((0.005, 0, 0), (0.01, 0.002, 0.002))   # overlaps a
    c = Bone((-0.04, 0, 0), (0.005, 0.002, 0.002))  # 3 cm (15% BL) behind b
    bones = complete([c, a, b], profiles)
    spans = [bone.x_range for bone in bones]
    assert all(front[0] == pytest.approx(back[1]) for front, back in zip(spans, spans[1:]))
    assert len(complete([a], profiles, type(PAPER_SKELETON)(max_bones=4))) == 4


def test_stage_one_lists_failures():
    profiles = plan_profiles("catfish", 0.2)
    fat = [Bone((0.0, 0.0, 0.0), (0.01, 0.05, 0.05)), Bone((-0.02, 0.0, 0.03), (0.01, 0.01, 0.01))]
    report = verify(fat, profiles)
    assert not report.passed
    assert any("corners outside" in f for f in report.failures) and any("mm through the skin" in f for f in report.failures)
    assert any("misaligned" in f for f in report.failures)
    with pytest.raises(ValueError, match="reaches past the body"):
        fit_inside(Bone((0.1, 0, 0), (0.02, 0.001, 0.001)), profiles)


@settings(max_examples=30, deadline=None)
@given(st.sampled_from(SPECIES), st.floats(0.015, 0.31))
def test_completion_adds_no_sliver_bones(species, length):
    profiles = plan_profiles(species, length)
    bones = complete(first_chain(profiles, choose_template(4.0), PAPER_SKELETON), profiles)
    lengths = np.array([2 * bone.half_extents[0] for bone in bones])
    assert lengths.min() >= PAPER_SKELETON.min_end_fraction * np.median(lengths) * 0.99
