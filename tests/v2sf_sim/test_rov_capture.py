"""V2SF/ROVCapture-v0: the observation matches its spec, the capture rule, the prey's driver."""

import re

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import v2sf_sim  # noqa: F401 (registers the environments)
from loaders import load
from v2sf_sim.envs import ENVIRONMENT_IDS
from v2sf_sim.tasks import rov_capture
from v2sf_sim.tasks.rov_capture import CAPTURE, ENV_ID, OBSERVATIONS, OPEN_LOOP_CPG, REWARD_TERMS, Prey, RovCapture


@pytest.fixture(scope="module")
def fish_id(tiny_dataset):
    free = {row["fish_id"] for row in load("fish", tiny_dataset) if row["in_free_swimming"]}
    return next(row["fish_id"] for row in load("assets", tiny_dataset) if row["fish_id"] in free)


@pytest.fixture(scope="module")
def capture(tiny_dataset, fish_id):
    batch = RovCapture(fish_id, tiny_dataset, n_envs=2, threads=1, seed=4)
    yield batch
    batch.close()


def test_the_documented_table_is_the_observation(capture):
    table = re.findall(r"^\| `(\w+)` \| (\d+) \|", rov_capture.__doc__, flags=re.MULTILINE)
    assert [(name, int(size)) for name, size in table] == [(name, size) for name, size, _ in OBSERVATIONS]
    capture.reset_env(0, 0), capture.reset_env(1, 1)
    observation = capture.observe()
    assert observation.shape == (2, capture.observation_space.shape[0]) == (2, sum(s for _, s, _ in OBSERVATIONS))
    assert np.isfinite(observation).all()


def test_the_capture_env_is_registered_apart_from_the_benchmark_tasks():
    assert ENV_ID in gym.registry and ENV_ID not in ENVIRONMENT_IDS.values()


def test_the_start_puts_the_basket_at_the_declared_distance_level_and_still(capture):
    for episode in range(3):
        capture.reset_env(0, episode)
        low, high = CAPTURE.start_distance_m
        assert low - 1e-9 <= capture.distance[0] <= high + 1e-9
        fields = dict(zip([n for n, _, _ in OBSERVATIONS], np.split(capture.observe()[0], np.cumsum([s for _, s, _ in OBSERVATIONS])[:-1])))
        assert np.allclose(fields["basket_up"], [0, 0, 1], atol=1e-6) and np.allclose(fields["hull_velocity"], 0.0)


def _move_basket_onto_fish(capture, index, flip=False):
    """Put the vehicle so that its basket's centre sits on the fish (optionally upside down)."""
    sim, data = capture.sim, capture.sim.data[index]
    sim.place_vehicle(index, data.xpos[sim.hull_body].copy(), 0.0, np.zeros(3))
    offset = data.subtree_com[capture.fish.bone_body_ids[0]] - data.site_xpos[sim.basket_site]
    sim.place_vehicle(index, data.xpos[sim.hull_body] + offset, 0.0, np.zeros(3))
    if flip:  # roll the hull by 180 degrees about the axis through the basket centre (the x axis)
        hull = data.xpos[sim.hull_body].copy()
        basket = data.site_xpos[sim.basket_site].copy()
        data.qpos[sim.root_qpos + 3:sim.root_qpos + 7] = (0.0, 1.0, 0.0, 0.0)
        data.qpos[sim.root_qpos + 2] = basket[2] + (basket[2] - hull[2])
        mujoco.mj_forward(sim.model, data)
    capture.distance[index] = np.linalg.norm(capture.fish_in_basket(index))


def test_a_fish_held_in_the_basket_with_the_opening_up_is_caught_after_the_consecutive_steps(capture):
    capture.reset_env(0, 0), capture.reset_env(1, 0)
    _move_basket_onto_fish(capture, 0)
    _move_basket_onto_fish(capture, 1, flip=True)
    assert np.linalg.norm(capture.fish_in_basket(0)) < 1e-9 and np.linalg.norm(capture.fish_in_basket(1)) < 1e-9
    hold = np.zeros((2, 9))
    for step in range(CAPTURE.success_steps):
        _, terminated, _, blowup, success = capture.step(hold)
        for index in (0, 1):  # the fish swims on: keep the basket on it (the test is of the rule, not the pilot)
            if not terminated[index]:
                _move_basket_onto_fish(capture, index, flip=index == 1)
        expected = step == CAPTURE.success_steps - 1
        assert success[0] == expected and terminated[0] == expected and not success[1] and not blowup.any()
    assert capture.reward_terms["success"][0] == CAPTURE.success_bonus and capture.reward_terms["inside"][1] == 0
    assert set(capture.reward_terms) == set(REWARD_TERMS)


def test_the_capture_rule_on_constructed_states(capture):
    half = np.asarray(capture.rov.basket_inner_m) / 2
    assert capture.captured(np.zeros(3), 1.0)
    assert capture.captured(0.99 * half, 0.9)
    assert not capture.captured(np.zeros(3), -1.0)  # opening down
    assert not capture.captured(np.zeros(3), np.cos(np.radians(CAPTURE.upright_tilt_deg + 1)))
    for axis in range(3):
        outside = np.zeros(3)
        outside[axis] = 1.01 * half[axis]
        assert not capture.captured(outside, 1.0) and not capture.captured(-outside, 1.0)


def test_the_prey_is_driven_by_its_policy_or_flagged_as_the_open_loop_cpg(tiny_dataset, fish_id, capture):
    assert capture.info()["prey"] == OPEN_LOOP_CPG and not capture.prey_action().any()
    seen = []

    def act(observation):
        seen.append(observation.copy())
        return np.full((len(observation), 4), 0.5)

    driven = RovCapture(fish_id, tiny_dataset, Prey("blm", act, "test-policy"), n_envs=1, threads=1)
    driven.reset_env(0, 0)
    driven.step(np.zeros((1, 9)))
    assert driven.info()["prey"] == "test-policy"
    assert len(seen) == 1 and not np.array_equal(seen[0], driven.fish_batch.observe())  # it saw the pre-step state
    assert seen[0].shape == (1, driven.fish_batch.observation_space.shape[0])
    driven.close()


def test_a_prey_policy_of_another_observation_size_is_refused(tiny_dataset, fish_id):
    with pytest.raises(ValueError, match="expects 7 observations"):
        RovCapture(fish_id, tiny_dataset, Prey("blm", lambda o: o, "wrong", observation_size=7), threads=1)


def test_random_actions_run_the_gymnasium_checker_and_do_not_blow_up(tiny_dataset, fish_id):
    from gymnasium.utils.env_checker import check_env

    env = gym.make(ENV_ID, fish_id=fish_id, source=tiny_dataset)
    check_env(env.unwrapped, skip_render_check=True)
    env.reset(seed=0)
    env.action_space.seed(0)
    for _ in range(60):
        _, _, terminated, truncated, info = env.step(env.action_space.sample())
        assert not info["blowup"]
        if terminated or truncated:
            env.reset()
    env.close()


def test_there_is_one_capture_rule_and_an_unknown_name_is_refused():
    from v2sf_sim.tasks.rov_capture import capture_preset

    assert capture_preset(None) is CAPTURE and capture_preset("basket") is CAPTURE and CAPTURE.inside_reward == 0.0
    with pytest.raises(ValueError, match="choose one of basket"):
        capture_preset("through_opening")
