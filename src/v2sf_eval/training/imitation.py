"""Behaviour cloning in plain torch: ``blm_il``, the fish's real 30 Hz BLM coefficient sequence cloned.

The method, top to bottom (:func:`train_blm_il`):

1. **Expert labels.** The fish's real coefficients ``a_t = blm.encode(kappa_t)`` at its clean
   30 Hz frames; the ``blm`` action that moves ``a_t`` to ``a_{t+1}`` under the controller's
   update ``a_{t+1} = clip(a_t + a_hat delta_a_max, -a_max, a_max)`` is
   ``a_hat_t = clip((a_{t+1} - a_t) / delta_a_max, -1, 1)`` (:func:`blm_actions`), defined
   where frames ``t`` and ``t + 1`` are both clean.
2. **Observations as the environment gives them.** The ``blm`` batch starts at each training
   start and replays the labelled actions (teacher forcing), recording ``observe()`` before
   each step (:func:`replay`); a replay stops at the first transition without a label, at a
   blow-up or at the episode's end. The observation a policy will see at evaluation is the
   simulator's, not the video's, so this is the only way to give the cloned network the
   inputs it will act on (the video has no hinge angles or controller state).
3. **Regression.** ``mean_network(obs, action)`` (the paper's [128, 64] ELU MLP) on
   observations normalised as the exported policy normalises them, MSE, Adam, mini-batches,
   early stopping on the latest frames of the training segment's labels (patience 10, the paper's),
   the best validation epoch's weights kept (:func:`fit`).

Training starts are never the benchmark windows: the batch's ``episodes="training"`` starts
(:func:`v2sf_data.episodes.training_starts`), or frames the caller passes as ``starts``.

A run with ``checkpoint=path`` saves everything after every epoch (:class:`TrainingRun`): the
collected data, the network, the optimiser, the best weights so far, the patience counter, the
epoch and the shuffling generator's state; called again with the same path it continues and
ends with the same weights as a run that was never stopped.
"""

from __future__ import annotations

import copy
import json
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn
from tqdm import tqdm

from v2sf_data.blm import BLM, POOLED_BASIS
from v2sf_data.contracts import EPISODE_FRAMES
from v2sf_data.episodes import TRAINING_POOL
from v2sf_eval.policy import MLPPolicy
from v2sf_eval.training.checkpoints import load_checkpoint, save_checkpoint
from v2sf_eval.training.networks import HIDDEN_LAYERS, OBSERVATION_CLIP, mean_network, to_policy_network
from v2sf_sim.envs.batch import FishBatch
from v2sf_sim.hydrodynamics import DEFAULT_HYDRODYNAMICS, hydrodynamics_label

BLM_IL = "blm_il"


@dataclass(frozen=True)
class ImitationPreset:
    """How a network is cloned (the paper's choices where it states them)."""

    learning_rate: float = 1e-3
    """Adam's step size."""
    batch_size: int = 256
    """Samples (control steps) per gradient step."""
    max_epochs: int = 300
    """Passes over the training samples at most."""
    patience: int = 10
    """Stop after this many epochs without a lower validation loss (the paper's early stopping)."""
    validation_fraction: float = 0.2
    """Fraction held out for early stopping: of the labelled real frames (the latest ones, a block in time:
    neighbouring 30 Hz frames are nearly equal) when cloning; of the random episodes for BCO's inverse model."""
    min_std: float = 1e-2
    """Observations spread less than this in the training data (in their own unit) are scaled by it instead, so
    a value constant in training cannot become huge at evaluation."""
    n_envs: int = 32
    """Environments stepped together while replaying."""


PAPER_IMITATION = ImitationPreset()


