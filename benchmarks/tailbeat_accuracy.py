"""Tail-beat frequency against the synthetic truth: the published estimator and ``tail_beat_frequency``
(the figures of docs/metrics.md, "When the two differ").

    python benchmarks/tailbeat_accuracy.py [--recordings DIR] [--extractions DIR] [--result RESULT.json]

Windows are the benchmark's 5 s episodes starting every second. In each, both estimators
(``dominant_frequency``, the published one, and ``tail_beat_frequency``) are compared with
the window's **true tail-beat frequency**: the published estimator applied to the true
body wave alone (the synthetic fish's curvature with its turning bend set to zero, on the
same 30 Hz grid), i.e. what a frequency estimator should return if the fish did not turn.
A second truth is printed for reference: the median of the instantaneous tail-beat
frequency over the window's beating (not gliding) frames; the tail beat changes within a
window (cruise, burst, glide, a new cruising pace), so no spectral estimator can match it
in every window.

Sets:

- the mini set (``v2sf-data synth --mini``; by default the embedded default set under
  ``$V2SF_HOME``), on its truth and on its extracted curvature (the dataset build's
  extraction under ``<dataset>/.build``, else extracted now), windows with >= 60% clean
  frames, unclean frames dropped as NaN;
- a 30-fish set over the reference release's size range (``size_range_set``: 5 fish per
  species, 1.6 cm to 31 cm), kinematics only (no video), 20 s each, seeded per fish.

With ``--result`` a result file is summarised too: per task, the mean per-episode error under
both estimators, with 95% intervals. For the open-loop CPG baseline (``v2sf-eval baseline
cpg``), whose every roll-out beats at its fish's fitted CPG frequency by construction, each
kept roll-out's simulated curvature (its first 5 s, as scored) is also checked against that
frequency: the same fraction within 0.05 Hz, on simulated curvature.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

import numpy as np

from extraction_accuracy import FREQUENCY_TOLERANCE_HZ, MIN_CLEAN_IN_WINDOW, WINDOW_STEP_S
from v2sf_data.behavior.table import BEHAVIOR_FILE, Behavior
from v2sf_data.contracts import CONTROL_DT_S, CONTROL_RATE_HZ, EPISODE_FRAMES, SPECIES, STATIONS
from v2sf_data.embedded import embedded_root
from v2sf_data.locomotion import dominant_frequency, tail_beat_frequency
from v2sf_data.recording import PAPER_TANK, RecordingInfo
from v2sf_data.schema import BUILD_DIR
from v2sf_data.synth import Truth, kinematics
from v2sf_data.synth.generate import EXPOSURE_SAMPLES, FPS, SUBSTEPS
from v2sf_data.synth.species import BODY_PLANS
from v2sf_eval.metrics import names
from v2sf_eval.results import read_result
from v2sf_eval.rollout import Rollout
from v2sf_eval.runner import rollouts_of
from v2sf_sim.assets.synthetic import size_range_set
from v2sf_sim.twin import load_twin

ESTIMATORS = {"published": dominant_frequency, "tail_beat": tail_beat_frequency}
SIZE_RANGE_SEED = 19
SIZE_RANGE_SECONDS = 20.0
OPEN_LOOP_CPG = "cpg_open_loop"
"""``policy.method`` of the open-loop CPG baseline (``v2sf_eval.baselines``)."""


@dataclasses.dataclass(frozen=True)
class TrueSwim:
    """One synthetic fish on the 30 Hz grid: its curvature, its body wave alone, its instantaneous gait."""

    fish_id: str
    species: str
    t_s: np.ndarray
    kappa: np.ndarray
    """(T, 20) kappa*BL, turning bend included."""
    wave: np.ndarray
    """(T, 20) kappa*BL of the body wave alone (turning bend zero)."""
    tail_beat_hz: np.ndarray
    beating: np.ndarray
    """(T,) bool: not gliding."""


def swim_curvatures(species: str, fish: kinematics.Individual, seed: list[int], seconds: float) -> tuple[np.ndarray, ...]:
    """``(t (N,), kappa (N, 20), wave (N, 20), tail_beat_hz (N,), behaviour (N,))`` at the video frames of a fish
    simulated as ``v2sf_data.synth.generate.synthesize`` does (its behaviour stream of ``seed``)."""
    behaviour_rng = np.random.default_rng(np.random.SeedSequence(seed).spawn(4)[1])
    plan = BODY_PLANS[species]
    n_frames = int(round(seconds * FPS))
    step = 1 / (FPS * SUBSTEPS)
    swim = kinematics.simulate(plan, fish, PAPER_TANK, (n_frames - 1) / FPS + max(EXPOSURE_SAMPLES) * step, step, behaviour_rng)
    swim = swim.take(np.arange(n_frames) * SUBSTEPS)
    kappa = kinematics.curvature(plan, fish, swim, STATIONS)
    wave = kinematics.curvature(plan, fish, dataclasses.replace(swim, bias=np.zeros_like(swim.bias)), STATIONS)
    return np.arange(n_frames) / FPS, kappa, wave, swim.tail_beat_hz, swim.behaviour


def on_grid(fish_id: str, species: str, t: np.ndarray, kappa: np.ndarray, wave: np.ndarray,
            tail_beat_hz: np.ndarray, behaviour: np.ndarray, grid: np.ndarray | None = None) -> TrueSwim:
    """The swim resampled (linearly) to ``grid`` (default: 30 Hz over its span)."""
    grid = np.arange(0.0, t[-1] + 1e-9, CONTROL_DT_S) if grid is None else grid

    def resample(values: np.ndarray) -> np.ndarray:
        return np.column_stack([np.interp(grid, t, column) for column in values.T])

    gliding = np.interp(grid, t, (behaviour == kinematics.Behaviour.GLIDE).astype(float)) > 0.5
    return TrueSwim(fish_id, species, grid, resample(kappa), resample(wave), np.interp(grid, t, tail_beat_hz), ~gliding)


def mini_set(recordings: Path) -> list[tuple[TrueSwim, Path]]:
    """Each recording's truth, regenerated from its seed and checked against its ``truth.npz``."""
    swims = []
    for recording in sorted(path.parent for path in recordings.glob("*/*/recording.json")):
        info = RecordingInfo.load(recording)
        truth = Truth.load(recording / info.truth)
        fish = kinematics.Individual(**info.extra["individual"])
        t, kappa, wave, tail_beat, behaviour = swim_curvatures(info.species, fish, info.generator.seed, info.n_frames / FPS)
        if not np.allclose(kappa, truth.kappa_bl, atol=1e-9):
            raise SystemExit(f"{recording}: the regenerated swim differs from its truth.npz (other generator version?)")
        swims.append((on_grid(info.fish_id, info.species, t, kappa, wave, tail_beat, behaviour), recording))
    return swims


