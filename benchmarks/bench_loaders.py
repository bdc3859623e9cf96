"""Loader speed: time to first row per config, frames rows/s as numpy, random-access frame latency.

    python benchmarks/bench_loaders.py [--source DATASET] [--repeats 7] [--frames 60]

``--source`` is any ``loaders`` source (default: the embedded mini set, built on first
use). Every figure is measured in this run after one warm-up call, so the Arrow cache of
``datasets`` is warm (what a user sees from the second ``load`` on); medians over
``--repeats``:

- first row: ``loaders.load(config)[0]`` (with video paths resolved) and plain
  ``datasets.load_dataset(folder, config)[0]``;
- frames rows/s: the whole ``frames`` config as numpy, in batches of 1024 rows and row by row;
- frame decode: ``open_video(top_video).frame(i)`` at ``--frames`` random indices of every
  fish's top video (median and p95 latency, and seeks), against reading the same video in order.
"""

from __future__ import annotations

import argparse
import time

import datasets
import numpy as np

import loaders


def _median_seconds(run, repeats: int) -> float:
    run()  # warm-up
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        run()
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--source", help="dataset folder or hub repo id (default: the embedded mini set)")
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--frames", type=int, default=60, help="random frames per video")
    args = parser.parse_args(argv)
    datasets.disable_progress_bars()
    root = loaders.dataset_root(args.source)

    rows = []
    for config in ("fish", "frames", "windows"):
        ours = _median_seconds(lambda: loaders.load(config, source=root)[0], args.repeats)
        plain = _median_seconds(lambda: datasets.load_dataset(str(root), config, split="train")[0], args.repeats)
        rows.append((f"first row: {config}", f"{ours * 1e3:.1f} ms", f"{plain * 1e3:.1f} ms (plain load_dataset)"))

    frames = loaders.load("frames", source=root).with_format("numpy")
    batched = _median_seconds(lambda: sum(len(b["frame"]) for b in frames.iter(batch_size=1024)), args.repeats)
    single = _median_seconds(lambda: sum(1 for _ in frames), max(1, args.repeats // 3))
    rows.append(("frames as numpy, batches of 1024", f"{len(frames) / batched:,.0f} rows/s", f"{len(frames):,} rows"))
    rows.append(("frames as numpy, row by row", f"{len(frames) / single:,.0f} rows/s", ""))

    rng = np.random.default_rng(0)
    random_ms, in_order_ms, seeks, shape = [], [], 0, None
    for row in loaders.load("fish", source=root):
        with loaders.open_video(row["top_video"]) as video:
            shape = video.frame(0).shape
            for index in rng.integers(0, len(video), args.frames):
                start = time.perf_counter()
                video.frame(int(index))
                random_ms.append((time.perf_counter() - start) * 1e3)
            seeks += video.seeks
        with loaders.open_video(row["top_video"]) as video:
            start = time.perf_counter()
            for index in range(len(video)):
                video.frame(index)
            in_order_ms.append((time.perf_counter() - start) * 1e3 / len(video))
    rows.append((f"random frame ({shape[1]}x{shape[0]} RGB)", f"median {np.median(random_ms):.1f} ms",
                 f"p95 {np.percentile(random_ms, 95):.1f} ms, {len(random_ms)} reads, {seeks} seeks"))
    rows.append(("frame read in order", f"median {np.median(in_order_ms):.2f} ms",
                 f"random / in order = {np.median(random_ms) / np.median(in_order_ms):.1f}x"))

    print(f"dataset: {root}")
    print("| measure | value | note |")
    print("|---|---|---|")
    for row in rows:
        print("| " + " | ".join(row) + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
