"""The kinematic fish: exact midline, behaviour, tank containment, gait ranges."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from v2sf_data.contracts import SPECIES
from v2sf_data.recording import PAPER_TANK
from v2sf_data.synth import kinematics
from v2sf_data.synth.kinematics import DENSE_XI, N_SEGMENTS, Behaviour, Individual, Swim
from v2sf_data.synth.species import BODY_PLANS, draw_body_length, measured_body_lengths


def one_sample(heading, phase, amplitude, bias, centroid):
    return Swim(t=np.zeros(1), centroid=np.array([centroid]), heading=np.array([heading]), phase=np.array([phase]),
                tail_beat_hz=np.ones(1), amplitude=np.array([amplitude]), bias=np.array([bias]),
                behaviour=np.zeros(1, np.int8), speed_m_s=np.zeros(1))


def remeasured_curvature(midline_xy: np.ndarray, body_length: float) -> np.ndarray:
    """kappa*BL at the interior dense nodes from the turning angle between neighbouring segments."""
    steps = np.diff(midline_xy, axis=-2)
    angle = np.unwrap(np.arctan2(steps[..., 1], steps[..., 0]), axis=-1)
    return np.diff(angle, axis=-1) / (1.0 / N_SEGMENTS)


@settings(max_examples=60)
@given(
    st.sampled_from(SPECIES),
    st.floats(0.015, 0.31),
    st.floats(-10, 10),
    st.floats(0, 2 * np.pi),
    st.floats(0, 3.0),
    st.floats(-0.8, 0.8),
    st.tuples(st.floats(0, 0.8), st.floats(0, 0.3), st.floats(0, 0.4)),
)
def test_midline_is_exact(species, body_length, heading, phase, amplitude, bias, centroid):
    plan = BODY_PLANS[species]
    fish = Individual(body_length, amplitude, 2.0, 0.6, plan.gait.wavelength_bl)
    sample = one_sample(heading, phase, amplitude, bias, centroid)
    points = kinematics.midline(plan, fish, sample)[0]
    segments = np.linalg.norm(np.diff(points, axis=0), axis=1)
    np.testing.assert_allclose(segments, body_length / N_SEGMENTS, rtol=1e-9)
    assert abs(segments.sum() / body_length - 1) < 1e-6
    steps = np.diff(points[:, :2], axis=0)
    mean_angle = np.unwrap(np.arctan2(steps[:, 1], steps[:, 0])).mean()
    assert np.angle(np.exp(1j * (mean_angle - heading - np.pi))) == pytest.approx(0, abs=1e-9)  # snout-to-tail steps
    weights = plan.width(DENSE_XI)
    np.testing.assert_allclose((weights[:, None] * points).sum(0) / weights.sum(), centroid, atol=1e-12)
    truth = kinematics.curvature(plan, fish, sample, DENSE_XI)[0]
    np.testing.assert_allclose(remeasured_curvature(points[:, :2], body_length), truth[1:-1], atol=2e-3)


@pytest.fixture(scope="module")
def long_swims():
    swims = {}
    for species in SPECIES:
        rng = np.random.default_rng([7, SPECIES.index(species)])
        plan = BODY_PLANS[species]
        fish = kinematics.draw_individual(plan, draw_body_length(species, rng), rng)
        swims[species] = (plan, fish, kinematics.simulate(plan, fish, PAPER_TANK, 60.0, 1 / 64, rng))
    return swims


@pytest.mark.parametrize("species", SPECIES)
def test_fish_stays_in_the_water(long_swims, species):
    plan, fish, swim = long_swims[species]
    points = kinematics.midline(plan, fish, swim)
    reach = plan.width(DENSE_XI)[None, :] * fish.body_length_m
    assert (points[..., 0] - reach).min() >= 0 and (points[..., 0] + reach).max() <= PAPER_TANK.length_m
    assert (points[..., 1] - reach).min() >= 0 and (points[..., 1] + reach).max() <= PAPER_TANK.width_m
    half_height = plan.height.peak * fish.body_length_m
    assert swim.centroid[:, 2].min() - half_height > 0
    assert swim.centroid[:, 2].max() + half_height < PAPER_TANK.water_depth_m
    assert np.ptp(swim.centroid[:, 2]) > 0.2 * fish.body_length_m  # some depth variation


@pytest.mark.parametrize("species", SPECIES)
def test_gait_lands_in_documented_ranges(long_swims, species):
    plan, fish, swim = long_swims[species]
    cruising = swim.behaviour == Behaviour.CRUISE
    assert cruising.mean() > 0.2
    low, high = plan.gait.cruise_hz
    assert low <= np.median(swim.tail_beat_hz[cruising]) <= high
    speed_bl_s = swim.speed_m_s[cruising] / fish.body_length_m
    slow, fast = plan.gait.cruise_speed_bl_s
    assert slow <= np.median(speed_bl_s) <= fast
    assert np.abs(kinematics.curvature(plan, fish, swim, DENSE_XI)).max() < 4.0


@pytest.mark.parametrize("species", SPECIES)
def test_fish_swim_head_first_and_bend_into_their_turns(long_swims, species):
    plan, fish, swim = long_swims[species]
    points = kinematics.midline(plan, fish, swim)[..., :2]
    body_axis = points[:, 0] - points[:, -1]  # tail to snout
    velocity = np.gradient(swim.centroid[:, :2], axis=0)
    moving = np.linalg.norm(velocity, axis=1) > 0
    assert np.mean(np.einsum("td,td->t", body_axis, velocity)[moving] > 0) > 0.99
    # Turning left (heading increasing) the snout points left of the body: read snout to
    # tail, the midline curves clockwise (negative kappa), and the other way round.
    turn_rate = np.gradient(np.unwrap(swim.heading))
    mean_kappa = kinematics.curvature(plan, fish, swim, DENSE_XI).mean(axis=1)
    turning = np.abs(turn_rate) > np.percentile(np.abs(turn_rate), 75)
    assert np.mean(np.sign(mean_kappa[turning]) == -np.sign(turn_rate[turning])) > 0.9


def test_all_behaviours_occur(long_swims):
    seen = np.concatenate([swim.behaviour for _, _, swim in long_swims.values()])
    assert set(np.unique(seen)) == {int(b) for b in Behaviour}


def test_speed_follows_the_gait(long_swims):
    # Faster tail beats swim faster: speed = stride x frequency, not drawn independently.
    plan, fish, swim = long_swims["brook_trout"]
    steady = swim.behaviour != Behaviour.GLIDE
    correlation = np.corrcoef(swim.tail_beat_hz[steady], swim.speed_m_s[steady])[0, 1]
    assert correlation > 0.5


@pytest.mark.parametrize("species", SPECIES)
def test_body_lengths_follow_the_reference(species):
    rng = np.random.default_rng(3)
    lengths = np.array([draw_body_length(species, rng) for _ in range(300)])
    measured = measured_body_lengths().get(species)
    if measured is None:
        low, high = BODY_PLANS[species].body_length_range_m
        assert low <= lengths.min() and lengths.max() <= high
    else:
        assert 0.8 * measured.min() <= lengths.min() and lengths.max() <= 1.25 * measured.max()
        assert np.median(lengths) == pytest.approx(np.median(measured), rel=0.15)
