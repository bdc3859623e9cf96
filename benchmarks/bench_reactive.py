"""The reactive (elongated-body) model against ``panel`` and ``inertia_box``, in one run (docs/simulation.md).

    python benchmarks/bench_reactive.py --source data/dataset --recordings data/recordings

Per fish of the dataset, under each fluid model:
1. open-loop own gait (zero CPG action, 10 s from the fish's first Task 2 episode, the last 5 s measured):
   speed (BL/s), stride (BL per beat of the fitted tail-beat frequency) against the fish's own (median
   speed over its clean frames), and the Strouhal number f A / U with A the simulated peak-to-peak
   lateral excursion of the caudal-fin base about the body's own line, per beat (median);
2. blow-ups in ``--random-steps`` uniform-random control steps on all hinges (a blown-up episode is reset);
3. with ``--sweep``, speed against the wave's frequency (0.6-1.4x the fish's own) for three body forms;
4. with ``--recordings``, the synthetic fish's own Strouhal number (the same excursion measured on the
   truth's midlines, its frequency and speed);
5. the batched throughput (``--batch`` environments, Task 1, random actions) of ``reactive`` on the fish with the most
   bones, as a ratio to ``panel`` measured in the same run.
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

import numpy as np

from bench_sim import env_rate  # the simulator's benchmarks' own timing and shaking (this folder is on the path)
from sim_stability import shake
from loaders import list_fish
from v2sf_data.contracts import CONTROL_DT_S, FREE_SWIMMING
from v2sf_sim.controllers import CPGController
from v2sf_sim.envs.batch import FishBatch
from v2sf_sim.physics import load_fish_model
from v2sf_sim.twin import load_twin

MODELS = ("reactive", "panel", "inertia_box")


def tail_excursion_bl(midlines: np.ndarray, body_length_m: float) -> np.ndarray:
    """(T,) signed distance of the caudal-fin base from the straight line fitted through each midline (BL)."""
    out = np.empty(len(midlines))
    for index, points in enumerate(midlines):
        centre = points.mean(axis=0)
        direction = np.linalg.svd(points - centre)[2][0]
        out[index] = (points[-1] - centre) @ np.array([-direction[1], direction[0]])
    return out / body_length_m


def open_loop(fish_id: str, source, hydrodynamics: str, seconds: float, frequency_scale: float = 1.0
              ) -> tuple[float, float, float]:
    """(speed BL/s, tail-beat frequency Hz, peak-to-peak tail excursion BL) of zero-action CPG swimming, the
    fish's own wave played ``frequency_scale`` times faster."""
    batch = FishBatch(FREE_SWIMMING, fish_id, "cpg", source, hydrodynamics)
    if frequency_scale != 1.0:
        frequency = batch.twin.cpg.frequency_hz * frequency_scale
        batch.controller = CPGController(replace(batch.twin.cpg, frequency_hz=frequency,
                                                 frequency_bounds_hz=(frequency, frequency)), 1, batch.decode)
    batch.reset_env(0, 0)
    steps = round(seconds / CONTROL_DT_S)
    positions, midlines = [], []
    for _ in range(steps):
        batch.step(np.zeros((1, 3)))
        positions.append(batch.state.position[0].copy())
        midlines.append(batch.state.midline[0].copy())
    frequency, length = batch.controller.values[0, 1], batch.fish.body_length_m
    batch.close()
    positions = np.array(positions[steps // 2:])
    speed = np.linalg.norm(np.diff(positions, axis=0), axis=1).sum() / (len(positions) * CONTROL_DT_S) / length
    excursion = tail_excursion_bl(np.array(midlines[steps // 2:]), length)
    beat = max(int(round(1 / frequency / CONTROL_DT_S)), 2)
    amplitude = float(np.median([np.ptp(excursion[i:i + beat]) for i in range(0, len(excursion) - beat, beat)]))
    return speed, frequency, amplitude


SWEEP = (0.6, 0.8, 1.0, 1.2, 1.4)
"""Multiples of the fish's own tail-beat frequency."""


def sweep(fish_ids: list[str], source, seconds: float) -> None:
    """Speed against frequency for each fish and model, and the straight line through it (real fish: roughly
    linear, speed = stride x frequency)."""
    print("| fish | model | " + " | ".join(f"{k:.1f}x f" for k in SWEEP) + " | slope (BL/beat) | R^2 |")
    print("|---|---|" + "---|" * (len(SWEEP) + 2))
    for fish_id in fish_ids:
        for model in ("reactive", "panel"):
            runs = [open_loop(fish_id, source, model, seconds, k) for k in SWEEP]
            frequencies, speeds = np.array([r[1] for r in runs]), np.array([r[0] for r in runs])
            slope, intercept = np.polyfit(frequencies, speeds, 1)
            fitted = slope * frequencies + intercept
            r2 = 1 - ((speeds - fitted) ** 2).sum() / max(((speeds - speeds.mean()) ** 2).sum(), 1e-12)
            cells = " | ".join(f"{f:.2f} Hz: {v:.3f}" for f, v in zip(frequencies, speeds))
            print(f"| {fish_id} | {model} | {cells} | {slope:.3f} | {r2:.3f} |", flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--source", default=None, help="dataset folder or hub id (default: the embedded set)")
    parser.add_argument("--swim-seconds", type=float, default=10.0)
    parser.add_argument("--random-steps", type=int, default=10_000)
    parser.add_argument("--batch", type=int, default=16)
    parser.add_argument("--env-steps", type=int, default=300)
    parser.add_argument("--recordings", default=None, help="the synthetic recordings (with truth.npz) of the dataset")
    parser.add_argument("--skip-simulation", action="store_true", help="only the truth's Strouhal numbers")
    parser.add_argument("--sweep", nargs="*", default=None, metavar="FISH_ID",
                        help="only the speed against the wave's frequency (0.6-1.4x the fish's own) of these fish "
                             "(default: lake_sturgeon_001 brown_trout_001 bluegill_001)")
    args = parser.parse_args()
    if args.recordings:
        print("| fish | truth: tail-fin excursion (BL) | f (Hz) | speed (BL/s) | St |\n|---|---|---|---|---|")
        for path in sorted(Path(args.recordings).glob("*/*/truth.npz")):
            truth = np.load(path)
            length = float(truth["body_length_m"])
            frequency = float(np.median(truth["tail_beat_hz"]))
            speed = float(np.median(truth["speed_m_s"])) / length
            dt = float(truth["t_s"][1] - truth["t_s"][0])
            excursion = tail_excursion_bl(truth["midline_m"][:, ::5, :2], length)
            beat = max(int(round(1 / frequency / dt)), 2)
            amplitude = float(np.median([np.ptp(excursion[i:i + beat]) for i in range(0, len(excursion) - beat, beat)]))
            print(f"| {path.parent.name} | {amplitude:.3f} | {frequency:.2f} | {speed:.2f} | {frequency * amplitude / speed:.2f} |")
        print()
    if args.skip_simulation:
        return
    if args.sweep is not None:
        sweep(args.sweep or ["lake_sturgeon_001", "brown_trout_001", "bluegill_001"], args.source, args.swim_seconds)
        return

    fish = list_fish(source=args.source)
    print("| fish | BL (cm) | f (Hz) | real stride | " + " | ".join(
        f"{m} stride (ratio) | {m} St | {m} blow-ups" for m in MODELS) + " |")
    print("|---|---|---|---|" + "---|---|---|" * len(MODELS))
    ratios = {m: [] for m in MODELS}
    for record in fish:
        asset = load_twin(record.fish_id, args.source).asset_dir
        cells = []
        for model in MODELS:
            speed, frequency, amplitude = open_loop(record.fish_id, args.source, model, args.swim_seconds)
            ratio = speed / record.swim_speed_bl_s
            ratios[model].append(ratio)
            blowups = shake(asset, model, args.random_steps)[0]
            cells.append(f"{speed / frequency:.3f} ({ratio:.2f}) | {frequency * amplitude / max(speed, 1e-9):.2f} | {blowups}")
        print(f"| {record.fish_id} | {record.body_length_m * 100:.1f} | {frequency:.2f} "
              f"| {record.swim_speed_bl_s / frequency:.2f} | " + " | ".join(cells) + " |", flush=True)
    for model in MODELS:
        r = np.array(ratios[model])
        print(f"\n{model}: stride / fish's stride median {np.median(r):.2f}, median |error| {np.median(np.abs(r - 1)):.2f}, "
              f"within +-25%: {np.mean(np.abs(r - 1) <= 0.25):.0%} of {len(r)} fish")

    twins = {record.fish_id: load_twin(record.fish_id, args.source) for record in fish}
    bones = {fish_id: load_fish_model(twin.asset_dir).n_bones for fish_id, twin in twins.items()}
    timed = max(bones, key=bones.get)
    rates = {model: env_rate(timed, args.source, model, args.batch, args.env_steps) for model in ("reactive", "panel")}
    print(f"\nbatched throughput on {timed} ({bones[timed]} bones, {args.batch} envs): "
          + ", ".join(f"{model} {rate:,.0f} control steps/s" for model, rate in rates.items())
          + f"; reactive / panel {rates['reactive'] / rates['panel']:.2f}x (target >= 0.7)")


if __name__ == "__main__":
    main()
