"""Training throughput with the RL libraries, measured in one run (docs/environments.md).

    python benchmarks/bench_rl.py --source data/dataset [--fish catfish_001] [--steps 8192] [--envs 16]

Control steps per second (Task 1, ``blm`` actions, the default ``panel`` fluid) of:

1. the single environment stepped alone with random actions, and the native vector env
   (``--envs`` copies) stepped alone;
2. Stable-Baselines3 PPO (``MlpPolicy``, SB3's defaults but ``n_steps``) training on the
   single environment (``gym.make``; SB3 wraps it in a ``DummyVecEnv``), and on the native
   vector env through :class:`~v2sf_sim.sb3_vec_env.SB3VecEnv`, each for ``--steps``
   control steps, gradient updates included;
3. skrl PPO (a 64x64 Gaussian MLP, 8 epochs) training on the single environment and on the
   native vector env (``skrl.envs.wrappers.torch.wrap_env``).

The ratios compare each training rate with stepping the same environment alone.
"""

from __future__ import annotations

import argparse
import tempfile
import time
import warnings

import gymnasium as gym
import torch

import v2sf_sim  # noqa: F401  (registers the environments)
from loaders import list_fish, load
from v2sf_data.contracts import TRAJECTORY_FOLLOWING
from v2sf_sim.envs import TRAJECTORY_FOLLOWING_ID
from v2sf_sim.envs.vector import FishVectorEnv


def stepping_rate(env, steps: int, vector: bool) -> float:
    env.reset(seed=0)
    env.action_space.seed(0)
    start = time.perf_counter()
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        if not vector and (terminated or truncated):
            env.reset()
    return steps * (env.num_envs if vector else 1) / (time.perf_counter() - start)


def sb3_rate(env, steps: int, n_steps: int) -> float:
    from stable_baselines3 import PPO

    model = PPO("MlpPolicy", env, n_steps=n_steps, seed=0, device="cpu")
    start = time.perf_counter()
    model.learn(steps)
    return model.num_timesteps / (time.perf_counter() - start)


def skrl_rate(env, steps: int) -> float:
    from skrl.agents.torch.ppo import PPO
    from skrl.envs.wrappers.torch import wrap_env
    from skrl.memories.torch import RandomMemory
    from skrl.trainers.torch import SequentialTrainer
    from skrl.utils.model_instantiators.torch import deterministic_model, gaussian_model

    env = wrap_env(env, wrapper="gymnasium", verbose=False)
    network = [{"name": "net", "input": "OBSERVATIONS", "layers": [64, 64], "activations": "tanh"}]
    models = {"policy": gaussian_model(observation_space=env.observation_space, action_space=env.action_space,
                                       device="cpu", network=network, output="ACTIONS"),
              "value": deterministic_model(observation_space=env.observation_space, action_space=env.action_space,
                                           device="cpu", network=network, output="ONE")}
    rollouts = max(2048 // env.num_envs, 16)
    with tempfile.TemporaryDirectory() as folder:
        agent = PPO(models=models, memory=RandomMemory(memory_size=rollouts, num_envs=env.num_envs, device="cpu"),
                    observation_space=env.observation_space, action_space=env.action_space, device="cpu",
                    cfg={"rollouts": rollouts, "learning_epochs": 8, "mini_batches": 32,
                         "experiment": {"directory": folder, "write_interval": 0, "checkpoint_interval": 0}})
        trainer = SequentialTrainer(env=env, agents=agent, cfg={"timesteps": steps // env.num_envs, "headless": True,
                                                                "disable_progressbar": True,
                                                                "close_environment_at_exit": False})
        start = time.perf_counter()
        trainer.train()
        return (steps // env.num_envs) * env.num_envs / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--source", help="dataset folder (default: the embedded synthetic set)")
    parser.add_argument("--fish", help="fish id (default: the first Task 1 benchmark fish with an asset)")
    parser.add_argument("--steps", type=int, default=8192, help="control steps per training run (default: 8192)")
    parser.add_argument("--envs", type=int, default=16, help="copies in the native vector env (default: 16)")
    args = parser.parse_args()
    warnings.filterwarnings("ignore")
    torch.set_num_threads(1)
    with_asset = {row["fish_id"] for row in load("assets", args.source) if row["mjcf"]}
    fish = args.fish or next(record.fish_id for record in list_fish(source=args.source, task=TRAJECTORY_FOLLOWING)
                             if record.fish_id in with_asset)
    from v2sf_sim.sb3_vec_env import SB3VecEnv

    def single():
        return gym.make(TRAJECTORY_FOLLOWING_ID, fish_id=fish, source=args.source)

    def vector():
        return FishVectorEnv(TRAJECTORY_FOLLOWING, args.envs, fish_id=fish, source=args.source)

    rates = {"single env, stepping alone": stepping_rate(single(), args.steps // 4, vector=False),
             f"vector env x{args.envs}, stepping alone": stepping_rate(vector(), args.steps // (4 * args.envs),
                                                                      vector=True)}
    rates["SB3 PPO, single env"] = sb3_rate(single(), args.steps, n_steps=2048)
    rates[f"SB3 PPO, vector env x{args.envs} (SB3VecEnv)"] = sb3_rate(SB3VecEnv(vector()), args.steps,
                                                                     n_steps=2048 // args.envs)
    rates["skrl PPO, single env"] = skrl_rate(single(), args.steps)
    rates[f"skrl PPO, vector env x{args.envs}"] = skrl_rate(vector(), args.steps)
    alone = {"single": rates["single env, stepping alone"], "vector": rates[f"vector env x{args.envs}, stepping alone"]}
    print(f"fish {fish}, Task 1, blm actions, panel fluid; {args.steps} control steps per training run; "
          f"torch {torch.__version__}, 1 torch thread")
    for name, rate in rates.items():
        base = alone["vector" if "vector" in name else "single"]
        print(f"  {name:<42} {rate:8.0f} control steps/s  ({rate / base:.2f}x stepping alone, "
              f"{rate / rates['SB3 PPO, single env']:.2f}x SB3 on the single env)")


if __name__ == "__main__":
    main()
