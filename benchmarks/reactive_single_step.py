"""One MuJoCo step per physics step under ``reactive``: what it does to stability (docs/simulation.md).

    python benchmarks/reactive_single_step.py --steps 1000 --fish lake_sturgeon_004 lake_sturgeon_005 bluegill_004

Uniform random hinge targets, a new one every control step (as ``sim_stability.py``), on
body-plan fish of the size-range set (with their plan's caudal fin), under variants of
``reactive``: the preset's two MuJoCo steps per physics step, one explicit step (with and
without the sections' roll added inertia of version 1.2), and one step with the linearised
implicit term (``ReactivePreset.implicit``: -dt times the symmetric
part of the reactive forces' velocity derivative added to the matrix the integrator solves
with). Counts blow-ups (the simulator's guard) and how often the implicit term was halved to
keep the matrix's pivots (three halvings in one MuJoCo step drop it).
"""

from __future__ import annotations

import argparse
import tempfile
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path

import numpy as np

from v2sf_sim.assets.synthetic import plan_asset, size_range_set
from v2sf_sim.hydrodynamics.reactive import REACTIVE, ReactiveHydrodynamics
from v2sf_sim.simulator import FishSimulator

VARIANTS = {"two steps (preset)": REACTIVE, "one step": replace(REACTIVE, substeps=1),
            "one step, no roll inertia (1.1)": replace(REACTIVE, substeps=1, roll_coefficient=0.0),
            "one step, implicit": replace(REACTIVE, substeps=1, implicit=True)}


def shake(asset_dir: str, variant: str, steps: int, seed: int = 0) -> tuple[int, int]:
    """(blow-ups, halvings of the implicit term) of ``steps`` random control steps under ``variant``."""
    sim = FishSimulator(asset_dir, 1, "reactive")
    sim.hydrodynamics = ReactiveHydrodynamics(sim.fish, VARIANTS[variant])  # re-applies the drives and the step
    sim.reset(0)
    low, high = sim.model.actuator_ctrlrange.T
    rng = np.random.default_rng(seed)
    blowups = 0
    for _ in range(steps):
        if sim.step(rng.uniform(low, high)[None])[0]:
            blowups += 1
            sim.reset(0)
    sim.close()
    return blowups, sim.hydrodynamics.fallbacks


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=1_000)
    parser.add_argument("--fish", nargs="+", default=["lake_sturgeon_004", "lake_sturgeon_005", "bluegill_004"],
                        help="fish ids of the size-range set")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    plans = {fish_id: (species, length) for fish_id, species, length in size_range_set()}
    unknown = sorted(set(args.fish) - set(plans))
    if unknown:
        raise SystemExit(f"--fish: {unknown} are not in the size-range set; choose from {sorted(plans)}")
    with tempfile.TemporaryDirectory() as folder:
        assets = {fish_id: str(plan_asset(*plans[fish_id], Path(folder) / fish_id, fish_id, caudal_fin=True))
                  for fish_id in args.fish}
        jobs = [(fish_id, variant) for fish_id in args.fish for variant in VARIANTS]
        with ProcessPoolExecutor(args.workers) as pool:
            results = list(pool.map(shake, [assets[f] for f, _ in jobs], [v for _, v in jobs],
                                    [args.steps] * len(jobs)))
    print(f"| fish | BL (cm) | variant | blow-ups in {args.steps:,} steps | halvings of the implicit term |")
    print("|---|---|---|---|---|")
    for (fish_id, variant), (blowups, fallbacks) in zip(jobs, results):
        print(f"| {fish_id} | {plans[fish_id][1] * 100:.1f} | {variant} | {blowups} | "
              f"{fallbacks if 'implicit' in variant else '-'} |")


if __name__ == "__main__":
    main()
