"""The case study's combined fish + ROV simulation: stability and speed, measured in one run (docs/case_study.md).

    python benchmarks/bench_rov.py --fish catfish_001 lake_sturgeon_001 [--source data/dataset]

1. Blow-ups in ``--steps`` control steps (dt = 1/120 s, 4 physics steps each) of uniform-random
   vehicle actions (every thruster in [-reverse, forward] N, every arm target within its range,
   redrawn each control step), the fish's drives random too; counted over all environments.
2. Control steps/s of the combined model vs the fish alone (the same random fish targets, one
   thread, CPU time of this process), and their ratio.
3. The vehicle's top surge speed under full forward thrust (m/s; the BlueROV2's specification: 1.5).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from v2sf_sim.rov.tank import TankPreset
from v2sf_sim.rov.vehicle import BLUEROV2
from v2sf_sim.rov.world import CaptureSimulator
from v2sf_sim.simulator import FishSimulator
from v2sf_sim.twin import load_twin


def random_vehicle(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    thrust = rng.uniform(-BLUEROV2.thrust_reverse_n, BLUEROV2.thrust_forward_n, (n, BLUEROV2.n_thrusters))
    return thrust, rng.uniform(-1, 1, (n, 3)) * BLUEROV2.arm_range_rad


def rate(sim: FishSimulator, steps: int, seed: int, vehicle: bool) -> tuple[float, int]:
    """Control steps/s (CPU time) and blow-ups of ``steps`` random control steps."""
    rng = np.random.default_rng(seed)
    limit = sim.fish.joint_range_rad
    sim.step(np.zeros((sim.n_envs, sim.fish.nu)))  # compile
    blowups, start = 0, time.process_time()
    for _ in range(steps):
        if vehicle:
            sim.set_vehicle_controls(*random_vehicle(rng, sim.n_envs))
        blown = sim.step(rng.uniform(-0.5, 0.5, (sim.n_envs, sim.fish.nu)) * limit)
        blowups += int(blown.sum())
        for index in np.flatnonzero(blown):
            sim.reset(index)
    return steps * sim.n_envs / (time.process_time() - start), blowups


def top_speed(asset, seconds: float = 10.0) -> float:
    """Surge speed after ``seconds`` of full forward thrust, in a tank long enough for it (m/s)."""
    sim = CaptureSimulator(asset, threads=1, tank=TankPreset(length_m=40.0))
    sim.place_vehicle(0, np.array([-18.0, 1.0, 0.0]), 0.0, np.zeros(3))
    for _ in range(int(seconds * 30)):
        sim.set_vehicle_controls(np.array([[BLUEROV2.thrust_forward_n] * 4 + [0.0, 0.0]]), np.zeros((1, 3)))
        sim.step(np.zeros((1, sim.fish.nu)))
    return float(sim.data[0].qvel[sim.root_dof])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fish", nargs="+", default=["catfish_001", "lake_sturgeon_001"])
    parser.add_argument("--source", default=None)
    parser.add_argument("--steps", type=int, default=10_000)
    arguments = parser.parse_args()
    print("fish | random vehicle control steps | blow-ups | combined steps/s | fish alone steps/s | ratio | "
          "top surge speed (m/s)")
    for fish_id in arguments.fish:
        asset = load_twin(fish_id, arguments.source).require_asset()
        world, alone = CaptureSimulator(asset, threads=1), FishSimulator(asset, threads=1)
        combined, blowups = rate(world, arguments.steps, 0, vehicle=True)
        fish_rate, _ = rate(alone, arguments.steps, 0, vehicle=False)
        print(f"{fish_id} | {arguments.steps} | {blowups} | {combined:.0f} | {fish_rate:.0f} | "
              f"{combined / fish_rate:.2f} | {top_speed(asset):.2f}")


if __name__ == "__main__":
    main()
