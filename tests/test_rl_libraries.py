"""The environments under the RL libraries people train with, and the importers of their models.

Each library trains a tiny model for a few hundred control steps on the real environments
(both tasks, every action space, and the native vector env through the library's vector
interface); the trained models are imported as policy files and must give the library's
own deterministic actions to 1e-6 on 1,000 observations of the environment.
"""

from dataclasses import replace

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium.wrappers import RecordEpisodeStatistics
from gymnasium.wrappers.vector import RecordEpisodeStatistics as RecordVectorEpisodeStatistics
from skrl.agents.torch.ppo import PPO as SkrlPPO
from skrl.envs.wrappers.torch import wrap_env
from skrl.memories.torch import RandomMemory
from skrl.resources.preprocessors.torch import RunningStandardScaler
from skrl.trainers.torch import SequentialTrainer
from skrl.utils.model_instantiators.torch import deterministic_model, gaussian_model
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.vec_env import VecNormalize

import v2sf_sim  # noqa: F401  (registers the environments)
from v2sf_data.contracts import FREE_SWIMMING, TASKS, TRAJECTORY_FOLLOWING
from v2sf_eval.importers import from_sb3, from_sequential, from_skrl
from v2sf_eval.policy import ANY_FISH, PolicyMetadata, load, save
from v2sf_sim.controllers import ACTION_SPACES
from v2sf_sim.envs import ENVIRONMENT_IDS
from v2sf_sim.tasks.trajectory_following import BENCHMARK_TASKS
from v2sf_sim.envs.vector import FishVectorEnv
from v2sf_sim.sb3_vec_env import SB3VecEnv

pytestmark = pytest.mark.filterwarnings("ignore:.*Box observation space.*infinity", "ignore::UserWarning",
                                        "ignore::DeprecationWarning")

RESERVED_INFO_KEYS = {"episode", "_episode", "terminal_observation", "TimeLimit.truncated", "final_obs", "_final_obs",
                      "final_info", "_final_info", "final_observation"}
"""Keys gymnasium's wrappers and vector envs, SB3 and skrl put into ``info`` themselves."""
SHORT = replace(BENCHMARK_TASKS, timeout_s=1.0)
"""Task 1 episodes of 30 steps, so a few hundred steps cross several episode ends."""
STEPS = 200
TINY = [8]
"""Hidden layer widths of every trained network."""
COMBINATIONS = [(task, space) for task in TASKS for space in ACTION_SPACES]


@pytest.fixture(scope="module")
def fish_id(tiny_dataset):
    from loaders import load as load_config

    free = {row["fish_id"] for row in load_config("fish", tiny_dataset) if row["in_free_swimming"]}  # episodes of both tasks
    return next(row["fish_id"] for row in load_config("assets", tiny_dataset)
                if row["mjcf"] and row["fish_id"].startswith("catfish") and row["fish_id"] in free)


@pytest.fixture(scope="module")
def observations(tiny_dataset, fish_id):
    """1,008 observations of each (task, action space) from random swims (16 copies x 63 steps)."""
    found = {}
    for task, space in COMBINATIONS:
        env = FishVectorEnv(task, 16, fish_id=fish_id, action_space=space, source=tiny_dataset, threads=1)
        env.action_space.seed(0)
        rows = [env.reset(seed=0)[0]]
        for _ in range(62):
            rows.append(env.step(env.action_space.sample())[0])
        env.close()
        found[task, space] = np.concatenate(rows)
    return found


def make(task, space, dataset, fish_id):
    preset = SHORT if task == TRAJECTORY_FOLLOWING else None  # Task 2 has no preset
    return gym.make(ENVIRONMENT_IDS[task], fish_id=fish_id, action_space=space, source=dataset, preset=preset)


def assert_same_actions(network, expected, observations):
    with torch.no_grad():
        ours = np.clip(network(torch.as_tensor(observations)).numpy(), -1, 1)
    assert observations.shape[0] >= 1000
    np.testing.assert_allclose(ours, np.clip(expected, -1, 1), rtol=0, atol=1e-6)


