"""One MuJoCo step per physics step under ``reactive``, where bones turn slowly: stability (docs/simulation.md).

    python benchmarks/reactive_single_step.py --steps 1000 --fish lake_sturgeon_004 lake_sturgeon_005 bluegill_004

Uniform random hinge targets, a new one every control step (as ``sim_stability.py``), on
body-plan fish of the size-range set (with their plan's caudal fin), under variants of
``reactive``: the preset (1.3: one MuJoCo step per physics step unless a bone turns more than
``max_turn_rad`` in it, then ``substeps``), two MuJoCo steps always (1.2's stepping; the same
bits as 1.2), and one always. Counts blow-ups (the simulator's guard) and the share of
physics steps taken as two, with the percentiles of the bones' fastest turn per physics step.
"""

from __future__ import annotations

import argparse
import tempfile
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path

import numpy as np

from sim_stability import split_share  # this folder is on the path
from v2sf_sim.assets.synthetic import plan_asset, size_range_set
from v2sf_sim.hydrodynamics.reactive import REACTIVE, ReactiveHydrodynamics, fastest_turn
from v2sf_sim.simulator import FishSimulator

VARIANTS = {"preset (1.3)": REACTIVE, "two steps always (1.2)": replace(REACTIVE, max_turn_rad=-1.0),
            "one step always": replace(REACTIVE, max_turn_rad=np.inf)}


def shake(asset_dir: str, variant: str, steps: int, scale: float = 1.0, seed: int = 0
          ) -> tuple[int, float, np.ndarray]:
    """(blow-ups, share of physics steps taken as two MuJoCo steps, 50th/90th/99th percentile of the bones'
    fastest turn per physics step in rad) of ``steps`` random control steps under ``variant``, the targets
    uniform over ``scale`` times each hinge's range."""
    sim = FishSimulator(asset_dir, 1, "reactive")
    sim.hydrodynamics = ReactiveHydrodynamics(sim.fish, VARIANTS[variant])  # re-applies the drives
    sim.reset(0)
    low, high = sim.model.actuator_ctrlrange.T
    rng = np.random.default_rng(seed)
    blowups, turns = 0, []
    for _ in range(steps):
        if sim.step(scale * rng.uniform(low, high)[None])[0]:
            blowups += 1
            sim.reset(0)
        turns.append(fastest_turn(sim.data[0].cvel, sim.fish.bone_body_ids) * sim.model.opt.timestep)
    sim.close()
    return blowups, split_share(sim, steps), np.percentile(turns, [50, 90, 99])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=1_000)
    parser.add_argument("--fish", nargs="+", default=["lake_sturgeon_004", "lake_sturgeon_005", "bluegill_004"],
                        help="fish ids of the size-range set")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--scales", type=float, nargs="+", default=[1.0],
                        help="fractions of each hinge's range the random targets span (smaller: slower turns, nearer "
                             "the threshold of the preset's single step)")
    parser.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=list(VARIANTS))
    args = parser.parse_args()
    plans = {fish_id: (species, length) for fish_id, species, length in size_range_set()}
    unknown = sorted(set(args.fish) - set(plans))
    if unknown:
        raise SystemExit(f"--fish: {unknown} are not in the size-range set; choose from {sorted(plans)}")
    with tempfile.TemporaryDirectory() as folder:
        assets = {fish_id: str(plan_asset(*plans[fish_id], Path(folder) / fish_id, fish_id, caudal_fin=True))
                  for fish_id in args.fish}
        jobs = [(fish_id, scale, variant) for fish_id in args.fish for scale in args.scales for variant in args.variants]
        with ProcessPoolExecutor(args.workers) as pool:
            results = list(pool.map(shake, [assets[f] for f, _, _ in jobs], [v for *_, v in jobs],
                                    [args.steps] * len(jobs), [s for _, s, _ in jobs]))
    print(f"| fish | BL (cm) | targets over (of the range) | variant | blow-ups in {args.steps:,} steps | "
          "physics steps taken as two | fastest turn per physics step, p50 / p90 / p99 (rad) |")
    print("|---|---|---|---|---|---|---|")
    for (fish_id, scale, variant), (blowups, refined, turns) in zip(jobs, results):
        print(f"| {fish_id} | {plans[fish_id][1] * 100:.1f} | {scale:g} | {variant} | {blowups} | {refined:.0%} | "
              + " / ".join(f"{turn:.3f}" for turn in turns) + " |")


if __name__ == "__main__":
    main()
