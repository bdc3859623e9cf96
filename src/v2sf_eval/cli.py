"""``v2sf-eval``: score swims against the real fish."""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from v2sf_data.argparsing import add_command, make_parser, positive_float, positive_int, run
from v2sf_eval.demo import run_demo, run_demo_on_recordings
from v2sf_eval.metrics import Trajectory, episode_metrics, names

SUMMARY_COLUMNS = (
    names.FRECHET_DIST_BL,
    names.WASSERSTEIN_CURVATURE,
    names.DOMINANT_FREQ_ERROR_HZ,
    names.SWIM_SPEED_ERROR,
    names.HEADING_STABILITY,
)
TRAJECTORY_KEYS = ("xy", "heading", "curvature", "dt")


def _demo(args: argparse.Namespace) -> None:
    if args.recordings:
        results = run_demo_on_recordings(args.recordings, seed=args.seed)
        title = (f"Metric demo: three travelling-wave swimmers fitted to each fish under {args.recordings}, "
                 f"scored against its truth (first 5 s at 30 Hz), averaged over fish (seed {args.seed}).")
    else:
        results = run_demo(n_episodes=args.episodes, body_length=args.body_length, seed=args.seed)
        title = (f"Metric demo: three analytic swimmers scored against one reference fish "
                 f"({args.episodes} episodes of 5 s each, BL {args.body_length} m, seed {args.seed}).")
    if args.json:
        print(json.dumps(results, indent=2, sort_keys=True))
        return
    print(title + "\n")
    print(format_table({name: {key: row[key] for key in SUMMARY_COLUMNS} for name, row in results.items()}))


def _score(args: argparse.Namespace) -> None:
    sim, real = _load_trajectory(args.sim), _load_trajectory(args.real)
    metrics = episode_metrics(sim, real, args.body_length)
    print(json.dumps(metrics, indent=2))


def _load_trajectory(path: Path) -> Trajectory:
    if not path.is_file():
        raise ValueError(f"{path}: no such file; expected an .npz with arrays {', '.join(TRAJECTORY_KEYS)}")
    with np.load(path) as archive:
        missing = [key for key in TRAJECTORY_KEYS if key not in archive]
        if missing:
            raise ValueError(f"{path}: missing array(s) {missing}; found {sorted(archive.files)}")
        arrays = {key: archive[key] for key in TRAJECTORY_KEYS}
    try:
        return Trajectory(**{**arrays, "dt": float(arrays["dt"])})
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None


def format_table(rows: Mapping[str, Mapping[str, float]]) -> str:
    """A plain-text table, one row per key of ``rows``, columns in the order of the first row."""
    columns = list(next(iter(rows.values())))
    header = ["", *columns]
    body = [[name, *(_format_number(row[column]) for column in columns)] for name, row in rows.items()]
    widths = [max(len(line[i]) for line in [header, *body]) for i in range(len(header))]
    lines = ["  ".join(cell.rjust(width) if i else cell.ljust(width) for i, (cell, width) in enumerate(zip(line, widths))) for line in [header, *body]]
    return "\n".join(lines)


def _format_number(value: float) -> str:
    return "nan" if math.isnan(value) else f"{value:.3f}"


def build_parser() -> argparse.ArgumentParser:
    parser, commands = make_parser("v2sf-eval", "Score swimming policies against the real fish.")
    demo = add_command(commands, "demo", _demo, "Score three analytic swimmers against a reference fish and print the metrics.")
    demo.add_argument("--episodes", type=positive_int, default=5, help="episodes per swimmer (default: 5)")
    demo.add_argument("--body-length", type=positive_float, default=0.12, help="body length in metres (default: 0.12)")
    demo.add_argument("--seed", type=int, default=0, help="random seed (default: 0)")
    demo.add_argument("--recordings", type=Path, metavar="DIR",
                      help="score against the truth of the synthetic recordings under DIR (from 'v2sf-data synth')")
    demo.add_argument("--json", action="store_true", help="print every aggregate metric as JSON")

    score = add_command(commands, "score", _score, "Score one simulated swim against a real one; print every metric as JSON.")
    score.add_argument("sim", type=Path, help="simulated swim: .npz with xy (T,2) m, heading (T,) rad, curvature (T,20), dt s")
    score.add_argument("real", type=Path, help="real swim, same layout")
    score.add_argument("--body-length", type=positive_float, required=True, help="the fish's body length in metres")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    return run(build_parser(), argv)


if __name__ == "__main__":
    raise SystemExit(main())
