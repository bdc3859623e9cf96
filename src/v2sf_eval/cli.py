"""``v2sf-eval``: score swims against the real fish."""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from v2sf_data.contracts import TASKS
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


def _submit(args: argparse.Namespace) -> None:
    from v2sf_eval.runner import EvaluationRequest, evaluate

    tasks = TASKS if args.task == "all" else (args.task,)
    request = EvaluationRequest(tasks=tasks, fish=tuple(args.fish) if args.fish else None, episodes=args.episodes,
                                seed=args.seed, hydrodynamics=args.hydrodynamics)
    result, path = evaluate(args.policy, request, source=args.source, results_dir=args.results, workers=args.workers,
                            trust_code=args.trust_code, progress=not args.quiet)
    print(summary(result))
    print(f"\nresult: {path}")
    if args.rerun:
        print(f"rerun recording: {_view_rollouts(path, None, args.rerun)}")


def _show(args: argparse.Namespace) -> None:
    from v2sf_eval.results.store import read_result

    print(summary(read_result(args.result)))


def _validate(args: argparse.Namespace) -> None:
    from v2sf_eval.policy import describe, load

    print(describe(load(args.policy, args.trust_code)))
    print("valid: the file loads, names registered architectures and a known task and action space")


def _view(args: argparse.Namespace) -> None:
    print(f"rerun recording: {_view_rollouts(args.result, args.episode, args.out)}")


def _view_rollouts(result_path: Path, episode: int | None, out: Path) -> Path:
    from v2sf_eval.rollout import Rollout
    from v2sf_eval.runner import rollouts_of
    from v2sf_eval.viz import log_rollouts

    folder = rollouts_of(result_path)
    files = sorted(folder.glob("*.npz")) if folder.is_dir() else []
    if not files:
        raise ValueError(f"{folder}: no roll-outs kept for {result_path}; run 'v2sf-eval submit' again")
    rollouts = [Rollout.load(file) for file in files]
    if episode is not None:
        rollouts = [rollout for rollout in rollouts if rollout.episode == episode]
        if not rollouts:
            raise ValueError(f"{result_path}: no episode {episode}; episodes run: "
                             f"{sorted({Rollout.load(file).episode for file in files})}")
    return log_rollouts(rollouts, out)


def _baseline(args: argparse.Namespace) -> None:
    from v2sf_eval.baselines import save_cpg_baseline

    print(f"wrote {save_cpg_baseline(args.out)}")


def summary(result: Mapping) -> str:
    """The result's headline table: per task, each aggregated metric's mean and 95% interval."""
    meta = result["policy"]
    lines = [f"{meta['name']} ({meta['method']}, {meta['action_space']} actions), policy {meta['sha256'][:12]}, "
             f"dataset {result['dataset']['sha256'][:12]}, {result['simulator']['hydrodynamics']['name']} "
             f"hydrodynamics, {result['timing']['wall_time_s']:.0f} s"]
    for task, block in result["aggregates"].items():
        counts = block["counts"]
        lines.append(f"\n{task}: {counts['episodes']} episodes ({counts['ok']} ok, {counts['failed']} failed, "
                     f"{counts['blowup']} blow-ups) on {len(block['per_fish'])} fish")
        for metric, value in block["overall"].items():
            if metric.startswith("wasserstein_station_"):
                continue  # per station: in the JSON and on the leaderboard
            if value["mean"] is None:
                lines.append(f"  {metric:<28} n/a")
            else:
                lines.append(f"  {metric:<28} {value['mean']:8.3f}  [{value['ci_low']:.3f}, {value['ci_high']:.3f}]")
    lines += [f"note: {note}" for note in result["notes"]]
    return "\n".join(lines)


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
    submit = add_command(commands, "submit", _submit, "Evaluate a policy file on the benchmark and store its result.")
    submit.add_argument("policy", type=Path, help="policy file: policy.safetensors (v2sf_eval.policy.save or an importer); "
                        "a v1 policy.pt is converted in a child process; TorchScript only with --trust-code")
    submit.add_argument("--task", choices=("all", *TASKS), default="all", help="task(s) to run (default: all the policy was made for)")
    submit.add_argument("--fish", nargs="+", metavar="ID", help="only these benchmark fish")
    submit.add_argument("--episodes", type=positive_int, help="only the first N episodes of each fish (default: all 20)")
    submit.add_argument("--source", help="dataset folder or hub id (default: the embedded synthetic set)")
    submit.add_argument("--results", type=Path, help="results store (default: $V2SF_HOME/results)")
    submit.add_argument("--rerun", type=Path, metavar="OUT.rrd", help="also write a rerun recording of every episode")
    submit.add_argument("--workers", type=positive_int, default=1, help="processes (default: 1)")
    submit.add_argument("--seed", type=int, default=0, help="evaluation seed (default: 0)")
    submit.add_argument("--hydrodynamics", default="panel", help="fluid model: panel (default), reactive (elongated-body "
                        "thrust, experimental) or inertia_box; see docs/simulation.md")
    submit.add_argument("--trust-code", action="store_true", help="allow TorchScript (runs the file's code in a worker process)")
    submit.add_argument("--quiet", action="store_true", help="no progress bar")

    show = add_command(commands, "show", _show, "Print the summary of a result file.")
    show.add_argument("result", type=Path, help="a result JSON from 'v2sf-eval submit'")

    validate = add_command(commands, "validate", _validate, "Check a policy file without running it.")
    validate.add_argument("policy", type=Path)
    validate.add_argument("--trust-code", action="store_true", help="also load TorchScript (in a worker process)")

    view = add_command(commands, "view", _view, "Write a rerun recording of a result's roll-outs against the real fish.")
    view.add_argument("result", type=Path)
    view.add_argument("--episode", type=int, help="only episode K (default: every episode)")
    view.add_argument("--out", type=Path, default=Path("rollouts.rrd"), help="recording to write (default: rollouts.rrd)")

    baseline = add_command(commands, "baseline", _baseline, "Write a scripted baseline policy file.")
    baseline.add_argument("name", choices=("cpg",), help="cpg: the open-loop generator at each fish's own gait")
    baseline.add_argument("--out", type=Path, required=True, metavar="POLICY.safetensors", help="policy file to write")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    return run(build_parser(), argv)


if __name__ == "__main__":
    raise SystemExit(main())
