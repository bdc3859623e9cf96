"""BCO in plain torch: an inverse-dynamics model from the fish's own random interaction, then behaviour cloning of
the real fish's motion labelled by it, in the ``joint`` action space (the yaw hinges).

The method, top to bottom (:func:`train_bco`):

1. **Random interaction.** The fish's own twin swims from its training starts under random
   ``joint`` actions: per hinge an AR(1) process (correlation ``action_correlation`` per 30 Hz
   step, stationary std ``action_std``, clipped to [-1, 1]), so targets move at speeds the PD
   drives can follow, rather than white noise the body filters away (:func:`random_interaction`).
2. **Inverse dynamics** ``(s_t, s_{t+1}) -> a_t`` on a state both the simulator and the video
   give (:func:`motion_states`): the 20-station curvature kappa*BL, the body-frame velocity
   (forward, left; BL/s) and the yaw rate (rad/s), the last two by finite differences of the
   centre and heading over the step that ends at ``t`` (the same estimator on both sides: the
   simulator's centre of mass and midline heading, the video's body-area centroid and midline
   heading). An MLP (``inverse_hidden``, ELU), MSE, Adam, early stopping as in cloning.
3. **Pseudo-labels.** The model labels every real transition of the fish whose frames ``t - 1``,
   ``t`` and ``t + 1`` are clean and measured (:func:`pseudo_actions`), clipped to [-1, 1].
4. **Behaviour cloning** observation -> pseudo-action, observations by replaying the pseudo-labels
   from the training starts in the ``joint`` batch (teacher forcing), exactly as ``blm_il``
   (:mod:`v2sf_eval.training.imitation`); the network is ``mean_network(obs, n_lateral)``, so
   ``bco_rl`` can start PPO from it.

Checkpoints and determinism as in :mod:`~v2sf_eval.training.imitation`: the interaction data,
the inverse model's fit, the pseudo-labelled data and the clone's fit are stages of one
checkpoint file.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from v2sf_data.contracts import EPISODE_FRAMES, N_STATIONS
from v2sf_eval.training.imitation import (PAPER_IMITATION, ClonedPolicy, ImitationPreset, TrainingRun, blm_notes,
                                          clone, fit, normalised, normaliser, replay_dataset, replay_limit,
                                          run_identity, seeded_network, split_episodes, training_batch)
from v2sf_eval.training.motion_prior import body_motion
from v2sf_sim.envs.batch import FishBatch
from v2sf_sim.hydrodynamics import DEFAULT_HYDRODYNAMICS

BCO = "bco"
STATE_SIZE = N_STATIONS + 3
"""A motion state: 20 curvature values, forward and left velocity (BL/s), yaw rate (rad/s)."""


@dataclass(frozen=True)
class BCOPreset:
    """BCO's random interaction and inverse model; the two regressions' settings."""

    interaction_steps: int = 24_000
    """Control steps (30 Hz) of random interaction, over all environments (800 s of swimming)."""
    episode_steps: int = EPISODE_FRAMES
    """A random episode restarts from another training start after this many steps (5 s)."""
    action_correlation: float = 0.9
    """Correlation of a hinge's random target with its previous one (per 30 Hz step; 0: white noise)."""
    action_std: float = 0.4
    """Stationary standard deviation of the random targets (fraction of the +-45 deg range) before clipping."""
    inverse_hidden: tuple[int, ...] = (256, 256)
    """Hidden widths of the inverse-dynamics MLP (ELU)."""
    inverse: ImitationPreset = PAPER_IMITATION
    """How the inverse model is fitted."""
    clone: ImitationPreset = PAPER_IMITATION
    """How the policy is cloned."""


PAPER_BCO = BCOPreset()


# -- the state both sides give -------------------------------------------------------------

