"""Extraction speed against decode-only speed of the same top-view video, in one run, on one core.

    python benchmarks/bench_extract.py [--repeats 5] [--seconds 20]

Makes (or reuses, under ``--work``) one synthetic recording at scale 1/3 and one at full
resolution (2736 x 1824), then times per video, median of ``--repeats`` runs:

- decode-only: every frame decoded to its grey (Y) plane, nothing else (the least any
  extractor must do);
- decode to RGB: every frame decoded and converted to an RGB array (what ``read_frames`` gives);
- extraction: ``track_fish`` on the top view (background, segmentation, midlines), the
  per-frame work of ``v2sf-data extract``.

The three are run interleaved ``--repeats`` times; prints median frames/s and the median
of the per-round ratios extraction / decode-only. Target: >= 0.5 at full resolution.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")  # one core: no threaded BLAS or OpenCV
import cv2  # noqa: E402

from v2sf_data.behavior.tracking import track_fish  # noqa: E402
from v2sf_data.recording import RecordingInfo  # noqa: E402
from v2sf_data.synth import SynthRequest, synthesize  # noqa: E402
from v2sf_data.video import FrameReader  # noqa: E402

cv2.setNumThreads(1)


def timed(run) -> float:
    start = time.perf_counter()
    run()
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--work", type=Path, default=Path("/tmp/v2sf-bench-extract"))
    args = parser.parse_args()
    print(f"{'scale':>6} {'size':>10} {'frames':>6} {'decode Y fps':>12} {'decode RGB fps':>14} "
          f"{'extract fps':>11} {'extract/decode':>14}")
    for scale in (1 / 3, 1.0):
        folder = synthesize(args.work / f"scale_{scale:.3f}", SynthRequest("brown_trout", 1, args.seconds, scale, seed=5))
        info = RecordingInfo.load(folder)
        video, camera = folder / "top.mp4", info.cameras["top"]
        n = info.n_frames
        runs = {"luma": lambda: sum(1 for _ in FrameReader(video, luma=True)),
                "rgb": lambda: sum(1 for _ in FrameReader(video)),
                "extract": lambda: track_fish(video, camera, info.tank)}
        seconds = {name: [] for name in runs}
        for _ in range(args.repeats):  # interleaved, so a slow spell of the machine hits all three
            for name, run in runs.items():
                seconds[name].append(timed(run))
        luma, rgb, extract = (n / statistics.median(seconds[name]) for name in runs)
        ratio = statistics.median(a / b for a, b in zip(seconds["luma"], seconds["extract"]))
        print(f"{scale:6.3f} {camera.width:>5}x{camera.height:<4} {n:6d} {luma:12.1f} {rgb:14.1f} {extract:11.1f} "
              f"{ratio:14.2f}")


if __name__ == "__main__":
    main()