@dataclass
class ClonedPolicy:
    """A cloned network and what it acts on: ``network(clip((x - observation_mean) / observation_std, +-5))``."""

    network: nn.Sequential
    """``mean_network(observation_size, action_size)``: normalised observation -> action in [-1, 1]."""
    observation_mean: np.ndarray
    """(observation_size,) in the observation's own units."""
    observation_std: np.ndarray
    """(observation_size,)"""
    action_space: str
    observation_spec: dict[str, Any]
    """The batch's ``observation_spec`` (what the policy file records per network)."""
    fish_id: str
    task: str
    method: str
    seed: int
    log: list[dict[str, Any]] = field(default_factory=list)
    """One row per epoch: stage, epoch, train_loss, validation_loss (MSE), samples, seconds (since the stage began)."""
    notes: list[str] = field(default_factory=list)
    """What a user of the policy should know (e.g. a species-pooled BLM)."""
    interaction_steps: int = 0
    """Control steps of random interaction behind the labels (``bco``'s inverse model; 0 for ``blm_il``)."""
    replay_steps: int = 0
    """Control steps replayed by teacher forcing: the cloned samples (training and validation)."""

    def policy_network(self) -> MLPPolicy:
        """The network as a policy file's ``MLPPolicy`` (normaliser included), for :func:`v2sf_eval.policy.save`."""
        return to_policy_network(self.network, self.observation_mean, self.observation_std)


# -- 1. expert labels ----------------------------------------------------------------------

def blm_actions(coefficients: np.ndarray, blm: BLM) -> np.ndarray:
    """(T - 1, k) the ``blm`` actions ``clip((a_{t+1} - a_t) / delta_a_max, -1, 1)`` between consecutive rows of
    ``coefficients (T, k)`` (NaN where either row is NaN).

    Stepped through :meth:`BLM.step` from ``a_0`` they reproduce the sequence wherever it stays within the
    bounds (``|a| <= a_max``, ``|a_{t+1} - a_t| <= delta_a_max``); elsewhere each step is the closest the
    controller can get."""
    coefficients = np.asarray(coefficients, dtype=float)
    if coefficients.ndim != 2 or coefficients.shape[1] != blm.n_modes:
        raise ValueError(f"coefficients must be (T, {blm.n_modes}), got shape {coefficients.shape}")
    return np.clip(np.diff(coefficients, axis=0) / np.maximum(blm.delta_a_max, 1e-12), -1.0, 1.0)


def fish_blm_actions(batch: FishBatch) -> np.ndarray:
    """(T - 1, k) the labels of every transition of the batch's fish (NaN unless frames t and t + 1 are clean)."""
    twin, blm = batch.twin, batch.blm
    coefficients = np.full((len(twin.clean), blm.n_modes), np.nan)
    coefficients[twin.clean] = blm.encode(twin.curvature[twin.clean])
    return blm_actions(coefficients, blm)


# -- 2. observations by teacher forcing ----------------------------------------------------

def labelled_run(labels: np.ndarray, start: int, limit: int) -> int:
    """How many consecutive transitions from frame ``start`` have a label (finite rows of ``labels (T - 1, k)``),
    at most ``limit``."""
    finite = np.isfinite(labels[start:start + limit]).all(axis=1)
    return int(np.argmin(finite)) if not finite.all() else len(finite)


def replay(batch: FishBatch, episodes: Sequence[int], actions: Sequence[np.ndarray]) -> list[np.ndarray]:
    """Teacher forcing: environment ``i`` starts on ``episodes[i]`` of the batch and steps ``actions[i] (L_i, k)``
    in order; returns each one's observations before each step, ``(L'_i, obs)`` float32, ``L'_i <= L_i`` where
    it blew up or ended first. Episodes run ``batch.n_envs`` at a time."""
    observations: list[np.ndarray] = []
    for first in range(0, len(episodes), batch.n_envs):
        chunk = list(range(first, min(first + batch.n_envs, len(episodes))))
        for index, item in enumerate(chunk):
            batch.reset_env(index, int(episodes[item]))
        lengths = np.zeros(batch.n_envs, int)
        lengths[:len(chunk)] = [len(actions[item]) for item in chunk]
        recorded = np.zeros((batch.n_envs, max(lengths.max(), 1), batch.observation_space.shape[0]), np.float32)
        done = np.zeros(batch.n_envs, int)
        active = lengths > 0
        step = 0
        while active.any():
            recorded[:, step] = batch.observe()
            action = np.zeros((batch.n_envs, batch.controller.action_size))
            for index in np.flatnonzero(active):
                action[index] = actions[chunk[index]][step]
            _, terminated, truncated, _, _ = batch.step(action, active)
            step += 1
            done[active] = step
            active &= ~(terminated | truncated) & (step < lengths)
        observations += [recorded[index, :done[index]] for index in range(len(chunk))]
    return observations


