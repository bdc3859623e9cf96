"""Speed of ``frechet_distance`` against ``similaritymeasures.frechet_dist``, measured in one run.

Usage::

    python benchmarks/bench_metrics.py [--repeats 7]

Curves are random walks of 150 and 1000 points (5 s and 33 s at 30 Hz). Each timing is
the median over repeats (first, compiling call excluded); the ratio is
similaritymeasures' median over ours. Also checks that both give the same distance.
Target from the issue: >= 50x at 150x150 with identical results.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time
from importlib.metadata import version

import numpy as np
import similaritymeasures

from v2sf_eval.metrics import frechet_distance


def median_seconds(function, *args, repeats: int) -> float:
    timings = []
    for _ in range(repeats):
        start = time.perf_counter()
        function(*args)
        timings.append(time.perf_counter() - start)
    return statistics.median(timings)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7, help="timed repeats per case (default: 7)")
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    frechet_distance(rng.normal(size=(5, 2)), rng.normal(size=(5, 2)))  # compile (or load the cache)
    print(f"python {platform.python_version()}, numpy {np.__version__}, similaritymeasures {version('similaritymeasures')}")
    print(f"{'points':>11}  {'ours (ms)':>10}  {'similaritymeasures (ms)':>23}  {'ratio':>7}  {'|difference|':>12}")
    for n in (150, 1000):
        P = rng.normal(size=(n, 2)).cumsum(axis=0)
        Q = rng.normal(size=(n, 2)).cumsum(axis=0)
        difference = abs(frechet_distance(P, Q) - similaritymeasures.frechet_dist(P, Q))
        ours = median_seconds(frechet_distance, P, Q, repeats=args.repeats)
        theirs = median_seconds(similaritymeasures.frechet_dist, P, Q, repeats=args.repeats)
        print(f"{f'{n}x{n}':>11}  {ours * 1e3:>10.3f}  {theirs * 1e3:>23.3f}  {theirs / ours:>6.0f}x  {difference:>12.1e}")


if __name__ == "__main__":
    main()
