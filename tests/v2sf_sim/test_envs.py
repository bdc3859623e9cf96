"""The benchmark environments on the tiny built dataset: API, determinism, tasks, vector envs."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import v2sf_sim  # noqa: F401  (registers the environments)
from v2sf_data.contracts import EPISODE_FRAMES
from v2sf_sim.envs import ENVIRONMENT_IDS, FREE_SWIM_ID, TRAJECTORY_FOLLOWING_ID
from v2sf_sim.envs.vector import FishVectorEnv
from v2sf_sim.twin import load_twin

pytestmark = pytest.mark.filterwarnings("ignore:.*Box observation space.*infinity")


@pytest.fixture(scope="module")
def fish_id(tiny_dataset):
    from loaders import load

    free = {row["fish_id"] for row in load("fish", tiny_dataset) if row["in_free_swimming"]}  # episodes of both tasks
    return next(row["fish_id"] for row in load("assets", tiny_dataset)
                if row["mjcf"] and row["fish_id"].startswith("catfish") and row["fish_id"] in free)


def test_registered_on_import():
    assert set(ENVIRONMENT_IDS.values()) <= set(gym.registry)


@pytest.mark.parametrize("env_id", [TRAJECTORY_FOLLOWING_ID, FREE_SWIM_ID])
@pytest.mark.parametrize("action_space", ["blm", "joint", "cpg"])
def test_the_gymnasium_checker_passes(tiny_dataset, fish_id, env_id, action_space):
    env = gym.make(env_id, fish_id=fish_id, action_space=action_space, source=tiny_dataset)
    check_env(env.unwrapped, skip_render_check=True)
    observation, info = env.reset(seed=0)
    spec = info["observation_spec"]
    assert spec["size"] == observation.shape[0] == sum(field["size"] for field in spec["fields"])
    assert spec["action_space"] == action_space and spec["action_size"] == env.action_space.shape[0]
    env.close()


def test_reset_with_a_seed_is_deterministic(tiny_dataset, fish_id):
    def roll(seed):
        env = gym.make(TRAJECTORY_FOLLOWING_ID, fish_id=fish_id, source=tiny_dataset)
        observation, info = env.reset(seed=seed)
        env.action_space.seed(seed)
        trace = [observation]
        for _ in range(20):
            trace.append(env.step(env.action_space.sample())[0])
        return np.array(trace), info["episode_index"]

    first, episode = roll(3)
    again, same_episode = roll(3)
    np.testing.assert_array_equal(first, again)
    assert episode == same_episode


def test_trajectory_following_is_rooted_at_the_fish_and_scored_each_step(tiny_dataset, fish_id):
    env = gym.make(TRAJECTORY_FOLLOWING_ID, fish_id=fish_id, action_space="cpg", source=tiny_dataset)
    twin = load_twin(fish_id, tiny_dataset)
    _, info = env.reset(seed=0, options={"episode": 1})
    path = info["reference_path_bl"]
    assert path.shape == (EPISODE_FRAMES, 2)
    np.testing.assert_allclose(path[0], 0.0)
    np.testing.assert_allclose(info["position_bl"], 0.0, atol=1e-9)
    assert abs(info["heading_rad"]) < 1e-6
    assert info["start_frame"] == twin.episode_starts["trajectory_following"][1]
    # the real path's own length, in body lengths
    start = info["start_frame"]
    real = twin.xy_m[start:start + EPISODE_FRAMES]
    expected = np.linalg.norm(np.diff(real, axis=0), axis=1).sum() / twin.body_length_m
    assert np.linalg.norm(np.diff(path, axis=0), axis=1).sum() == pytest.approx(expected, rel=1e-9)
    phases = []
    for _ in range(90):
        _, reward, terminated, truncated, info = env.step(np.zeros(3))
        assert np.isfinite(reward) and info["curvature"].shape == (20,) and not info["blowup"]
        phases.append(info["phase_bl"])
    assert phases[-1] > 0  # the open-loop gait swims forward along its own path


def test_free_swimming_starts_from_a_real_frame(tiny_dataset, fish_id):
    env = gym.make(FREE_SWIM_ID, fish_id=fish_id, action_space="blm", source=tiny_dataset)
    twin = load_twin(fish_id, tiny_dataset)
    _, info = env.reset(seed=0, options={"episode": 0})
    real = twin.curvature[info["start_frame"]]
    # the body is bent to the real frame's shape (as far as its bones can)
    assert np.corrcoef(info["curvature"], real)[0, 1] > 0.5
    steps = 0
    truncated = terminated = False
    while not (truncated or terminated):
        _, reward, terminated, truncated, info = env.step(np.zeros(env.action_space.shape))
        assert reward == 0.0
        steps += 1
    assert truncated and steps == EPISODE_FRAMES


def test_a_bad_episode_and_a_bad_action_are_named(tiny_dataset, fish_id):
    env = gym.make(FREE_SWIM_ID, fish_id=fish_id, source=tiny_dataset)
    with pytest.raises(ValueError, match="episode must be in"):
        env.reset(options={"episode": 99})
    env.reset(seed=0)
    with pytest.raises(ValueError, match="NaN or infinite"):
        env.step(np.full(env.action_space.shape, np.nan))
    with pytest.raises(ValueError, match="unknown action_space"):
        gym.make(FREE_SWIM_ID, fish_id=fish_id, source=tiny_dataset, action_space="torque")


@pytest.mark.parametrize("mode", ["sync", "async", "vector_entry_point"])
def test_make_vec_in_every_mode(tiny_dataset, fish_id, mode):
    envs = gym.make_vec(FREE_SWIM_ID, num_envs=3, vectorization_mode=mode, fish_id=fish_id, source=tiny_dataset)
    observations, _ = envs.reset(seed=0)
    assert observations.shape[0] == 3
    for _ in range(5):
        observations, rewards, terminated, truncated, _ = envs.step(envs.action_space.sample())
    assert observations.shape == (3,) + envs.single_observation_space.shape and np.isfinite(observations).all()
    envs.close()


def test_the_native_vector_env_matches_single_envs_and_autoresets(tiny_dataset, fish_id):
    vector = FishVectorEnv("free_swimming", num_envs=2, fish_id=fish_id, source=tiny_dataset, threads=2)
    observations, info = vector.reset(options={"episodes": [0, 1]})
    single = gym.make(FREE_SWIM_ID, fish_id=fish_id, source=tiny_dataset)
    expected, _ = single.reset(options={"episode": 1})
    np.testing.assert_allclose(observations[1], expected, atol=1e-6)
    action = np.zeros(vector.single_action_space.shape)
    for step in range(EPISODE_FRAMES):
        observations, _, terminated, truncated, info = vector.step(np.stack([action, action]))
        expected, *_ = single.step(action)
    np.testing.assert_allclose(observations[1], expected, atol=1e-5)
    assert truncated.all() and info["curvature"].shape == (2, 20)
    observations, rewards, terminated, truncated, info = vector.step(np.stack([action, action]))
    assert not truncated.any() and np.all(rewards == 0) and np.all(info["t_s"] == 0)  # next-step autoreset
    vector.close()


# -- the training pool ----------------------------------------------------------------------
def test_training_episodes_start_only_in_the_training_segment(tiny_dataset, fish_id):
    from dataclasses import replace

    from v2sf_data.episodes import split_frame, training_starts
    from v2sf_sim.envs.batch import FishBatch
    from v2sf_sim.tasks.task import rerooted_path

    twin = load_twin(fish_id, tiny_dataset)
    split = split_frame(len(twin.clean))
    benchmark = np.concatenate(list(twin.episode_starts.values()))
    batch = FishBatch("trajectory_following", fish_id, "cpg", tiny_dataset, threads=1, episodes="training")
    starts = batch.episode_starts
    assert len(starts) and starts.tolist() == training_starts(
        "trajectory_following", np.isfinite(twin.xy_m).all(axis=1), twin.clean).tolist()
    assert not set(starts.tolist()) & set(benchmark.tolist()) and (starts + EPISODE_FRAMES <= split).all()
    assert (benchmark >= split).all()
    for episode, start in enumerate(starts[[0, -1]].tolist()):  # the reset follows the training frame's own path
        batch.reset_env(0, [0, len(starts) - 1][episode])
        np.testing.assert_allclose(batch.reference[0], rerooted_path(twin.xy_m, twin.heading_rad, start))
    batch.close()
    vector = FishVectorEnv("trajectory_following", num_envs=2, threads=1, fish_id=fish_id, source=tiny_dataset,
                           action_space="cpg", episodes="training")
    _, info = vector.reset(seed=1)
    for _ in range(3):  # autoresets draw from the same pool
        vector.step(np.zeros((2, 3)))
    assert all(vector.batch.episode_starts[k] + EPISODE_FRAMES <= split for k in info["episode_index"])
    vector.close()
    env = gym.make(TRAJECTORY_FOLLOWING_ID, fish_id=fish_id, source=tiny_dataset, episodes="training")
    assert all(env.reset(seed=seed)[1]["start_frame"] in starts for seed in range(3))
    env.close()
    with pytest.raises(ValueError, match=f"{fish_id}: the dataset's benchmark windows reach into the training segment"):
        replace(twin, episode_starts={**twin.episode_starts, "free_swimming": np.array([starts[-1] + 5])}).episode_pool(
            "trajectory_following", "training")  # as a dataset built with episodes v1 may have them


def test_a_pool_without_starts_and_an_unknown_pool_are_named(tiny_dataset):
    from loaders import load

    no_free = next(row["fish_id"] for row in load("fish", tiny_dataset) if not row["in_free_swimming"]
                   and row["fish_id"].startswith("catfish"))  # unclean frames in every 5 s window
    with pytest.raises(ValueError, match=rf"{no_free} has no free_swimming training episodes: .*\(frames 0-155 of 390\)"):
        gym.make(FREE_SWIM_ID, fish_id=no_free, source=tiny_dataset, episodes="training")
    with pytest.raises(ValueError, match="unknown episodes 'held_out'; .*benchmark, training"):
        gym.make(FREE_SWIM_ID, fish_id=no_free, source=tiny_dataset, episodes="held_out")


def test_blm_20_acts_in_all_modes_of_the_fishs_own_basis(tiny_dataset, fish_id):
    env = gym.make(TRAJECTORY_FOLLOWING_ID, fish_id=fish_id, action_space="blm_20", source=tiny_dataset)
    check_env(env.unwrapped, skip_render_check=True)
    full, own = env.unwrapped.batch.controller.blm, load_twin(fish_id, tiny_dataset).record.blm
    assert env.action_space.shape == (20,) and full.components.shape == (20, 20)
    np.testing.assert_allclose(full.components @ full.components.T, np.eye(20), atol=1e-9)
    np.testing.assert_allclose(np.abs(full.components[:own.n_modes]), np.abs(own.components), atol=1e-9)
    env.close()
