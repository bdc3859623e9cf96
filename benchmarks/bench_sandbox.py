"""Cost of running a program policy in the bubblewrap sandbox (docs/submitting.md).

    python benchmarks/bench_sandbox.py --calls 2000

Scripts a small MLP (the shape of a BLM policy: 64 -> 128 -> 128 -> 8) with TorchScript and
runs it through ``v2sf_eval.program_policy.ProgramActor`` with and without the sandbox,
and in this process for reference: the time to the first action (worker start, torch
import, program load) and the time per call for a batch of 20 observations, with the ratios.
"""

from __future__ import annotations

import argparse
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np
import torch

from v2sf_eval.program_policy import ProgramActor


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--calls", type=int, default=2000, help="calls timed after the first (default: 2000)")
    args = parser.parse_args()
    warnings.simplefilter("ignore")
    module = torch.nn.Sequential(torch.nn.Linear(64, 128), torch.nn.ELU(), torch.nn.Linear(128, 128), torch.nn.ELU(),
                                 torch.nn.Linear(128, 8))
    observation = np.random.default_rng(0).normal(size=(20, 64)).astype(np.float32)
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "mlp.pt"
        scripted = torch.jit.script(module)
        scripted.save(str(path))
        rows = {}
        for label, sandboxed in (("sandboxed", True), ("no sandbox", False)):
            actor = ProgramActor(path, "torchscript", sandboxed=sandboxed)
            started = time.perf_counter()
            actor.act(observation, 8)
            first = time.perf_counter() - started
            started = time.perf_counter()
            for _ in range(args.calls):
                actor.act(observation, 8)
            rows[label] = (first, (time.perf_counter() - started) / args.calls)
            actor.close()
        torch.set_num_threads(1)
        with torch.no_grad():
            tensor = torch.from_numpy(observation)
            scripted(tensor)
            started = time.perf_counter()
            for _ in range(args.calls):
                scripted(tensor).numpy()
            rows["in process"] = (float("nan"), (time.perf_counter() - started) / args.calls)
    print(f"{'':<12} {'first action (s)':>17} {'per call (ms)':>14}")
    for label, (first, per_call) in rows.items():
        print(f"{label:<12} {first:>17.2f} {per_call * 1e3:>14.3f}")
    base = rows["in process"][1]
    print(f"per call vs in process: sandboxed {rows['sandboxed'][1] / base:.1f}x, "
          f"no sandbox {rows['no sandbox'][1] / base:.1f}x; sandbox start vs plain start "
          f"{rows['sandboxed'][0] / rows['no sandbox'][0]:.2f}x")


if __name__ == "__main__":
    main()