def motion_states(curvature: np.ndarray, xy_m: np.ndarray, heading_rad: np.ndarray, body_length_m: float) -> np.ndarray:
    """(T, 23) motion states of a 30 Hz sequence: ``curvature (T, 20)`` kappa*BL, then the velocity over the step
    ending at each frame in that frame's heading frame (forward, left; BL/s, from ``xy_m (T, 2)`` m) and the yaw rate
    (rad/s, from ``heading_rad (T,)``); row 0 has no previous frame and is NaN, as is any row touching a NaN."""
    curvature, xy_m = np.asarray(curvature, float), np.asarray(xy_m, float)
    heading_rad = np.asarray(heading_rad, float)
    if curvature.shape != (len(xy_m), N_STATIONS) or xy_m.shape != (len(xy_m), 2) or heading_rad.shape != (len(xy_m),):
        raise ValueError(f"need curvature (T, {N_STATIONS}), xy_m (T, 2) and heading_rad (T,), got "
                         f"{curvature.shape}, {xy_m.shape} and {heading_rad.shape}")
    states = np.full((len(xy_m), STATE_SIZE), np.nan)
    states[:, :N_STATIONS] = curvature
    if len(xy_m) > 1:
        states[1:, N_STATIONS:N_STATIONS + 2], states[1:, -1] = body_motion(xy_m, heading_rad, body_length_m)
    states[0] = np.nan
    states[~np.isfinite(states).all(axis=1)] = np.nan
    return states


def transition_inputs(states: np.ndarray) -> np.ndarray:
    """(T - 1, 46) the inverse model's inputs ``[s_t, s_{t+1}]`` of consecutive rows of ``states (T, 23)``."""
    return np.concatenate([states[:-1], states[1:]], axis=1)


# -- 1. random interaction -----------------------------------------------------------------

def random_interaction(batch: FishBatch, preset: BCOPreset, rng: np.random.Generator,
                       progress: bool = True) -> dict[str, torch.Tensor]:
    """The twin's random interaction in the batch's ``joint`` action space (module docstring, step 1):
    ``inputs (n, 46)`` transitions, ``actions (n, k)`` the action of each, ``episode (n,)`` which random episode."""
    k, rho = batch.controller.action_size, preset.action_correlation
    innovation = preset.action_std * np.sqrt(1 - rho**2)
    inputs, actions, episodes = [], [], []
    episode, steps = 0, 0
    bar = tqdm(total=preset.interaction_steps, desc="bco interaction", unit="step", disable=not progress, leave=False)
    while steps < preset.interaction_steps:
        n = batch.n_envs
        for index in range(n):
            batch.reset_env(index, int(rng.integers(batch.n_episodes)))
        length = preset.episode_steps
        curvature = np.full((n, length + 1, N_STATIONS), np.nan)
        position, heading = np.full((n, length + 1, 2), np.nan), np.full((n, length + 1), np.nan)
        taken = np.zeros((n, length, k))
        action = np.clip(rng.normal(0.0, preset.action_std, (n, k)), -1, 1)
        active = np.ones(n, bool)
        record = _recorder(batch, curvature, position, heading)
        record(active, 0)
        for step in range(length):
            if not active.any():
                break
            action = np.clip(rho * action + rng.normal(0.0, innovation, (n, k)), -1, 1)
            taken[:, step] = action
            _, terminated, truncated, blowup, _ = batch.step(action, active)
            record(active, step + 1)  # the state each stepped body reached, the last one of an ending episode too
            curvature[blowup, step + 1] = np.nan  # a blown-up body's state is its last finite one: not a transition
            active &= ~(terminated | truncated)
        for index in range(n):
            transitions = transition_inputs(motion_states(curvature[index], position[index], heading[index],
                                                          batch.fish.body_length_m))
            valid = np.isfinite(transitions).all(axis=1)
            inputs.append(transitions[valid])
            actions.append(taken[index][valid])
            episodes.append(np.full(int(valid.sum()), episode))
            episode += 1
            steps += int(valid.sum())
        bar.update(min(bar.total - bar.n, steps - bar.n))
    bar.close()
    budget = preset.interaction_steps  # the last round's surplus is dropped: exactly the preset's transitions
    return {"inputs": torch.as_tensor(np.concatenate(inputs)[:budget], dtype=torch.float32),
            "actions": torch.as_tensor(np.concatenate(actions)[:budget], dtype=torch.float32),
            "episode": torch.as_tensor(np.concatenate(episodes)[:budget], dtype=torch.int64)}


def _recorder(batch: FishBatch, curvature: np.ndarray, position: np.ndarray,
              heading: np.ndarray) -> Callable[[np.ndarray, int], None]:
    """Writes the batch's state now into frame ``step`` of the environments ``which`` (a mask)."""
    def record(which: np.ndarray, step: int) -> None:
        state = batch.state
        curvature[which, step] = state.curvature[which]
        position[which, step], heading[which, step] = state.position[which], state.heading[which]
    return record


# -- 2. the inverse model ------------------------------------------------------------------

