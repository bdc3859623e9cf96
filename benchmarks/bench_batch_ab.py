"""Batched environment throughput of this checkout against another source tree, interleaved in one run.

    python benchmarks/bench_batch_ab.py --baseline-src /path/to/other/checkout/src --source data/dataset

Each round times the native vector env (Task 1, seeded random actions, a batch of
``--batch`` environments under ``panel``, one simulator thread) once in a fresh process for
each tree, alternating which goes first. Both wall-clock and CPU time (``process_time``,
which other users of a shared machine disturb far less) are reported; the figures are the
medians over rounds, and each ratio is the median of the per-round ratios (this tree /
baseline), so load that drifts over the run cancels.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

OWN_SRC = Path(__file__).resolve().parent.parent / "src"
_PROBE = """
import time
import numpy as np
from v2sf_sim.envs.vector import FishVectorEnv
env = FishVectorEnv("trajectory_following", {batch}, fish_id={fish!r}, source={source!r}, hydrodynamics={hydro!r},
                    threads=1)
env.reset(seed=0)
env.action_space.seed(0)
actions = [env.action_space.sample() for _ in range({steps})]
env.step(actions[0])
wall, cpu = time.perf_counter(), time.process_time()
for action in actions:
    env.step(action)
wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
print({steps} * {batch} / wall, {steps} * {batch} / cpu)
"""


def rate(src: Path, fish: str, source: str, hydrodynamics: str, batch: int, steps: int) -> tuple[float, float]:
    """Control steps per wall-clock and per CPU second of one timing run with the packages of ``src`` first."""
    code = _PROBE.format(fish=fish, source=source, hydro=hydrodynamics, batch=batch, steps=steps)
    env = {**os.environ, "PYTHONPATH": str(src)}
    out = subprocess.run([sys.executable, "-c", code], env=env, check=True, capture_output=True, text=True).stdout
    wall, cpu = out.strip().splitlines()[-1].split()
    return float(wall), float(cpu)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--baseline-src", type=Path, required=True, help="the other tree's src/ folder")
    parser.add_argument("--source", required=True, help="dataset folder")
    parser.add_argument("--fish", required=True, help="fish id for the timings")
    parser.add_argument("--hydrodynamics", default="panel")
    parser.add_argument("--batch", type=int, default=16)
    parser.add_argument("--env-steps", type=int, default=300)
    parser.add_argument("--rounds", type=int, default=5)
    args = parser.parse_args()
    own, base = [], []
    for index in range(args.rounds):
        trees = [(OWN_SRC, own), (args.baseline_src, base)][:: 1 if index % 2 == 0 else -1]
        for src, rates in trees:
            rates.append(rate(src, args.fish, args.source, args.hydrodynamics, args.batch, args.env_steps))
        print(f"round {index + 1}: this tree {own[-1][0]:,.0f} / {own[-1][1]:,.0f}, baseline {base[-1][0]:,.0f} / "
              f"{base[-1][1]:,.0f} control steps per wall / CPU second", flush=True)
    own_rates, base_rates = np.array(own), np.array(base)
    ratios = own_rates / base_rates
    print(f"\n{args.fish}, {args.hydrodynamics}, batch of {args.batch}, {args.env_steps} steps, {args.rounds} rounds:")
    print("| tree | control steps / wall s (median) | control steps / CPU s (median) |\n|---|---|---|")
    for name, rates in (("this", own_rates), ("baseline", base_rates)):
        print(f"| {name} | {np.median(rates[:, 0]):,.0f} | {np.median(rates[:, 1]):,.0f} |")
    for column, name in enumerate(("wall", "CPU")):
        print(f"ratio this / baseline, {name} time: {np.median(ratios[:, column]):.3f} (median of per-round ratios; "
              f"range {ratios[:, column].min():.3f}-{ratios[:, column].max():.3f})")


if __name__ == "__main__":
    main()