def size_range_swims() -> list[TrueSwim]:
    """The 30-fish size-range set, kinematics only."""
    swims = []
    for number, (fish_id, species, length) in enumerate(size_range_set()):
        seed = [SIZE_RANGE_SEED, SPECIES.index(species), number]
        body_rng = np.random.default_rng(np.random.SeedSequence(seed).spawn(4)[0])
        fish = kinematics.draw_individual(BODY_PLANS[species], length, body_rng)
        t, kappa, wave, tail_beat, behaviour = swim_curvatures(species, fish, seed, SIZE_RANGE_SECONDS)
        swims.append(on_grid(fish_id, species, t, kappa, wave, tail_beat, behaviour))
    return swims


def window_rows(swim: TrueSwim, measured: np.ndarray, clean: np.ndarray | None = None) -> list[dict[str, float]]:
    """Per 5 s window (starting every second; with >= 60% clean frames if ``clean`` is given): each estimator's
    error against the true tail beat (the wave alone) and against the median instantaneous frequency."""
    rows = []
    for start in range(0, len(swim.t_s) - EPISODE_FRAMES + 1, round(WINDOW_STEP_S * CONTROL_RATE_HZ)):
        window = slice(start, start + EPISODE_FRAMES)
        if clean is not None and clean[window].mean() < MIN_CLEAN_IN_WINDOW:
            continue
        true_hz = dominant_frequency(swim.wave[window], CONTROL_DT_S)
        beating = swim.beating[window]
        instantaneous_hz = float(np.median(swim.tail_beat_hz[window][beating] if beating.any() else swim.tail_beat_hz[window]))
        row = {"true_hz": true_hz}
        for name, estimator in ESTIMATORS.items():
            value = estimator(measured[window], CONTROL_DT_S)
            row[name] = abs(value - true_hz)
            row[name + "_vs_instantaneous"] = abs(value - instantaneous_hz)
        rows.append(row)
    return rows


def extracted_rows(swim: TrueSwim, recording: Path, extractions: Path | None) -> list[dict[str, float]]:
    """The windows of the extracted curvature of ``recording`` against its truth on the extraction's grid."""
    cached = extractions / swim.fish_id / BEHAVIOR_FILE if extractions else None
    if cached is not None and cached.is_file():
        behavior = Behavior.load(cached)
    else:
        from v2sf_data.behavior.extract import extract_recording

        behavior = extract_recording(recording).behavior
    info = RecordingInfo.load(recording)
    fish = kinematics.Individual(**info.extra["individual"])
    t, kappa, wave, tail_beat, behaviour = swim_curvatures(info.species, fish, info.generator.seed, info.n_frames / FPS)
    truth = on_grid(swim.fish_id, swim.species, t, kappa, wave, tail_beat, behaviour, grid=behavior.t_s)
    measured = np.where(behavior.clean[:, None], behavior.kappa_bl, np.nan)
    return window_rows(truth, measured, behavior.clean)


