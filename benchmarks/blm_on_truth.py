"""BLM quality on the synthetic truth: explained variance and held-out error per fish.

Usage::

    v2sf-data synth --mini data/recordings
    python benchmarks/blm_on_truth.py data/recordings

For every synthetic fish: its truth curvature resampled to 30 Hz, a 4-mode BLM fitted to
all frames, the variance it explains, its in-sample reconstruction RMSE, and the RMSE on
the last 20% of the frames for a basis fitted to the first 80% (kappa*BL). Medians per
species. This is the upper bound that extracted curvature can reach.
"""

from __future__ import annotations

import argparse
from collections import defaultdict
from pathlib import Path

import numpy as np

from v2sf_data.blm import fit_blm, held_out_rmse, reconstruction_rmse
from v2sf_data.contracts import resample
from v2sf_data.synth import Truth


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("recordings", type=Path)
    args = parser.parse_args()
    rows = defaultdict(list)
    for path in sorted(args.recordings.glob("*/*/truth.npz")):
        truth = Truth.load(path)
        kappa = resample(truth.t_s, truth.kappa_bl)[1]
        clean = np.ones(len(kappa), bool)
        blm = fit_blm(kappa, clean)
        rows[path.parent.parent.name].append(
            (blm.explained_variance_ratio.sum(), reconstruction_rmse(blm, kappa), held_out_rmse(kappa, clean))
        )
    print(f"{'species':<14} {'fish':>4} {'explained (4 modes)':>20} {'rmse in-sample':>15} {'rmse held-out':>14}")
    for species, values in rows.items():
        explained, in_sample, held_out = np.median(values, axis=0)
        print(f"{species:<14} {len(values):>4} {explained:>20.4%} {in_sample:>15.3f} {held_out:>14.3f}")


if __name__ == "__main__":
    main()
