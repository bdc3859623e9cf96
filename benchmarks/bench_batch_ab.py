"""Batched environment throughput of this checkout against another source tree, interleaved in one run.

    python benchmarks/bench_batch_ab.py --baseline-src /path/to/other/checkout/src --source data/dataset

Each round times ``bench_sim.env_rate`` (Task 1, random actions, a batch of ``--batch``
environments under ``panel``) once in a fresh process for each tree, alternating which goes
first; the figures are the medians over rounds, and the ratio is the median of the
per-round ratios (this tree / baseline), so load that drifts over the run cancels.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
OWN_SRC = HERE.parent / "src"
_PROBE = ("import sys; sys.path.insert(0, {bench!r}); from bench_sim import env_rate; "
          "print(env_rate({fish!r}, {source!r}, {hydro!r}, {batch}, {steps}))")


def rate(src: Path, fish: str, source: str, hydrodynamics: str, batch: int, steps: int) -> float:
    """Control steps/s of one timing run with the packages of ``src`` first on the path."""
    code = _PROBE.format(bench=str(HERE), fish=fish, source=source, hydro=hydrodynamics, batch=batch, steps=steps)
    env = {**os.environ, "PYTHONPATH": str(src)}
    out = subprocess.run([sys.executable, "-c", code], env=env, check=True, capture_output=True, text=True).stdout
    return float(out.strip().splitlines()[-1])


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
    own, base, ratios = [], [], []
    for index in range(args.rounds):
        trees = [(OWN_SRC, own), (args.baseline_src, base)][:: 1 if index % 2 == 0 else -1]
        for src, rates in trees:
            rates.append(rate(src, args.fish, args.source, args.hydrodynamics, args.batch, args.env_steps))
        ratios.append(own[-1] / base[-1])
        print(f"round {index + 1}: this tree {own[-1]:,.0f}, baseline {base[-1]:,.0f} control steps/s "
              f"(ratio {ratios[-1]:.3f})", flush=True)
    print(f"\n{args.fish}, {args.hydrodynamics}, batch of {args.batch}, {args.env_steps} steps, {args.rounds} rounds:")
    print(f"| tree | control steps/s (median) |\n|---|---|\n| this | {np.median(own):,.0f} |\n"
          f"| baseline | {np.median(base):,.0f} |")
    print(f"\nratio this / baseline: {np.median(ratios):.3f} (median of per-round ratios; "
          f"range {min(ratios):.3f}-{max(ratios):.3f})")


if __name__ == "__main__":
    main()