def replay_limit(batch: FishBatch) -> int:
    """Control steps a start is replayed at most: one episode's transitions, within the batch's time limit."""
    return min(EPISODE_FRAMES - 1, batch.timeout_steps)


def replay_dataset(batch: FishBatch, labels: np.ndarray, limit: int) -> dict[str, torch.Tensor]:
    """Every labelled control step replayed from the batch's episode starts (``labels (T - 1, k)`` per transition of
    the fish, NaN where there is none; at most ``limit`` steps per start): ``observations (n, obs)``, ``actions
    (n, k)``, ``episode (n,)`` (the start's episode index) and ``frame (n,)`` (the real frame whose transition
    labels the step). Starts without a labelled first transition are skipped."""
    episodes, actions = [], []
    for episode, start in enumerate(batch.episode_starts):
        length = labelled_run(labels, int(start), limit)
        if length:
            episodes.append(episode)
            actions.append(labels[int(start):int(start) + length])
    if not episodes:
        raise ValueError(f"{batch.twin.fish_id}: no training start has a labelled first transition "
                         f"(clean frames t and t + 1); check its clean flags or pass other starts")
    observations = replay(batch, episodes, actions)
    rows = [len(o) for o in observations]
    frames = [int(batch.episode_starts[episode]) + np.arange(n) for episode, n in zip(episodes, rows)]
    return {"observations": torch.as_tensor(np.concatenate(observations)),
            "actions": torch.as_tensor(np.concatenate([a[:n] for a, n in zip(actions, rows)]), dtype=torch.float32),
            "episode": torch.as_tensor(np.repeat(episodes, rows), dtype=torch.int64),
            "frame": torch.as_tensor(np.concatenate(frames), dtype=torch.int64)}


# -- 3. regression with early stopping, resumable ------------------------------------------

class TrainingRun:
    """One run's state, written to ``checkpoint`` (None: kept in memory) whenever a stage makes progress.

    ``identity`` (JSON values: method, fish, task, seed, preset, ...) must match a checkpoint found at the path,
    so a checkpoint never continues a different run."""

    def __init__(self, checkpoint: str | os.PathLike | None, identity: dict[str, Any]) -> None:
        self.path = None if checkpoint is None else Path(checkpoint)
        identity = json.loads(json.dumps(identity))
        self.state: dict[str, Any] = {"identity": identity, "stages": {}}
        if self.path is not None and self.path.is_file():
            state = load_checkpoint(self.path)
            if state.get("identity") != identity:
                found = state.get("identity", {})
                differ = sorted(key for key in set(identity) | set(found) if identity.get(key) != found.get(key))
                raise ValueError(f"{self.path} is a checkpoint of another run (differs in {', '.join(differ)}); "
                                 f"delete it or pass another checkpoint path")
            self.state = state

    @property
    def stages(self) -> dict[str, Any]:
        return self.state["stages"]

    def save(self) -> None:
        if self.path is not None:
            save_checkpoint(self.path, self.state)

    def once(self, stage: str, compute: Callable[[], dict[str, Any]]) -> dict[str, Any]:
        """The stage's stored result, else ``compute()`` stored (and saved) as it."""
        if stage not in self.stages:
            self.stages[stage] = compute()
            self.save()
        return self.stages[stage]


def normaliser(observations: torch.Tensor, min_std: float) -> tuple[np.ndarray, np.ndarray]:
    """Mean and std ``(obs,)`` (float64) of ``observations (n, obs)``, the std floored at ``min_std``."""
    values = observations.double().numpy()
    return values.mean(axis=0), np.maximum(values.std(axis=0), min_std)


def normalised(observations: torch.Tensor, mean: np.ndarray, std: np.ndarray) -> torch.Tensor:
    """``clip((x - mean) / std, +-5)`` in float64, then float32: exactly what the exported ``MLPPolicy`` feeds its
    network."""
    scaled = (observations.double() - torch.as_tensor(mean)) / torch.as_tensor(std)
    return scaled.clamp(-OBSERVATION_CLIP, OBSERVATION_CLIP).float()


