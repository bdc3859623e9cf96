"""Wall time of a full Task 1 + Task 2 evaluation of the CPG baseline (docs/submitting.md).

    python benchmarks/bench_eval.py --source data/dataset

Runs ``v2sf_eval.runner.evaluate`` on every benchmark fish and episode of the dataset
(default: the embedded mini set) with 1 and with 2 worker processes, and prints the wall
times, their ratio, and the episodes and control steps per second. Target: < 5 min on 2 cores.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from v2sf_eval.baselines import save_cpg_baseline
from v2sf_eval.runner import EvaluationRequest, evaluate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--source", default=None, help="dataset folder or hub id (default: the embedded set)")
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--episodes", type=int, default=None, help="first N episodes per fish (default: all)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        policy = save_cpg_baseline(Path(folder) / "cpg.safetensors")
        rows = []
        for workers in args.workers:
            start = time.perf_counter()
            result, _ = evaluate(policy, EvaluationRequest(episodes=args.episodes), source=args.source,
                                 results_dir=Path(folder) / f"results-{workers}", workers=workers, progress=False)
            elapsed = time.perf_counter() - start
            episodes = len(result["episodes"])
            rows.append((workers, elapsed, episodes))
            per_task = ", ".join(f"{task}: {block['counts']['episodes']}" for task, block in result["aggregates"].items())
            print(f"workers {workers}: {elapsed:.1f} s for {episodes} episodes ({per_task})", flush=True)
    print("\n| workers | wall time (s) | episodes | episodes/s |\n|---|---|---|---|")
    for workers, elapsed, episodes in rows:
        print(f"| {workers} | {elapsed:.1f} | {episodes} | {episodes / elapsed:.2f} |")
    if len(rows) > 1:
        print(f"\nspeed-up {rows[0][0]} -> {rows[-1][0]} workers: {rows[0][1] / rows[-1][1]:.2f}x; "
              f"target: a full evaluation < 300 s on 2 cores")


if __name__ == "__main__":
    main()
