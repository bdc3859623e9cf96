"""Extraction accuracy against the synthetic truth, per species (the figures of docs/extraction.md).

    python benchmarks/extraction_accuracy.py RECORDINGS_DIR [--workers 2] [--json OUT.json]

RECORDINGS_DIR holds synthetic recordings (``v2sf-data synth``), each with its
``truth.npz``. Every recording is extracted as ``v2sf-data extract`` would, and compared
with its truth resampled to the same 30 Hz grid:

- curvature RMSE and W1 at the interior stations (0.1 <= xi <= 0.9) over clean frames;
- tail-beat frequency error: ``dominant_frequency`` of the extracted clean curvature against
  the same estimator on the true curvature, over the whole recording and over the
  benchmark's 5 s windows starting every second with >= 60% clean frames (median error, and
  the fraction of windows within 0.05 Hz); and the summary's frequency against the median of
  the true instantaneous tail-beat frequency;
- swim-speed error: ``swim_speed`` of the extracted path against the true centroid path;
- body-length error (front view, or its fallback) and the top-view cross-check;
- fraction of frames clean, overall and on nuisance-free stretches (fish wholly in view,
  no bubble near it, no wall within 0.3 BL);
- wrong-object rate: clean frames whose centroid is more than 0.5 BL from the fish, split
  into reflections (nearer a mirror image of the fish) and others (bubbles, debris).
"""

from __future__ import annotations

import argparse
import json
import sys
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

import numpy as np

from v2sf_data.behavior.extract import Extraction, extract_recording
from v2sf_data.contracts import CONTROL_DT_S, CONTROL_RATE_HZ, EPISODE_FRAMES, STATIONS
from v2sf_data.files import write_text_atomic
from v2sf_data.locomotion import dominant_frequency, swim_speed
from v2sf_data.recording import RecordingInfo
from v2sf_data.synth import Truth
from v2sf_eval.metrics import wasserstein_curvature

INTERIOR = (STATIONS >= 0.1) & (STATIONS <= 0.9)
WINDOW_STEP_S = 1.0
"""Frequency windows are the benchmark's 5 s episodes, starting every second."""
FREQUENCY_TOLERANCE_HZ = 0.05
WALL_MARGIN_BL = 0.3
MIN_CLEAN_IN_WINDOW = 0.6


def _truth_at(truth: Truth, t: np.ndarray, values: np.ndarray) -> np.ndarray:
    flat = values.reshape(len(truth.t_s), -1)
    return np.column_stack([np.interp(t, truth.t_s, column) for column in flat.T]).reshape((len(t),) + values.shape[1:])