@dataclass
class InverseModel:
    """``(s_t, s_{t+1}) -> a_t``: ``network`` on inputs normalised by ``mean``, ``std`` (46,)."""

    network: torch.nn.Sequential
    mean: np.ndarray
    std: np.ndarray
    log: list[dict[str, Any]] = field(default_factory=list)
    constant_loss: float = float("nan")
    """Validation MSE of predicting the training actions' mean: what the model must beat."""

    @torch.no_grad()
    def __call__(self, inputs: np.ndarray) -> np.ndarray:
        """(n, k) actions in [-1, 1] for transitions ``inputs (n, 46)``."""
        tensor = normalised(torch.as_tensor(np.asarray(inputs, float)), self.mean, self.std)
        return self.network(tensor).clamp(-1.0, 1.0).double().numpy()


def fit_inverse_model(run: TrainingRun, data: dict[str, torch.Tensor], preset: BCOPreset, seed: int,
                      progress: bool = True, on_epoch: Callable[[dict[str, Any]], None] | None = None) -> InverseModel:
    """The inverse model fitted to random interaction ``data`` (:func:`random_interaction`), early-stopped on held-out
    random episodes."""
    inputs, actions = data["inputs"], data["actions"]
    validation = split_episodes(data["episode"], preset.inverse.validation_fraction, np.random.default_rng([seed, 2]))
    mean, std = normaliser(inputs[~validation], preset.inverse.min_std)
    network = seeded_network(inputs.shape[1], actions.shape[1], seed + 1, preset.inverse_hidden)
    log = fit(run, "inverse", network, normalised(inputs, mean, std), actions, validation, preset.inverse, seed,
              progress, on_epoch)
    constant = float(((actions[validation] - actions[~validation].mean(dim=0)) ** 2).mean())
    return InverseModel(network, mean, std, log, constant)


# -- 3. pseudo-labels ----------------------------------------------------------------------

def pseudo_actions(batch: FishBatch, model: InverseModel) -> np.ndarray:
    """(T - 1, k) the model's action for each real transition of the batch's fish (NaN where frames ``t - 1``,
    ``t``, ``t + 1`` are not all clean and measured)."""
    twin = batch.twin
    curvature = np.where(twin.clean[:, None], twin.curvature, np.nan)
    transitions = transition_inputs(motion_states(curvature, twin.xy_m, twin.heading_rad, twin.body_length_m))
    labels = np.full((len(transitions), batch.controller.action_size), np.nan)
    valid = np.isfinite(transitions).all(axis=1)
    if valid.any():
        labels[valid] = model(transitions[valid])
    return labels


# -- the method ----------------------------------------------------------------------------

def train_bco(fish_id: str, task: str, *, source: str | os.PathLike | None = None,
              hydrodynamics: str = DEFAULT_HYDRODYNAMICS, seed: int = 0, checkpoint: str | os.PathLike | None = None,
              preset: BCOPreset = PAPER_BCO, progress: bool = True, starts: Sequence[int] | None = None,
              on_epoch: Callable[[dict[str, Any]], None] | None = None) -> ClonedPolicy:
    """``bco``: a ``joint`` (lateral) policy of ``task`` cloned from the fish's real motion pseudo-labelled by an
    inverse model of its own twin (module docstring); ``starts``: training start frames instead of the batch's
    training episodes."""
    torch.set_num_threads(1)
    run = TrainingRun(checkpoint, run_identity(BCO, fish_id, task, seed, source, hydrodynamics, starts, preset=preset))
    batch = training_batch(task, fish_id, "joint", source, hydrodynamics, preset.clone.n_envs, starts)
    try:
        interaction = run.once("interaction", lambda: random_interaction(
            batch, preset, np.random.default_rng([seed, 0]), progress))
        model = fit_inverse_model(run, interaction, preset, seed, progress, on_epoch)
        data = run.once("data", lambda: replay_dataset(batch, pseudo_actions(batch, model), replay_limit(batch)))
        network, mean, std, log = clone(run, data, preset.clone, seed, progress, on_epoch)
        best_inverse = min(row["validation_loss"] for row in model.log)
        notes = [f"inverse model validation MSE {best_inverse:.4f} (constant predictor {model.constant_loss:.4f}) "
                 f"on {len(interaction['actions'])} random transitions", *blm_notes(batch.blm)]
        return ClonedPolicy(network, mean, std, "joint", batch.observation_spec, fish_id, task, BCO, seed,
                            model.log + log, notes, interaction_steps=len(interaction["actions"]),
                            replay_steps=len(data["actions"]))
    finally:
        batch.close()
