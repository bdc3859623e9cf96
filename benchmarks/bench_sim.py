"""Simulator throughput and open-loop swimming, measured in one run (docs/simulation.md).

    python benchmarks/bench_sim.py --source data/dataset

1. Physics steps/s of one fish model (single thread): MuJoCo without fluid, with MuJoCo's
   native ``inertia_box`` fluid, and with the ``panel`` model (mj_step1 + numba + mj_step2).
2. Control steps/s of the environment (Task 1, random actions) for 1 environment and a
   batch, under ``panel`` and ``inertia_box``; the ratio panel / inertia_box of the batch.
3. Open-loop CPG at each fish's own fitted gait (zero action), both fluid models: forward
   speed (BL/s) and stride length (BL per tail beat) next to the real fish's (its median
   speed over clean frames, per beat of the same fitted tail-beat frequency).
Each timing is the median of ``--repeats`` runs.
"""

from __future__ import annotations

import argparse
import time

import mujoco
import numpy as np

from loaders import list_fish
from v2sf_data.contracts import CONTROL_DT_S, FREE_SWIMMING, TRAJECTORY_FOLLOWING
from v2sf_sim.envs.batch import FishBatch
from v2sf_sim.envs.vector import FishVectorEnv
from v2sf_sim.hydrodynamics import make_hydrodynamics
from v2sf_sim.physics import load_fish_model
from v2sf_sim.twin import load_twin


def physics_rate(asset_dir, name: str, steps: int) -> float:
    fish = load_fish_model(asset_dir)
    hydro = make_hydrodynamics("inertia_box" if name == "none" else name, fish)
    if name == "none":
        fish.model.opt.density = 0.0
    data = mujoco.MjData(fish.model)
    rng = np.random.default_rng(0)
    low, high = fish.model.actuator_ctrlrange.T
    # warm-up (numba compiles once per process); then random targets held for one control step each
    for _ in range(8):
        hydro.physics_step(data)
    start = time.perf_counter()
    for step in range(steps):
        if step % 4 == 0:
            data.ctrl[:] = rng.uniform(low, high)
        hydro.physics_step(data)
    return steps / (time.perf_counter() - start)


def env_rate(fish_id: str, source, hydrodynamics: str, n_envs: int, steps: int, action_space: str = "blm") -> float:
    """Control steps/s of ``n_envs`` Task 1 environments on uniform random actions of ``action_space``."""
    env = FishVectorEnv(TRAJECTORY_FOLLOWING, n_envs, fish_id=fish_id, source=source, hydrodynamics=hydrodynamics,
                        action_space=action_space)
    env.reset(seed=0)
    env.action_space.seed(0)
    actions = [env.action_space.sample() for _ in range(steps)]
    env.step(actions[0])
    start = time.perf_counter()
    for action in actions:
        env.step(action)
    elapsed = time.perf_counter() - start
    env.close()
    return steps * n_envs / elapsed


def open_loop(fish_id: str, source, hydrodynamics: str, seconds: float) -> tuple[float, float]:
    """Forward speed (BL/s) over the second half of ``seconds`` of zero-action CPG swimming, and the wave frequency."""
    batch = FishBatch(FREE_SWIMMING, fish_id, "cpg", source, hydrodynamics)
    batch.reset_env(0, 0)
    steps = round(seconds / CONTROL_DT_S)
    positions = []
    for _ in range(steps):
        batch.step(np.zeros((1, 3)))
        positions.append(batch.state.position[0].copy())
    positions = np.array(positions[steps // 2:])
    path = np.linalg.norm(np.diff(positions, axis=0), axis=1).sum()
    speed = path / (len(positions) * CONTROL_DT_S) / batch.fish.body_length_m
    batch.close()
    return speed, batch.twin.cpg.frequency_hz


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--source", default=None, help="dataset folder or hub id (default: the embedded set)")
    parser.add_argument("--fish", default=None, help="fish for the timings (default: the one with most bones)")
    parser.add_argument("--batch", type=int, default=16)
    parser.add_argument("--physics-steps", type=int, default=8000)
    parser.add_argument("--env-steps", type=int, default=400, help="control steps per timing run")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--swim-seconds", type=float, default=10.0)
    args = parser.parse_args()

    fish = list_fish(source=args.source)
    twins = {record.fish_id: load_twin(record.fish_id, args.source) for record in fish}
    bones = {fish_id: load_fish_model(twin.asset_dir).n_bones for fish_id, twin in twins.items()}
    timed = args.fish or max(bones, key=bones.get)
    asset = twins[timed].asset_dir
    print(f"timings on {timed} ({bones[timed]} bones), median of {args.repeats}\n")

    print("| model | physics steps/s (1 thread) |\n|---|---|")
    rates = {}
    for name in ("none", "inertia_box", "panel"):
        rates[name] = float(np.median([physics_rate(asset, name, args.physics_steps) for _ in range(args.repeats)]))
        print(f"| {name if name != 'none' else 'no fluid'} | {rates[name]:,.0f} |")
    print(f"\npanel / inertia_box physics: {rates['panel'] / rates['inertia_box']:.2f}x\n")

    print("| hydrodynamics | envs | control steps/s |\n|---|---|---|")
    env = {}
    for hydrodynamics in ("inertia_box", "panel"):
        for n_envs in (1, args.batch):
            env[hydrodynamics, n_envs] = float(np.median(
                [env_rate(timed, args.source, hydrodynamics, n_envs, args.env_steps) for _ in range(args.repeats)]))
            print(f"| {hydrodynamics} | {n_envs} | {env[hydrodynamics, n_envs]:,.0f} |")
    print(f"\nbatched env, panel / inertia_box: {env['panel', args.batch] / env['inertia_box', args.batch]:.2f}x "
          f"(target >= 0.7); panel batch: {env['panel', args.batch]:,.0f} control steps/s (target >= 2,000)\n")

    print("| fish | species | BL (cm) | f (Hz) | speed panel (BL/s) | speed inertia_box (BL/s) | stride panel (BL/beat) "
          "| stride inertia_box | real speed (BL/s) | real stride (BL/beat) |\n|---|---|---|---|---|---|---|---|---|---|")
    for record in fish:
        speeds = {}
        for hydrodynamics in ("panel", "inertia_box"):
            speeds[hydrodynamics], frequency = open_loop(record.fish_id, args.source, hydrodynamics, args.swim_seconds)
        real_speed = record.swim_speed_bl_s or float("nan")
        real_frequency = frequency  # the wave is fitted to the real fish's curvature: its tail-beat frequency
        print(f"| {record.fish_id} | {record.species} | {record.body_length_m * 100:.1f} | {frequency:.2f} "
              f"| {speeds['panel']:.3f} | {speeds['inertia_box']:.3f} | {speeds['panel'] / frequency:.3f} "
              f"| {speeds['inertia_box'] / frequency:.3f} | {real_speed:.2f} | {real_speed / real_frequency:.2f} |")


if __name__ == "__main__":
    main()
