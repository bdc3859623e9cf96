"""PPO on the native batched environment: skrl's agent, this module's loop.

skrl provides the algorithm (clipped surrogate, GAE, the KL-adaptive learning rate,
running observation and value scalers); the loop below is ours, readable top to bottom,
because the environment resets an episode in the step it ends (the transition keeps
its true last observation, which time-limit bootstrapping needs) and because the CSV
log, the checkpoints and ``--resume`` are the toolkit's own. Settings are the paper's
(:data:`PAPER_PPO`).

A checkpoint is written at update boundaries (every ``checkpoint_every`` updates and at
the end): the agent's modules, optimiser, scalers and schedule, the random generators and
the counters. A resumed run continues from the last one; the episodes in flight when the
run was killed start over (and AMP's replay buffer of past features refills).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np
import torch
try:
    from skrl.agents.torch.amp import AMP, AMP_CFG
    from skrl.agents.torch.ppo import PPO, PPO_CFG
    from skrl.memories.torch import RandomMemory
    from skrl.models.torch import DeterministicMixin, GaussianMixin, Model
    from skrl.resources.preprocessors.torch import RunningStandardScaler
    from skrl.resources.schedulers.torch import KLAdaptiveLR
except ImportError:  # pragma: no cover - the extra is missing
    raise ImportError("training with PPO needs skrl: pip install \"video2swimfish[train]\"") from None
from torch import nn
from tqdm.auto import tqdm

from v2sf_eval.importers.skrl import from_skrl
from v2sf_eval.metrics.names import COMPLETION_RATE
from v2sf_eval.policy import MLPPolicy
from v2sf_eval.training.checkpoints import load_checkpoint, save_checkpoint
from v2sf_eval.training.motion_prior import FEATURE_SIZE, MotionHistory
from v2sf_eval.training.networks import HIDDEN_LAYERS, LOG_STD_INIT, OBSERVATION_CLIP, mean_network, mlp
from v2sf_eval.training.training_log import TrainingLog
from v2sf_sim.envs.batch import FishBatch


@dataclass(frozen=True)
class PPOPreset:
    """PPO's settings (the paper's, ``../shared/reference``; what the paper leaves open is marked)."""

    n_envs: int = 16
    """Environments of the fish stepped as one batch."""
    horizon: int = 256
    """Control steps per environment between updates."""
    learning_epochs: int = 5
    mini_batches: int = 4
    """Mini-batches per epoch (not given by the paper; Isaac Lab's default)."""
    discount: float = 0.99
    gae_lambda: float = 0.95
    learning_rate: float = 3e-4
    """Initial learning rate, then adapted to keep the KL divergence near ``kl_target``."""
    kl_target: float = 0.008
    ratio_clip: float = 0.2
    value_clip: float = 0.2
    entropy_scale: float = 0.003
    value_loss_scale: float = 1.0
    """(not given by the paper)"""
    grad_norm_clip: float = 1.0
    """(not given by the paper)"""
    log_std_init: float = LOG_STD_INIT
    checkpoint_every: int = 1
    """Updates between checkpoints."""


PAPER_PPO = PPOPreset()


@dataclass(frozen=True)
class AMPPreset:
    """The adversarial motion prior's settings (``joint_rl_amp``); what the paper leaves open is skrl's default."""

    style_weight: float = 0.2
    """The paper's style weight: reward = (1 - w) task + w style, as in Peng et al.'s AMP."""
    discriminator_hidden: tuple[int, ...] = (128, 128)
    amp_batch_size: int = 512
    motion_dataset_size: int = 16_384
    """Reference features held at a time (drawn with replacement from the fish's own clean training frames)."""
    replay_buffer_size: int = 65_536
    """The policy's past features the discriminator also sees (skrl's defence against overfitting)."""


PAPER_AMP = AMPPreset()


@dataclass(frozen=True)
class MotionPrior:
    """What ``joint_rl_amp`` adds to PPO: the real fish's features (:mod:`~v2sf_eval.training.motion_prior`)."""

    reference: np.ndarray
    """(m, 46) features of the fish's own clean training frames."""
    preset: AMPPreset = PAPER_AMP


class GaussianActor(GaussianMixin, Model):
    """The policy: ``mean_network`` (one ``nn.Sequential``, as the skrl importer expects) and a state-independent
    log standard deviation."""

    def __init__(self, observation_space: Any, action_space: Any, log_std_init: float) -> None:
        Model.__init__(self, observation_space=observation_space, action_space=action_space, device="cpu")
        GaussianMixin.__init__(self, clip_actions=False, clip_log_std=True, min_log_std=-20.0, max_log_std=2.0)
        self.net = mean_network(self.num_observations, self.num_actions)
        self.log_std_parameter = nn.Parameter(torch.full((self.num_actions,), float(log_std_init)))

    def compute(self, inputs: dict[str, Any], role: str = "") -> tuple[torch.Tensor, dict[str, Any]]:
        return self.net(inputs["observations"]), {"log_std": self.log_std_parameter}


class ScalarNetwork(DeterministicMixin, Model):
    """One value per input through hidden ELU layers ``hidden``: the critic (observation -> value) and AMP's
    discriminator (46-value feature -> logit)."""

    def __init__(self, observation_space: Any, action_space: Any, hidden: Sequence[int]) -> None:
        Model.__init__(self, observation_space=observation_space, action_space=action_space, device="cpu")
        DeterministicMixin.__init__(self, clip_actions=False)
        self.net = mlp([self.num_observations, *hidden, 1])

    def compute(self, inputs: dict[str, Any], role: str = "") -> tuple[torch.Tensor, dict[str, Any]]:
        return self.net(inputs["observations"]), {}


def make_agent(batch: FishBatch, preset: PPOPreset = PAPER_PPO, prior: MotionPrior | None = None) -> PPO | AMP:
    """A skrl PPO agent with the preset's settings for ``batch``'s observation and action spaces (AMP's, with
    the discriminator and its reference features, when a motion ``prior`` is given)."""
    observation_space, action_space = batch.observation_space, batch.action_space
    settings = dict(
        rollouts=preset.horizon, learning_epochs=preset.learning_epochs, mini_batches=preset.mini_batches,
        discount_factor=preset.discount, gae_lambda=preset.gae_lambda, learning_rate=preset.learning_rate,
        learning_rate_scheduler=KLAdaptiveLR, learning_rate_scheduler_kwargs={"kl_threshold": preset.kl_target},
        observation_preprocessor=RunningStandardScaler,
        observation_preprocessor_kwargs={"size": observation_space, "clip_threshold": OBSERVATION_CLIP, "device": "cpu"},
        value_preprocessor=RunningStandardScaler, value_preprocessor_kwargs={"size": 1, "device": "cpu"},
        ratio_clip=preset.ratio_clip, value_clip=preset.value_clip, entropy_loss_scale=preset.entropy_scale,
        value_loss_scale=preset.value_loss_scale, grad_norm_clip=preset.grad_norm_clip,
        time_limit_bootstrap=prior is None)  # AMP's own would be scaled by the task weight: see truncation_bootstrap
    experiment = {"write_interval": 0, "checkpoint_interval": 0}  # the toolkit writes its own log and checkpoints
    models = {"policy": GaussianActor(observation_space, action_space, preset.log_std_init),
              "value": ScalarNetwork(observation_space, action_space, HIDDEN_LAYERS)}
    memory = RandomMemory(memory_size=preset.horizon, num_envs=batch.n_envs, device="cpu")
    if prior is None:
        cfg = PPO_CFG(**settings, experiment=experiment)
        agent = PPO(models=models, memory=memory, observation_space=observation_space, action_space=action_space,
                    device="cpu", cfg=cfg)
    else:
        amp = prior.preset
        feature_space = gymnasium.spaces.Box(-np.inf, np.inf, (FEATURE_SIZE,), np.float32)
        cfg = AMP_CFG(**settings, experiment=experiment, task_reward_scale=1.0 - amp.style_weight, style_reward_scale=amp.style_weight,
                      amp_batch_size=amp.amp_batch_size, amp_observation_preprocessor=RunningStandardScaler,
                      amp_observation_preprocessor_kwargs={"size": feature_space, "device": "cpu"})
        reference = torch.as_tensor(prior.reference, dtype=torch.float32)
        models["discriminator"] = ScalarNetwork(feature_space, action_space, amp.discriminator_hidden)
        agent = AMP(models=models, memory=memory, observation_space=observation_space, action_space=action_space,
                    device="cpu", cfg=cfg, amp_observation_space=feature_space,
                    motion_dataset=RandomMemory(memory_size=amp.motion_dataset_size, device="cpu"),
                    reply_buffer=RandomMemory(memory_size=amp.replay_buffer_size, device="cpu"),
                    collect_reference_motions=lambda n: reference[torch.randint(len(reference), (n,))])
    agent.init()
    agent.enable_training_mode(True)
    return agent


def warm_start(agent: PPO, network: nn.Sequential, mean: np.ndarray, std: np.ndarray, samples: int) -> None:
    """Start the policy from a cloned ``network`` (a ``mean_network``) on observations normalised by
    ``(mean, std)`` of ``samples`` observations: its weights, and the scaler's running statistics set to that
    normalisation, weighted by those samples (so the first updates move it as little as they would have)."""
    agent.policy.net.load_state_dict(network.state_dict())
    scaler = agent._observation_preprocessor
    with torch.no_grad():
        scaler.running_mean.copy_(torch.as_tensor(mean, dtype=torch.float64))
        scaler.running_variance.copy_(torch.as_tensor(np.square(std), dtype=torch.float64))
        scaler.current_count.fill_(float(samples))


def truncation_bootstrap(agent: AMP, rewards: torch.Tensor, next_observations: torch.Tensor,
                         truncated: torch.Tensor) -> torch.Tensor:
    """AMP's task rewards (n, 1) with ``gamma V(s')`` added where an episode was cut by its time limit, divided by
    the task weight: skrl's AMP adds the bootstrap to the task reward and then weights it (0.8), which would
    shrink the value it stands for; this way the combined reward carries it whole."""
    if not truncated.any():
        return rewards
    with torch.no_grad():
        values, _ = agent.value.act({"observations": agent._observation_preprocessor(next_observations),
                                     "states": None}, role="value")
        values = agent._value_preprocessor(values, inverse=True)
    return rewards + agent.cfg.discount_factor * values * truncated / agent.cfg.task_reward_scale


def exported_policy(agent: PPO) -> MLPPolicy:
    """The agent's deterministic policy (mean action behind its observation scaler) as a checked ``MLPPolicy``."""
    return from_skrl(agent.policy, agent._observation_preprocessor)


def _agent_state(agent: PPO) -> dict[str, Any]:
    return {name: module.state_dict() for name, module in agent.checkpoint_modules.items() if module is not None} | {
        "scheduler": agent.scheduler.state_dict()}


def _restore_agent(agent: PPO, state: dict[str, Any]) -> None:
    for name, module in agent.checkpoint_modules.items():
        if module is not None:
            module.load_state_dict(state[name])
    agent.scheduler.load_state_dict(state["scheduler"])


def _reset(batch: FishBatch, indices: np.ndarray, rng: np.random.Generator) -> None:
    for index in indices:
        batch.reset_env(int(index), int(rng.integers(batch.n_episodes)))


def train_ppo(batch: FishBatch, total_steps: int, seed: int, run_dir: Path, preset: PPOPreset = PAPER_PPO,
              start_from: Callable[[PPO], None] | None = None, prior: MotionPrior | None = None,
              progress: bool = True, description: str = "PPO") -> tuple[MLPPolicy, int]:
    """Train PPO on ``batch`` for about ``total_steps`` control steps (whole updates of ``n_envs x horizon``),
    resuming from ``run_dir/checkpoint.safetensors`` when it is there; ``start_from(agent)`` initialises a new
    run (e.g. :func:`warm_start`); with a motion ``prior``, AMP. Returns the deterministic policy and the control
    steps trained."""
    if batch.n_envs != preset.n_envs:
        raise ValueError(f"the batch has {batch.n_envs} environments, the preset {preset.n_envs}")
    torch.set_num_threads(1)  # the simulator's threads take the cores
    run_dir.mkdir(parents=True, exist_ok=True)
    checkpoint_path = run_dir / "checkpoint.safetensors"
    steps_per_update = preset.n_envs * preset.horizon
    updates = max(1, math.ceil(total_steps / steps_per_update))
    timesteps = updates * preset.horizon
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    agent = make_agent(batch, preset, prior)
    first_update, elapsed = 0, 0.0
    if checkpoint_path.is_file():
        state = load_checkpoint(checkpoint_path)
        _restore_agent(agent, state["agent"])
        torch.set_rng_state(state["torch_rng"])
        rng.bit_generator.state = state["numpy_rng"]
        first_update, elapsed = state["update"], state["seconds"]
    elif start_from is not None:
        start_from(agent)
    log = TrainingLog(run_dir / "log.csv", keep_rows=first_update)

    _reset(batch, np.arange(batch.n_envs), rng)
    observations = torch.as_tensor(batch.observe())
    history = MotionHistory(batch.n_envs, batch.fish.body_length_m)
    history.restart(np.arange(batch.n_envs), batch.state)
    episode_return, episode_length = np.zeros(batch.n_envs), np.zeros(batch.n_envs, int)
    bar = tqdm(total=updates * steps_per_update, initial=first_update * steps_per_update, unit="step",
               desc=description, disable=not progress, dynamic_ncols=True)
    for update in range(first_update, updates):
        started = time.perf_counter()
        finished_returns, finished_lengths, completions, blowups = [], [], 0, 0
        for step in range(preset.horizon):
            timestep = update * preset.horizon + step
            with torch.no_grad():
                actions, _ = agent.act(observations, None, timestep=timestep, timesteps=timesteps)
            reward, terminated, truncated, blowup, completed = batch.step(actions.numpy().clip(-1.0, 1.0))
            next_observations = torch.as_tensor(batch.observe())
            state = batch.state
            infos = {"amp_obs": history.push(state.curvature, state.position, state.heading)} if prior else {}
            rewards = torch.as_tensor(reward, dtype=torch.float32)[:, None]
            if prior is not None:
                rewards = truncation_bootstrap(agent, rewards, next_observations, torch.as_tensor(truncated)[:, None])
            agent.record_transition(
                observations=observations, states=None, actions=actions, rewards=rewards,
                next_observations=next_observations, next_states=None,
                terminated=torch.as_tensor(terminated)[:, None], truncated=torch.as_tensor(truncated)[:, None],
                infos=infos, timestep=timestep, timesteps=timesteps)
            episode_return += reward
            episode_length += 1
            done = np.flatnonzero(terminated | truncated)
            if len(done):
                finished_returns += episode_return[done].tolist()
                finished_lengths += episode_length[done].tolist()
                completions += int(completed[done].sum())
                blowups += int(blowup[done].sum())
                episode_return[done], episode_length[done] = 0.0, 0
                _reset(batch, done, rng)
                next_observations = torch.as_tensor(batch.observe())
                history.restart(done, batch.state)
            observations = next_observations
            agent.post_interaction(timestep=timestep, timesteps=timesteps)  # updates after the horizon's last step
        seconds = time.perf_counter() - started
        elapsed += seconds
        tracked = agent.tracking_data
        log.append({
            "update": update + 1, "steps": (update + 1) * steps_per_update, "seconds": round(elapsed, 2),
            "steps_per_s": round(steps_per_update / seconds, 1),
            "episodes": len(finished_returns),
            "mean_return": float(np.mean(finished_returns)) if finished_returns else float("nan"),
            "mean_length": float(np.mean(finished_lengths)) if finished_lengths else float("nan"),
            COMPLETION_RATE: completions / len(finished_returns) if finished_returns else float("nan"),
            "blowups": blowups,
            "policy_loss": _last(tracked, "Loss / Policy loss"), "value_loss": _last(tracked, "Loss / Value loss"),
            "entropy_loss": _last(tracked, "Loss / Entropy loss"),
            "learning_rate": _last(tracked, "Learning / Learning rate"),
            "action_std": _last(tracked, "Policy / Standard deviation")})
        tracked.clear()
        bar.update(steps_per_update)
        if (update + 1) % preset.checkpoint_every == 0 or update + 1 == updates:
            save_checkpoint(checkpoint_path, {"agent": _agent_state(agent), "torch_rng": torch.get_rng_state(),
                                              "numpy_rng": rng.bit_generator.state, "update": update + 1,
                                              "seconds": elapsed})
    bar.close()
    return exported_policy(agent), max(first_update, updates) * steps_per_update


def _last(tracked: dict[str, list[float]], key: str) -> float:
    values = tracked.get(key)
    return float(values[-1]) if values else float("nan")