def round_trip(network, tmp_path, spec=None):
    path = save(tmp_path / "imported.safetensors", {ANY_FISH: network}, tasks=[FREE_SWIMMING], action_space="blm",
                metadata=PolicyMetadata(name="imported"), observation_specs={ANY_FISH: spec})
    return load(path).actor_for("any_001")


# -- reserved keys ------------------------------------------------------------------------
@pytest.mark.parametrize("task", TASKS)
def test_record_episode_statistics_wraps_each_environment(tiny_dataset, fish_id, task):
    env = RecordEpisodeStatistics(make(task, "blm", tiny_dataset, fish_id))
    _, info = env.reset(seed=0)
    assert not RESERVED_INFO_KEYS & set(info)
    for steps in range(1, 400):
        _, _, terminated, truncated, info = env.step(env.action_space.sample())
        if terminated or truncated:
            break
        assert not RESERVED_INFO_KEYS & set(info)
    assert (terminated or truncated) and info["episode"]["l"] == steps and "episode_index" in info
    vector = RecordVectorEpisodeStatistics(FishVectorEnv(task, 2, fish_id=fish_id, source=tiny_dataset, threads=1))
    _, info = vector.reset(seed=0)
    assert not RESERVED_INFO_KEYS & set(info)
    for _ in range(155):  # past the end of a 5 s Task 2 episode
        _, _, terminated, truncated, info = vector.step(vector.action_space.sample())
        assert not RESERVED_INFO_KEYS & set(info) - {"episode", "_episode"}
    vector.close()


# -- Stable-Baselines3 --------------------------------------------------------------------
@pytest.mark.parametrize("task, space", COMBINATIONS)
def test_sb3_ppo_trains_on_every_environment_and_imports_exactly(tiny_dataset, fish_id, observations, task, space):
    model = PPO("MlpPolicy", make(task, space, tiny_dataset, fish_id), n_steps=100, batch_size=50, n_epochs=1,
                policy_kwargs={"net_arch": TINY}, seed=0, device="cpu")
    model.learn(STEPS)
    assert model.num_timesteps == STEPS and len(model.ep_info_buffer) >= 1  # episodes ended and were counted
    seen = observations[task, space]
    assert_same_actions(from_sb3(model), model.predict(seen, deterministic=True)[0], seen)


@pytest.mark.parametrize("task", TASKS)
def test_sb3_ppo_trains_on_the_native_vector_env_behind_vec_normalize(tiny_dataset, fish_id, observations, task,
                                                                      tmp_path):
    vector = FishVectorEnv(task, 8, fish_id=fish_id, source=tiny_dataset, threads=1)
    env = VecNormalize(SB3VecEnv(vector), norm_reward=False)
    model = PPO("MlpPolicy", env, n_steps=25, batch_size=50, n_epochs=1, policy_kwargs={"net_arch": TINY}, seed=0,
                device="cpu")
    model.learn(STEPS)
    assert model.num_timesteps == STEPS and env.obs_rms.count > STEPS
    seen = observations[task, "blm"]
    network = from_sb3(model, vec_normalize=env)
    expected = model.predict(env.normalize_obs(seen), deterministic=True)[0]
    assert_same_actions(network, expected, seen)
    np.testing.assert_allclose(np.clip(round_trip(network, tmp_path).act(seen, 0), -1, 1), np.clip(expected, -1, 1),
                               rtol=0, atol=1e-6)
    env.close()


def test_sb3_sac_imports_exactly(tiny_dataset, fish_id, observations):
    model = SAC("MlpPolicy", make(FREE_SWIMMING, "blm", tiny_dataset, fish_id), learning_starts=100, batch_size=32,
                policy_kwargs={"net_arch": TINY}, seed=0, device="cpu")
    model.learn(STEPS)
    seen = observations[FREE_SWIMMING, "blm"]
    assert_same_actions(from_sb3(model), model.predict(seen, deterministic=True)[0], seen)