def print_table(title: str, rows_by_fish: dict[tuple[str, str], list[dict[str, float]]]) -> None:
    print(f"\n{title}\n")
    print("| species | fish | windows | published within 0.05 Hz | tail_beat within 0.05 Hz | "
          "published, median error (Hz) | tail_beat, median error (Hz) | "
          "vs median instantaneous: published | tail_beat |")
    print("|---|---|---|---|---|---|---|---|---|")
    for species in SPECIES:
        rows = [row for (s, _), fish_rows in rows_by_fish.items() if s == species for row in fish_rows]
        if not rows:
            continue
        n_fish = sum(1 for (s, _) in rows_by_fish if s == species)
        within = {name: np.mean([row[name] <= FREQUENCY_TOLERANCE_HZ for row in rows]) for name in ESTIMATORS}
        median = {name: np.median([row[name] for row in rows]) for name in ESTIMATORS}
        instantaneous = {name: f"{np.mean([row[name + '_vs_instantaneous'] <= FREQUENCY_TOLERANCE_HZ for row in rows]):.3f}"
                         if name + "_vs_instantaneous" in rows[0] else "n/a" for name in ESTIMATORS}
        print(f"| {species} | {n_fish} | {len(rows)} | {within['published']:.3f} | {within['tail_beat']:.3f} | "
              f"{median['published']:.3f} | {median['tail_beat']:.3f} | "
              f"{instantaneous['published']} | {instantaneous['tail_beat']} |")
    every = [row for fish_rows in rows_by_fish.values() for row in fish_rows]
    print(f"\nall {len(every)} windows: published {np.mean([r['published'] <= FREQUENCY_TOLERANCE_HZ for r in every]):.3f}, "
          f"tail_beat {np.mean([r['tail_beat'] <= FREQUENCY_TOLERANCE_HZ for r in every]):.3f} within "
          f"{FREQUENCY_TOLERANCE_HZ} Hz; worst tail_beat error {max(r['tail_beat'] for r in every):.3f} Hz")


def print_result(path: Path) -> None:
    result = read_result(path)
    print(f"\n{path.name}: {result['policy']['name']} ({result['policy']['method']}), "
          f"{result['simulator']['hydrodynamics']['name']} hydrodynamics\n")
    print("| task | episodes ok | dominant_freq_error_hz (published) | tailbeat_freq_error_hz |")
    print("|---|---|---|---|")
    for task, block in result["aggregates"].items():
        cells = []
        for metric in (names.DOMINANT_FREQ_ERROR_HZ, names.TAILBEAT_FREQ_ERROR_HZ):
            value = block["overall"][metric]
            cells.append("n/a" if value["mean"] is None else f"{value['mean']:.3f} [{value['ci_low']:.3f}, {value['ci_high']:.3f}]")
        print(f"| {task} | {block['counts']['ok']} | {cells[0]} | {cells[1]} |")


def simulated_rows(path: Path) -> dict[tuple[str, str], list[dict[str, float]]]:
    """Per fish, the open-loop CPG roll-outs' scored 5 s of simulated curvature against the fish's CPG frequency."""
    result = read_result(path)
    source = None if result["dataset"]["source"] == "embedded" else result["dataset"]["source"]
    rows: dict[tuple[str, str], list[dict[str, float]]] = {}
    for file in sorted(rollouts_of(path).glob("*.npz")):
        rollout = Rollout.load(file)
        if rollout.status != "ok":
            continue
        true_hz = float(load_twin(rollout.fish_id, source).cpg.base()[1])  # a zero action keeps the base gait
        curvature = rollout.sim_curvature[:EPISODE_FRAMES]
        rows.setdefault((rollout.species, rollout.fish_id), []).append(
            {name: abs(estimator(curvature, CONTROL_DT_S) - true_hz) for name, estimator in ESTIMATORS.items()})
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--recordings", type=Path, help="mini-set recordings (default: the embedded default set's)")
    parser.add_argument("--extractions", type=Path, help="their extraction folders, <fish_id>/behavior.parquet "
                        "(default: the embedded dataset's build cache)")
    parser.add_argument("--result", type=Path, help="a result file to summarise under both estimators")
    args = parser.parse_args(argv)
    root = embedded_root()
    recordings = args.recordings or root / "recordings"
    extractions = args.extractions or (root / "dataset" / BUILD_DIR if args.recordings is None else None)
    if not any(recordings.glob("*/*/recording.json")):
        print(f"{recordings}: no recordings (<species>/<fish_id>/recording.json); make them with "
              "`v2sf-data synth --mini DIR`", file=sys.stderr)
        return 1

    mini = mini_set(recordings)
    print_table("Mini set, synthetic truth", {(s.species, s.fish_id): window_rows(s, s.kappa) for s, _ in mini})
    sized = size_range_swims()
    print_table("30-fish size-range set, synthetic truth", {(s.species, s.fish_id): window_rows(s, s.kappa) for s in sized})
    print_table("Mini set, extracted curvature (windows >= 60% clean)",
                {(s.species, s.fish_id): extracted_rows(s, recording, extractions) for s, recording in mini})
    if args.result:
        print_result(args.result)
        if read_result(args.result)["policy"]["method"] == OPEN_LOOP_CPG:
            print_table("Open-loop CPG roll-outs, simulated curvature against the fish's CPG frequency (both tasks)",
                        simulated_rows(args.result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
