"""Time the synthetic tank: the embedded default set (``v2sf-data synth --mini``) and full resolution.

Usage::

    python benchmarks/bench_synth.py [--skip-mini]

Prints the wall time of the mini set (6 species x 2 fish x 20 s, scale 1/3, all cores)
against the 3-minute target, and the per-frame cost of one fish at scale 1/3 and at the
full 2736 x 1824 resolution, measured in the same run.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from v2sf_data.synth import FPS, SynthRequest, synthesize

TARGET_S = 180.0


def time_one_fish(scale: float, seconds: float) -> float:
    with tempfile.TemporaryDirectory() as out:
        start = time.perf_counter()
        synthesize(Path(out), SynthRequest("brown_trout", 1, seconds, scale, seed=0))
        return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--skip-mini", action="store_true", help="only the per-frame timings")
    args = parser.parse_args()
    print(f"cores: {os.cpu_count()}")
    if not args.skip_mini:
        with tempfile.TemporaryDirectory() as out:
            script = Path(sys.executable).parent / "v2sf-data"
            start = time.perf_counter()
            subprocess.run([str(script), "synth", "--mini", out], check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            elapsed = time.perf_counter() - start
        print(f"mini set (12 fish x 20 s, both views): {elapsed:.1f} s, {elapsed / TARGET_S:.2f} of the {TARGET_S:.0f} s target")
    for scale, seconds in ((1 / 3, 4.0), (1.0, 1.0)):
        elapsed = time_one_fish(scale, seconds)
        frames = round(seconds * FPS)
        print(f"one fish at scale {scale:.3g}: {elapsed / frames * 1e3:.0f} ms per frame (both views, one core, incl. set-up)")


if __name__ == "__main__":
    main()