def split_episodes(episode: torch.Tensor, fraction: float, rng: np.random.Generator) -> torch.Tensor:
    """(n,) bool: the rows of whole episodes (``episode (n,)`` ids) held out for validation, about ``fraction`` of
    the episodes and at least one; one episode alone is split in time (its last ``fraction`` of rows). For
    episodes that share nothing (independent random interaction)."""
    ids = np.unique(episode.numpy())
    if len(ids) == 1:
        rows = np.arange(len(episode))
        return torch.as_tensor(rows >= round(len(rows) * (1 - fraction)))
    held = rng.choice(ids, size=min(max(1, round(fraction * len(ids))), len(ids) - 1), replace=False)
    return torch.as_tensor(np.isin(episode.numpy(), held))


def split_frames(frame: torch.Tensor, fraction: float) -> torch.Tensor:
    """(n,) bool: the rows whose label comes from the latest ``fraction`` of the distinct real frames ``frame (n,)``
    (at least one frame, never all): a block split in time, so no validation label is also a training label.
    Replays from different starts overlap (a training start is any valid frame), so splitting by start would
    validate on frames the network trained on."""
    frames = np.unique(frame.numpy())
    if len(frames) < 2:
        raise ValueError(f"cannot hold out frames for validation: the replays label {len(frames)} distinct frame(s)")
    held = min(max(1, round(fraction * len(frames))), len(frames) - 1)
    return frame >= int(frames[-held])


def fit(run: TrainingRun, stage: str, network: nn.Module, inputs: torch.Tensor, targets: torch.Tensor,
        validation: torch.Tensor, preset: ImitationPreset, seed: int, progress: bool = True,
        on_epoch: Callable[[dict[str, Any]], None] | None = None) -> list[dict[str, Any]]:
    """Regress ``targets (n, k)`` on normalised ``inputs (n, i)`` with ``network`` (MSE, Adam), early-stopped on the
    ``validation (n,)`` rows; leaves the best validation epoch's weights in ``network`` and returns the log.

    Saves the run after every epoch under ``stage`` and continues a stage found there; ``on_epoch(row)`` is
    called after each save (a test's way to stop a run mid-way)."""
    state = run.stages.get(stage)
    optimiser = torch.optim.Adam(network.parameters(), lr=preset.learning_rate)
    generator = torch.Generator().manual_seed(seed)
    if state is None:
        state = {"epoch": 0, "best_loss": float("inf"), "bad_epochs": 0, "done": False, "log": [], "seconds": 0.0,
                 "best": copy.deepcopy(network.state_dict())}
    else:
        network.load_state_dict(state["network"])
        optimiser.load_state_dict(state["optimiser"])
        generator.set_state(state["generator"])
    train_rows, validation_rows = torch.nonzero(~validation).flatten(), torch.nonzero(validation).flatten()
    loss_of = nn.MSELoss()
    began = time.perf_counter() - state["seconds"]
    bar = tqdm(total=preset.max_epochs, initial=state["epoch"], desc=f"{run.state['identity'].get('method')} {stage}",
               unit="epoch", disable=not progress, leave=False)
    while not state["done"]:
        network.train()
        total = 0.0
        for rows in train_rows[torch.randperm(len(train_rows), generator=generator)].split(preset.batch_size):
            loss = loss_of(network(inputs[rows]), targets[rows])
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            total += loss.item() * len(rows)
        network.eval()
        with torch.no_grad():
            validation_loss = float(loss_of(network(inputs[validation_rows]), targets[validation_rows]))
        state["epoch"] += 1
        if validation_loss < state["best_loss"]:
            state["best_loss"], state["bad_epochs"] = validation_loss, 0
            state["best"] = copy.deepcopy(network.state_dict())
        else:
            state["bad_epochs"] += 1
        state["done"] = state["bad_epochs"] >= preset.patience or state["epoch"] >= preset.max_epochs
        state["seconds"] = time.perf_counter() - began
        row = {"stage": stage, "epoch": state["epoch"], "train_loss": total / max(len(train_rows), 1),
               "validation_loss": validation_loss, "samples": len(train_rows), "seconds": state["seconds"]}
        state["log"].append(row)
        state.update(network=network.state_dict(), optimiser=optimiser.state_dict(), generator=generator.get_state())
        run.stages[stage] = state
        run.save()
        bar.update(1)
        bar.set_postfix(validation=f"{validation_loss:.4f}")
        if on_epoch is not None:
            on_epoch(row)
    bar.close()
    network.load_state_dict(state["best"])
    return list(state["log"])


