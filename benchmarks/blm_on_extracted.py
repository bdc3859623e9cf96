"""BLM quality on extracted curvature, and how much of the *true* curvature its basis explains.

Usage::

    v2sf-data synth --mini data/recordings && v2sf-data build data/recordings data/dataset
    python benchmarks/blm_on_extracted.py data/dataset data/recordings

For every fish of a built dataset whose recording has a synthetic truth: the BLM the build
fitted (``.build/<fish_id>/blm.json``: explained variance of the extracted curvature,
in-sample and held-out RMSE), and the fraction of the true curvature's variance (over the
same clean frames, each centred on its own mean) that this extracted basis captures: 100%
means extraction noise changed the mode shapes not at all. Medians per species.
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict
from pathlib import Path

import numpy as np

from v2sf_data.behavior.table import BEHAVIOR_FILE, Behavior
from v2sf_data.blm import BLM, BLM_FILE, BLM_SUMMARY_FILE
from v2sf_data.recording import RecordingInfo
from v2sf_data.schema import BUILD_DIR
from v2sf_data.synth import Truth


def truth_captured(blm: BLM, behavior: Behavior, truth: Truth) -> float:
    """Fraction of the true curvature's variance over the clean frames that ``blm``'s basis spans."""
    kappa = np.column_stack([np.interp(behavior.t_s, truth.t_s, column) for column in truth.kappa_bl.T])[behavior.clean]
    centred = kappa - kappa.mean(axis=0)
    residual = centred - centred @ blm.components.T @ blm.components
    return float(1 - (residual**2).sum() / (centred**2).sum())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dataset", type=Path, help="a dataset folder made by v2sf-data build")
    parser.add_argument("recordings", type=Path, help="the synthetic recordings it was built from")
    args = parser.parse_args()
    truths = {info.fish_id: folder / info.truth for folder in sorted(p.parent for p in args.recordings.glob("*/*/recording.json"))
              if (info := RecordingInfo.load(folder)).truth}
    rows = defaultdict(list)
    for folder in sorted((args.dataset / BUILD_DIR).iterdir()):
        if folder.name not in truths:
            continue
        report = json.loads((folder / BLM_SUMMARY_FILE).read_text())
        blm, behavior = BLM.load(folder / BLM_FILE), Behavior.load(folder / BEHAVIOR_FILE)
        rows[report["species"]].append((sum(report["explained_variance_ratio"]), report["reconstruction_rmse"],
                                        report["held_out_rmse"] or np.nan, truth_captured(blm, behavior, Truth.load(truths[folder.name])),
                                        report["basis_source"]))
    print("| species | fish | explained (4 modes) | RMSE in-sample | RMSE held-out | true variance captured | basis |")
    print("|---|---|---|---|---|---|---|")
    for species, group in rows.items():
        explained, in_sample, held_out, captured = (np.median([row[k] for row in group]) for k in range(4))
        print(f"| {species} | {len(group)} | {explained:.2%} | {in_sample:.3f} | {held_out:.3f} | {captured:.2%} | "
              f"{', '.join(sorted({row[4] for row in group}))} |")


if __name__ == "__main__":
    main()