def evaluate(directory: Path, extraction: Extraction | None = None) -> dict[str, object]:
    """The measures of the recording ``directory`` against its truth; ``extraction``: one already made of it."""
    info = RecordingInfo.load(directory)
    truth = Truth.load(directory / info.truth)
    extraction = extraction or extract_recording(directory)
    behavior, summary = extraction.behavior, extraction.summary
    t = behavior.t_s
    bl = truth.body_length_m
    clean = behavior.clean
    kappa_true = _truth_at(truth, t, truth.kappa_bl)
    centroid_true = _truth_at(truth, t, truth.centroid_m[:, :2])
    midline_true = _truth_at(truth, t, truth.midline_m[:, :, :2])

    error = behavior.kappa_bl[clean][:, INTERIOR] - kappa_true[clean][:, INTERIOR]
    rmse = float(np.sqrt(np.mean(error**2))) if clean.any() else float("nan")
    w1 = wasserstein_curvature(behavior.kappa_bl[clean][:, INTERIOR], kappa_true[clean][:, INTERIOR])[0] if clean.any() else float("nan")

    kappa_clean = np.where(clean[:, None], behavior.kappa_bl, np.nan)
    frequency_error = abs(dominant_frequency(kappa_clean, CONTROL_DT_S) - dominant_frequency(kappa_true, CONTROL_DT_S))
    per_window = []
    for start in range(0, len(t) - EPISODE_FRAMES + 1, round(WINDOW_STEP_S * CONTROL_RATE_HZ)):
        window = slice(start, start + EPISODE_FRAMES)
        if clean[window].mean() >= MIN_CLEAN_IN_WINDOW:
            per_window.append(abs(dominant_frequency(kappa_clean[window], CONTROL_DT_S)
                                  - dominant_frequency(kappa_true[window], CONTROL_DT_S)))

    path = np.where(clean[:, None], behavior.xy_m, np.nan)
    true_path = np.where(clean[:, None], centroid_true, np.nan)
    speed_true = swim_speed(true_path, CONTROL_DT_S, bl)
    speed_error = abs(swim_speed(path, CONTROL_DT_S, summary.body_length_m) - speed_true) / speed_true

    offset = np.linalg.norm(behavior.xy_m - centroid_true, axis=1) / bl
    found = np.isfinite(offset)
    wrong = found & (offset > 0.5)
    to_mirror = np.stack([np.linalg.norm(behavior.xy_m - _mirrored(centroid_true, info, wall), axis=1)
                          for wall in range(4)], axis=1)
    reflection = wrong & (to_mirror.min(axis=1) < offset * bl)

    camera = info.cameras["top"]
    pixels = camera.project(np.concatenate([midline_true, np.zeros(midline_true.shape[:2] + (1,))], axis=2).reshape(-1, 3))
    pixels = pixels.reshape(len(t), -1, 2)
    in_view = ((pixels >= 2) & (pixels <= [camera.width - 3, camera.height - 3])).all(axis=(1, 2))
    wall = np.minimum.reduce([midline_true[..., 0].min(1), info.tank.length_m - midline_true[..., 0].max(1),
                              midline_true[..., 1].min(1), info.tank.width_m - midline_true[..., 1].max(1)])
    nuisance_free = in_view & (wall > WALL_MARGIN_BL * bl)

    return {
        "fish_id": info.fish_id, "species": info.species, "body_length_m": bl,
        "curvature_rmse": rmse, "curvature_w1": float(w1),
        "frequency_error_hz": float(frequency_error),
        "frequency_vs_tail_beat_hz": float(abs(summary.dominant_freq_hz - np.median(truth.tail_beat_hz))),
        "frequency_error_window_median_hz": float(np.median(per_window)) if per_window else float("nan"),
        "frequency_window_agreement": float(np.mean(np.array(per_window) <= FREQUENCY_TOLERANCE_HZ)) if per_window else float("nan"),
        "speed_error": float(speed_error),
        "body_length_error": summary.body_length_m / bl - 1, "size_source": summary.size_source,
        "top_length_error": (summary.body_length_top_m / bl - 1) if summary.body_length_top_m else float("nan"),
        "clean_fraction": float(clean.mean()),
        "clean_fraction_nuisance_free": float(clean[nuisance_free].mean()) if nuisance_free.any() else float("nan"),
        "wrong_object_rate": float(wrong[clean].mean()) if clean.any() else float("nan"),
        "reflection_rate": float(reflection[clean].mean()) if clean.any() else float("nan"),
        "quality_counts": summary.quality_counts,
    }


def _mirrored(centroid: np.ndarray, info: RecordingInfo, wall: int) -> np.ndarray:
    """The fish's centroid seen in one of the four side walls (what the top view's reflections show)."""
    axis, position = [(0, 0.0), (0, info.tank.length_m), (1, 0.0), (1, info.tank.width_m)][wall]
    mirrored = centroid.copy()
    mirrored[:, axis] = 2 * position - mirrored[:, axis]
    return mirrored


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("recordings", type=Path)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args(argv)
    folders = sorted(path.parent for path in args.recordings.glob("*/*/recording.json"))
    if not folders:
        print(f"{args.recordings}: no recordings (<species>/<fish_id>/recording.json)", file=sys.stderr)
        return 1
    with ProcessPoolExecutor(args.workers, mp_context=get_context("spawn")) as pool:
        rows = list(pool.map(evaluate, folders))
    keys = ["curvature_rmse", "curvature_w1", "frequency_error_hz", "frequency_error_window_median_hz", "frequency_window_agreement",
            "frequency_vs_tail_beat_hz", "speed_error",
            "body_length_error", "top_length_error", "clean_fraction", "clean_fraction_nuisance_free",
            "wrong_object_rate", "reflection_rate"]
    print("| species | fish | " + " | ".join(keys) + " |")
    print("|---|---|" + "---|" * len(keys))
    for species in dict.fromkeys(row["species"] for row in rows):
        group = [row for row in rows if row["species"] == species]
        cells = [f"{np.nanmedian([row[key] for row in group]):.3f}" for key in keys]
        print(f"| {species} | {len(group)} | " + " | ".join(cells) + " |")
    for row in rows:
        print(row["fish_id"], {key: round(row[key], 3) for key in keys}, row["size_source"], row["quality_counts"])
    if args.json:
        write_text_atomic(args.json, json.dumps(rows, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
