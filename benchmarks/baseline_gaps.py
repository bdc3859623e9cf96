"""Where a trained Task 1 baseline loses completion: held-out paths, or deterministic actions (docs/baselines.md).

    python benchmarks/baseline_gaps.py baselines/blm_rl [--fish ID ...] [--episodes 20] [--source DATASET]

For each fish's policy file in ``<folder>/fish/``: the completion rate of its roll-outs on
its training episodes and on the benchmark's held-out ones, each with the deterministic
action (what ``v2sf-eval submit`` scores) and with the Gaussian exploration noise the run
ended training with (its log's last ``action_std``), from the same starts. Not a score (the
benchmark's numbers come from ``v2sf-eval submit`` only): it tells whether a missed
completion target comes from generalising to new paths or from a mean action that does
not swim without the noise it was trained with.
"""

from __future__ import annotations

import argparse
import csv
import statistics
from pathlib import Path

import numpy as np
import torch

from v2sf_data.episodes import BENCHMARK_POOL, TRAINING_POOL
from v2sf_eval.policy import Policy, load
from v2sf_sim.envs.batch import FishBatch

TASK = "trajectory_following"
N_ENVS = 16


def completion(policy: Policy, fish_id: str, pool: str, noise_std: float, episodes: int, source: str | None,
               seed: int = 0) -> float:
    """Completion rate of ``episodes`` roll-outs (evenly spread over the pool) with actions + N(0, noise_std)."""
    actor = policy.actors[fish_id]
    rng = np.random.default_rng(seed)
    batch = FishBatch(TASK, fish_id=fish_id, action_space=policy.action_space, source=source, n_envs=N_ENVS,
                      threads=1, episodes=pool)
    try:
        chosen = np.unique(np.linspace(0, batch.n_episodes - 1, min(episodes, batch.n_episodes)).round().astype(int))
        completed = []
        for first in range(0, len(chosen), N_ENVS):
            group = chosen[first:first + N_ENVS]
            for index in range(N_ENVS):
                batch.reset_env(index, int(group[index % len(group)]))
            running = np.arange(N_ENVS) < len(group)
            finished = np.zeros(N_ENVS, bool)
            while running.any():
                action = actor.act(batch.observe(), batch.controller.action_size)
                action = np.clip(action + noise_std * rng.standard_normal(action.shape), -1.0, 1.0)
                _, terminated, truncated, _, done_ok = batch.step(action, running)
                finished |= done_ok & running
                running &= ~(terminated | truncated)
            completed += finished[:len(group)].tolist()
        return float(np.mean(completed))
    finally:
        batch.close()


def final_action_std(run_dir: Path) -> float:
    with open(run_dir / "log.csv", newline="") as log:
        return float(list(csv.DictReader(log))[-1]["action_std"])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder", type=Path, help="a method's folder of the sweep (baselines/<method>)")
    parser.add_argument("--fish", nargs="+", metavar="ID", help="only these fish (default: every fish file)")
    parser.add_argument("--episodes", type=int, default=20, help="roll-outs per pool and fish (default: 20)")
    parser.add_argument("--source", help="dataset folder or hub id (default: the embedded synthetic set)")
    args = parser.parse_args()
    torch.set_num_threads(1)
    files = sorted((args.folder / "fish").glob("*.safetensors"))
    files = [path for path in files if args.fish is None or path.stem in args.fish]
    if not files:
        parser.error(f"no fish policy files in {args.folder / 'fish'}")
    columns = [(pool, noisy) for pool in (TRAINING_POOL, BENCHMARK_POOL) for noisy in (False, True)]
    print(f"{args.folder.name}: completion rate, {args.episodes} roll-outs per cell")
    print("| fish | noise std | " + " | ".join(f"{pool}, {'noisy' if noisy else 'deterministic'}"
                                              for pool, noisy in columns) + " |")
    print("|---|---:|" + "---:|" * len(columns))
    table = []
    for path in files:
        std = final_action_std(path.with_suffix(".run"))
        policy = load(path)
        row = [completion(policy, path.stem, pool, std if noisy else 0.0, args.episodes, args.source)
               for pool, noisy in columns]
        table.append(row)
        print(f"| {path.stem} | {std:.2f} | " + " | ".join(f"{value:.2f}" for value in row) + " |", flush=True)
    print("| median | | " + " | ".join(f"{statistics.median(column):.2f}" for column in zip(*table)) + " |")


if __name__ == "__main__":
    main()
