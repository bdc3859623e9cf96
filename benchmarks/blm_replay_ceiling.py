"""What behaviour cloning in the BLM could reach at best: the fish's own real coefficient steps replayed open loop.

    python benchmarks/blm_replay_ceiling.py [--source DATASET] [--task free_swimming] [--hydrodynamics panel] \
        [--out baselines/blm_il/replay_ceiling.json]

For every benchmark fish and episode, the ``blm`` action each step is the real label
``clip((a_{t+1} - a_t) / delta_a_max, -1, 1)`` of the fish's own frames from the episode's start
(:func:`v2sf_eval.training.imitation.blm_actions`); the roll-outs run and are scored by the
evaluation runner's own per-fish function, so the figures compare with ``blm_il``'s result. This
is not a policy (it reads the benchmark window's future): it is the fidelity the simulated body
gets when it is given the real shape sequence, the ceiling a perfect clone of the labels meets.
"""

from __future__ import annotations

import argparse
import json

import numpy as np
import torch

from loaders import list_fish
from v2sf_data.contracts import FREE_SWIMMING, TASKS
from v2sf_eval.policy import Policy, PolicyMetadata
from v2sf_eval.results.aggregates import aggregate_episodes
from v2sf_eval.runner import _run_fish  # the runner's own roll-out and scoring of one fish
from v2sf_eval.training.imitation import fish_blm_actions
from v2sf_sim.envs.batch import FishBatch
from v2sf_sim.hydrodynamics import DEFAULT_HYDRODYNAMICS

METRICS = ("frechet_dist_bl", "swim_speed_error", "swim_speed_bl_s", "wasserstein_curvature", "dominant_freq_error_hz")


class ReplayActor:
    """Acts each step with the real label of frame ``start + step`` of each environment's episode."""

    observation_spec = None

    def __init__(self, labels: np.ndarray, starts: np.ndarray) -> None:
        self.labels, self.starts, self.step = np.nan_to_num(labels), np.asarray(starts, int), 0

    def act(self, observation: np.ndarray, action_size: int) -> np.ndarray:
        frames = np.minimum(self.starts + self.step, len(self.labels) - 1)
        self.step += 1
        return self.labels[frames]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--source", help="dataset folder or hub id (default: the embedded synthetic set)")
    parser.add_argument("--task", default=FREE_SWIMMING, choices=TASKS)
    parser.add_argument("--hydrodynamics", default=DEFAULT_HYDRODYNAMICS)
    parser.add_argument("--out", help="write the aggregates as JSON here")
    args = parser.parse_args()
    torch.set_num_threads(1)
    records = []
    for fish in list_fish(source=args.source, task=args.task):
        batch = FishBatch(args.task, fish.fish_id, "blm", args.source, args.hydrodynamics, threads=1)
        labels, starts = fish_blm_actions(batch), batch.episode_starts
        batch.close()
        policy = Policy((args.task,), "blm", PolicyMetadata(name="real BLM labels, open loop", method="blm_replay"),
                        {fish.fish_id: ReplayActor(labels, starts)}, sha256="", path=None)
        records += _run_fish(policy, args.task, fish.fish_id, list(range(len(starts))), args.source,
                             args.hydrodynamics, None)
    overall = aggregate_episodes(records)[args.task]["overall"]
    for name in METRICS:
        value = overall[name]
        print(f"{name:26s} {value['mean']:.3f} [{value['ci_low']:.3f}, {value['ci_high']:.3f}]")
    if args.out:
        with open(args.out, "w") as stream:
            json.dump({"task": args.task, "hydrodynamics": args.hydrodynamics,
                       "overall": {name: overall[name] for name in METRICS}}, stream, indent=2)


if __name__ == "__main__":
    main()