def seeded_network(input_size: int, output_size: int, seed: int,
                   hidden: Sequence[int] = HIDDEN_LAYERS) -> nn.Sequential:
    """A fresh ``mean_network`` initialised from ``seed`` (the global torch generator is left as it was)."""
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        return mean_network(input_size, output_size, hidden)


def clone(run: TrainingRun, data: dict[str, torch.Tensor], preset: ImitationPreset, seed: int, progress: bool,
          on_epoch: Callable[[dict[str, Any]], None] | None = None, stage: str = "clone"
          ) -> tuple[nn.Sequential, np.ndarray, np.ndarray, list[dict[str, Any]]]:
    """Behaviour cloning of ``data`` (``observations``, ``actions``, ``frame``, as :func:`replay_dataset` makes),
    early-stopped on the latest frames' labels (:func:`split_frames`): the network, the observation mean and std,
    and the log."""
    observations, actions = data["observations"], data["actions"]
    validation = split_frames(data["frame"], preset.validation_fraction)
    mean, std = normaliser(observations[~validation], preset.min_std)
    network = seeded_network(observations.shape[1], actions.shape[1], seed)
    log = fit(run, stage, network, normalised(observations, mean, std), actions, validation, preset, seed, progress,
              on_epoch)
    return network, mean, std, log


def blm_notes(blm: BLM) -> list[str]:
    """What a policy acting on this BLM should say about it."""
    if blm.basis_source == POOLED_BASIS:
        return [f"BLM is the species-pooled fallback (the fish has {blm.n_clean} clean frames, fewer than an own "
                "basis needs)"]
    return []


def training_batch(task: str, fish_id: str, action_space: str, source: str | os.PathLike | None, hydrodynamics: str,
                   n_envs: int, starts: Sequence[int] | None) -> FishBatch:
    """A batch whose episodes are the fish's training starts (``episodes="training"``: wholly in the training
    segment of its recording, never touching a benchmark window), or the frames ``starts`` when given."""
    if starts is None:
        return FishBatch(task, fish_id, action_space, source, hydrodynamics, n_envs=n_envs, threads=1,
                         episodes=TRAINING_POOL)
    batch = FishBatch(task, fish_id, action_space, source, hydrodynamics, n_envs=n_envs, threads=1)
    batch.episode_starts = np.asarray(starts, dtype=np.int64)
    return batch


def run_identity(method: str, fish_id: str, task: str, seed: int, source: str | os.PathLike | None,
                 hydrodynamics: str, starts: Sequence[int] | None, **presets: object) -> dict[str, Any]:
    """What a checkpoint must match to be continued."""
    return {"method": method, "fish_id": fish_id, "task": task, "seed": int(seed),
            "source": None if source is None else str(source), "hydrodynamics": hydrodynamics_label(hydrodynamics),
            "starts": None if starts is None else [int(s) for s in starts],
            **{name: asdict(preset) for name, preset in presets.items()}}


def train_blm_il(fish_id: str, task: str, *, source: str | os.PathLike | None = None,
                 hydrodynamics: str = DEFAULT_HYDRODYNAMICS, seed: int = 0,
                 checkpoint: str | os.PathLike | None = None, preset: ImitationPreset = PAPER_IMITATION,
                 progress: bool = True, starts: Sequence[int] | None = None,
                 on_epoch: Callable[[dict[str, Any]], None] | None = None) -> ClonedPolicy:
    """``blm_il``: clone the fish's real 30 Hz BLM coefficient sequence into a ``blm`` policy of ``task`` (module
    docstring); ``starts``: training start frames instead of the batch's training episodes."""
    torch.set_num_threads(1)
    run = TrainingRun(checkpoint, run_identity(BLM_IL, fish_id, task, seed, source, hydrodynamics, starts,
                                               preset=preset))
    batch = training_batch(task, fish_id, "blm", source, hydrodynamics, preset.n_envs, starts)
    try:
        data = run.once("data", lambda: replay_dataset(batch, fish_blm_actions(batch), replay_limit(batch)))
        network, mean, std, log = clone(run, data, preset, seed, progress, on_epoch)
        return ClonedPolicy(network, mean, std, "blm", batch.observation_spec, fish_id, task, BLM_IL, seed, log,
                            blm_notes(batch.blm), replay_steps=len(data["actions"]))
    finally:
        batch.close()
