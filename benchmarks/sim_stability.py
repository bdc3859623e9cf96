"""Stability over the size range: uniform random actions on every fish (docs/simulation.md).

    python benchmarks/sim_stability.py --source data/dataset --steps 10000
    python benchmarks/sim_stability.py --source data/dataset --steps 2000 --hydrodynamics reactive

Every fish of a dataset (its assets) and of a 30-fish set made from the species' body
plans at the reference release's sizes (1.6 cm to 31 cm, ``size_range_set``) gets
``--steps`` control steps of uniform random hinge targets (all 3 (n_bones - 1) hinges,
a new target every control step) under each fluid model; blow-ups are counted by the
simulator's guard (joint speed > 200 rad/s, a non-finite or reset state). The body-plan
fish carry their plan's caudal fin (the reactive model needs its span).

``--action-space blm`` (or ``cpg``, ``joint``) shakes the dataset's twins instead, through their
Task 1 environment: uniform random actions of that space, a new one every control step,
episodes restarted when they end; with ``reactive`` it also counts the physics steps taken as
two MuJoCo steps (a bone turning faster than the preset's ``max_turn_rad``).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from v2sf_data.contracts import TRAJECTORY_FOLLOWING
from v2sf_sim.assets.synthetic import plan_asset, size_range_set
from v2sf_sim.controllers import ACTION_SPACES
from v2sf_sim.envs.batch import FishBatch
from v2sf_sim.hydrodynamics import HYDRODYNAMICS
from v2sf_sim.simulator import FishSimulator


def shake(asset_dir: str, hydrodynamics: str, steps: int, seed: int = 0) -> tuple[int, float, int, float]:
    """(blow-ups, max joint speed rad/s, bones, control steps/s) of ``steps`` random control steps."""
    sim = FishSimulator(asset_dir, 1, hydrodynamics)
    low, high = sim.model.actuator_ctrlrange.T
    rng = np.random.default_rng(seed)
    blowups, fastest = 0, 0.0
    start = time.perf_counter()
    for _ in range(steps):
        if sim.step(rng.uniform(low, high)[None])[0]:
            blowups += 1
            sim.reset(0)
        fastest = max(fastest, float(np.abs(sim.data[0].qvel[6:]).max()))
    return blowups, fastest, sim.fish.n_bones, steps / (time.perf_counter() - start)


def split_share(sim: FishSimulator, control_steps: int) -> float:
    """The share of the physics steps of ``control_steps`` control steps that ``sim``'s fluid model took as two
    MuJoCo steps (``reactive``'s step split, a bone turning fast; 0 for the other models)."""
    return getattr(sim.hydrodynamics, "refined", 0) / (control_steps * sim.preset.decimation)


def shake_twin(fish_id: str, source: str, hydrodynamics: str, action_space: str, steps: int, seed: int = 0
               ) -> tuple[int, float, float]:
    """(blow-ups, max joint speed rad/s, share of physics steps taken as two MuJoCo steps) of ``steps`` control
    steps of uniform random ``action_space`` actions in the twin's Task 1 environment."""
    batch = FishBatch(TRAJECTORY_FOLLOWING, fish_id, action_space, source, hydrodynamics)
    rng = np.random.default_rng(seed)
    blowups, fastest, episode = 0, 0.0, 0
    batch.reset_env(0, episode)
    for _ in range(steps):
        _, terminated, truncated, blowup, _ = batch.step(rng.uniform(-1.0, 1.0, (1, batch.action_space.shape[0])))
        blowups += int(blowup[0])
        fastest = max(fastest, float(np.abs(batch.sim.data[0].qvel[6:]).max()))
        if terminated[0] or truncated[0]:
            episode = (episode + 1) % batch.n_episodes
            batch.reset_env(0, episode)
    batch.close()
    return blowups, fastest, split_share(batch.sim, steps)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--source", default=None, help="dataset folder whose assets to shake too")
    parser.add_argument("--steps", type=int, default=10_000)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--hydrodynamics", nargs="+", default=["panel", "inertia_box"], choices=sorted(HYDRODYNAMICS))
    parser.add_argument("--action-space", default=None, choices=ACTION_SPACES,
                        help="shake the dataset's twins with random actions of this space (needs --source)")
    args = parser.parse_args()
    if args.action_space:
        if not args.source:
            parser.error("--action-space needs --source (the twins' dataset)")
        twins(args)
        return
    fish: list[tuple[str, str, float, str]] = []
    with tempfile.TemporaryDirectory() as folder:
        for fish_id, species, length in size_range_set():
            asset = plan_asset(species, length, Path(folder) / fish_id, fish_id, caudal_fin=True)
            fish.append(("size-range set", fish_id, length, str(asset)))
        if args.source:
            from loaders import list_fish
            from v2sf_sim.twin import load_twin

            for record in list_fish(source=args.source):
                twin = load_twin(record.fish_id, args.source)
                if twin.asset_dir is not None:
                    fish.append(("dataset", record.fish_id, record.body_length_m, str(twin.asset_dir)))
        jobs = [(entry, hydrodynamics) for entry in fish for hydrodynamics in args.hydrodynamics]
        with ProcessPoolExecutor(args.workers) as pool:
            results = list(pool.map(shake, [entry[3] for entry, _ in jobs], [h for _, h in jobs], [args.steps] * len(jobs)))
    print(f"| set | fish | BL (cm) | bones | hydrodynamics | blow-ups in {args.steps:,} steps | max joint speed (rad/s) |")
    print("|---|---|---|---|---|---|---|")
    for ((group, fish_id, length, _), hydrodynamics), (blowups, fastest, bones, _) in zip(jobs, results):
        print(f"| {group} | {fish_id} | {length * 100:.1f} | {bones} | {hydrodynamics} | {blowups} | {fastest:.0f} |")
    total = sum(result[0] for result in results)
    print(f"\n{len(fish)} fish x {len(args.hydrodynamics)} fluid models: {total} blow-ups in total; "
          f"median {np.median([result[3] for result in results]):,.0f} control steps/s per fish and core")


def twins(args: argparse.Namespace) -> None:
    """The ``--action-space`` table: every twin of ``--source`` under each fluid model."""
    from loaders import list_fish

    jobs = [(record.fish_id, hydrodynamics) for record in list_fish(source=args.source)
            for hydrodynamics in args.hydrodynamics]
    with ProcessPoolExecutor(args.workers) as pool:
        results = list(pool.map(shake_twin, [f for f, _ in jobs], [args.source] * len(jobs), [h for _, h in jobs],
                                [args.action_space] * len(jobs), [args.steps] * len(jobs)))
    print(f"| fish | hydrodynamics | blow-ups in {args.steps:,} steps of random {args.action_space} actions | "
          "max joint speed (rad/s) | physics steps taken as two |")
    print("|---|---|---|---|---|")
    for (fish_id, hydrodynamics), (blowups, fastest, refined) in zip(jobs, results):
        print(f"| {fish_id} | {hydrodynamics} | {blowups} | {fastest:.0f} | {refined:.1%} |")
    print(f"\n{len(jobs)} runs: {sum(result[0] for result in results)} blow-ups in total")


if __name__ == "__main__":
    main()
