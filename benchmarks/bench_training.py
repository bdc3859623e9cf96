"""Training throughput of every PPO baseline, measured in one run (docs/baselines.md).

    python benchmarks/bench_training.py --source data/dataset [--fish bluegill_001] [--updates 4]

Control steps per second of each method's PPO (16 environments x 256 steps per update, the
paper's settings, learning included), of stepping the same batch alone with random
actions, and their ratio; and the paper's ~440 control steps/s on two GPUs for scale.
The first update of each run is left out (it includes the set-up).
"""

from __future__ import annotations

import argparse
import csv
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from loaders import list_fish
from v2sf_data.contracts import TRAJECTORY_FOLLOWING
from v2sf_eval.training.methods import METHODS, TrainingRequest, motion_prior, request_batch
from v2sf_eval.training.ppo import PAPER_PPO, train_ppo
from v2sf_sim.envs.batch import FishBatch

PAPER_STEPS_PER_S = 440
WARM_UP_STEPS = 32


def stepping_rate(batch: FishBatch, steps: int) -> float:
    """Control steps/s of the batch stepped alone with uniform random actions (after a warm-up)."""
    rng = np.random.default_rng(0)
    for index in range(batch.n_envs):
        batch.reset_env(index, index % batch.n_episodes)
    for _ in range(WARM_UP_STEPS):  # the first steps compile and fill caches
        batch.step(rng.uniform(-1, 1, (batch.n_envs, batch.controller.action_size)))
    start = time.perf_counter()
    for _ in range(steps):
        _, terminated, truncated, _, _ = batch.step(rng.uniform(-1, 1, (batch.n_envs, batch.controller.action_size)))
        for index in np.flatnonzero(terminated | truncated):
            batch.reset_env(int(index), 0)
    return steps * batch.n_envs / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--source", help="dataset folder (default: the embedded synthetic set)")
    parser.add_argument("--fish", help="fish id (default: the first Task 1 benchmark fish)")
    parser.add_argument("--updates", type=int, default=4, help="PPO updates per method, at least 2 (default: 4)")
    args = parser.parse_args()
    if args.updates < 2:
        parser.error("--updates must be at least 2 (the first is left out)")
    fish = args.fish or list_fish(source=args.source, task=TRAJECTORY_FOLLOWING)[0].fish_id
    steps_per_update = PAPER_PPO.n_envs * PAPER_PPO.horizon
    print(f"fish {fish}, Task 1, {PAPER_PPO.n_envs} envs x {PAPER_PPO.horizon} steps per update, {args.updates} "
          f"updates per method (the first left out), torch {torch.__version__}")
    print(f"{'method':<14} {'PPO steps/s':>12} {'stepping alone':>15} {'ratio':>6} {'vs paper':>9}")
    for name, method in METHODS.items():
        if not method.ppo_steps or method.clone is not None:  # a warm-started PPO trains as its action space's
            continue
        request = TrainingRequest(name, TRAJECTORY_FOLLOWING, fish, Path("unused.safetensors"), source=args.source)
        batch = request_batch(request, method.action_space, PAPER_PPO.n_envs)
        alone = stepping_rate(batch, 2 * PAPER_PPO.horizon)
        prior = motion_prior(batch) if method.adversarial else None
        with tempfile.TemporaryDirectory() as folder:
            train_ppo(batch, args.updates * steps_per_update, 0, Path(folder), prior=prior, progress=False)
            with open(Path(folder) / "log.csv", newline="") as log:
                rates = [float(row["steps_per_s"]) for row in csv.DictReader(log)][1:]
        rate = statistics.median(rates)
        print(f"{name:<14} {rate:>12.0f} {alone:>15.0f} {rate / alone:>5.2f}x {rate / PAPER_STEPS_PER_S:>8.1f}x")
        batch.close()


if __name__ == "__main__":
    main()