# -- skrl -----------------------------------------------------------------------------------
def skrl_ppo(env, scaler: bool, folder):
    env = wrap_env(env, wrapper="gymnasium")
    network = [{"name": "net", "input": "OBSERVATIONS", "layers": TINY, "activations": "elu"}]
    models = {"policy": gaussian_model(observation_space=env.observation_space, action_space=env.action_space,
                                       device="cpu", network=network, output="ACTIONS"),
              "value": deterministic_model(observation_space=env.observation_space, action_space=env.action_space,
                                           device="cpu", network=network, output="ONE")}
    rollouts = STEPS // (4 * env.num_envs)  # four updates in the run
    cfg = {"rollouts": rollouts, "learning_epochs": 1, "mini_batches": 1,
           "experiment": {"directory": str(folder), "write_interval": 0, "checkpoint_interval": 0}}
    if scaler:
        cfg |= {"observation_preprocessor": RunningStandardScaler,
                "observation_preprocessor_kwargs": {"size": env.observation_space, "device": "cpu"}}
    agent = SkrlPPO(models=models, memory=RandomMemory(memory_size=rollouts, num_envs=env.num_envs, device="cpu"),
                    observation_space=env.observation_space, action_space=env.action_space, device="cpu", cfg=cfg)
    SequentialTrainer(env=env, agents=agent, cfg={"timesteps": STEPS // env.num_envs, "headless": True,
                                                  "disable_progressbar": True, "close_environment_at_exit": False}).train()
    env.close()
    return agent, models["policy"]


def skrl_mean(policy, observations, preprocessor=None):
    with torch.no_grad():
        tensor = torch.as_tensor(observations)
        tensor = preprocessor(tensor) if preprocessor is not None else tensor
        return policy.act({"observations": tensor}, role="policy")[1]["mean_actions"].numpy()


@pytest.mark.parametrize("task, space", COMBINATIONS)
def test_skrl_ppo_trains_on_every_environment_and_imports_exactly(tiny_dataset, fish_id, observations, task, space,
                                                                  tmp_path):
    torch.manual_seed(0)
    _, policy = skrl_ppo(make(task, space, tiny_dataset, fish_id), scaler=False, folder=tmp_path)
    seen = observations[task, space]
    assert_same_actions(from_skrl(policy), skrl_mean(policy, seen), seen)


@pytest.mark.parametrize("task", TASKS)
def test_skrl_ppo_trains_on_the_native_vector_env_with_a_scaler(tiny_dataset, fish_id, observations, task, tmp_path):
    torch.manual_seed(0)
    agent, policy = skrl_ppo(FishVectorEnv(task, 8, fish_id=fish_id, source=tiny_dataset, threads=1), scaler=True,
                             folder=tmp_path)
    scaler = agent._observation_preprocessor
    assert int(scaler.current_count) > STEPS // 2  # it was fitted to what the copies saw
    seen = observations[task, "blm"]
    assert_same_actions(from_skrl(policy, scaler), skrl_mean(policy, seen, scaler), seen)


# -- plain torch -------------------------------------------------------------------------------
def test_a_trained_sequential_imports_exactly(observations, tmp_path):
    seen = torch.as_tensor(observations[FREE_SWIMMING, "blm"])
    torch.manual_seed(0)
    module = torch.nn.Sequential(torch.nn.Linear(seen.shape[1], 8), torch.nn.Tanh(), torch.nn.Linear(8, 4))
    optimiser = torch.optim.Adam(module.parameters(), lr=1e-2)
    target = torch.sin(seen[:, :4])
    for _ in range(300):  # behaviour cloning of a made-up controller
        optimiser.zero_grad()
        loss = ((module(seen) - target) ** 2).mean()
        loss.backward()
        optimiser.step()
    network = from_sequential(module)
    with torch.no_grad():
        expected = module(seen).numpy()
    assert_same_actions(network, expected, seen.numpy())
    np.testing.assert_allclose(np.clip(round_trip(network, tmp_path).act(seen.numpy(), 4), -1, 1),
                               np.clip(expected, -1, 1), rtol=0, atol=1e-6)
