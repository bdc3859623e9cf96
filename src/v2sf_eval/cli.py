"""``v2sf-eval``: score swims against the real fish."""

from __future__ import annotations

import argparse
import json
import math
import shlex
import shutil
import sys
from collections import Counter
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from v2sf_data.contracts import ROV_CAPTURE, TASKS
from v2sf_data.argparsing import add_command, make_parser, positive_float, positive_int, run
from v2sf_data.executors import add_executor_arguments, executor_from_arguments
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
RESULT_ORDER = (
    names.COMPLETION_RATE,
    names.FRECHET_DIST_BL,
    names.WASSERSTEIN_CURVATURE,
    names.DOMINANT_FREQ_ERROR_HZ,
    names.TAILBEAT_FREQ_ERROR_HZ,
    names.SWIM_SPEED_ERROR,
    names.HEADING_STABILITY,
    names.PHASE_MONOTONICITY,
    names.BLOWUP_RATE,
    names.DOMINANT_FREQ_HZ,
    names.TAILBEAT_FREQ_HZ,
    names.SWIM_SPEED_BL_S,
)
"""The order of a result's metrics in ``submit`` and ``show`` (the leaderboard's columns first, the raw values last)."""
MAX_REASONS = 5
"""Distinct failure reasons listed per task (the most frequent first)."""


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
    with executor_from_arguments(args, local_workers=1) as executor:
        result, path = evaluate(args.policy, request, source=args.source, results_dir=args.results,
                                trust_code=args.trust_code, sandbox=not args.no_sandbox, progress=not args.quiet,
                                executor=executor)
    print(summary(result))
    print(f"\nresult: {path}")
    if args.rerun:
        print(_view_rollouts(path, args.rerun))
    print(next_steps(result, path))


def _show(args: argparse.Namespace) -> None:
    from v2sf_eval.results.store import read_result

    print(summary(read_result(args.result)))


def _validate(args: argparse.Namespace) -> None:
    from v2sf_eval.policy import describe, load

    print(describe(load(args.policy, trust_code=True, sandbox=False)))  # loading runs nothing, programs included
    print("valid: the file loads, names registered architectures and a known task and action space")


def _view(args: argparse.Namespace) -> None:
    from v2sf_eval.capture_eval import read_capture_result

    capture = read_capture_result(args.result)
    if capture is not None:
        print(_view_capture(capture, args.out, args.episode))
        return
    if args.video == "h264" and shutil.which("ffmpeg") is None:
        print("warning: no ffmpeg on PATH: rerun's native viewer plays H.264 only through an installed FFmpeg "
              "(e.g. 'apt-get install ffmpeg', 'brew install ffmpeg'); without it the video panel shows "
              "'Failed to decode'. The default --video av1 needs nothing.", file=sys.stderr)
    print(_view_rollouts(args.result, args.out, episode=args.episode, fish=args.fish, task=args.task, codec=args.video))


def _view_capture(report: dict, out: Path, episode: int | None) -> str:
    """Run the capture result ``report``'s episode ``episode`` (default: its recorded one) again and write it to
    ``out``; the line that says what was written and how to open it."""
    from v2sf_eval.capture_eval import record_capture, replay
    from v2sf_eval.viz import open_command

    run, fish = replay(report, episode)
    written = record_capture(run, fish.model, fish.bone_body_ids, out)
    return (f"{report['fish_id']} capture episode {report['shown_episode'] if episode is None else episode} "
            f"({'captured' if run.success else 'missed'} after {run.steps} steps): {open_command(written)}")


def _view_rollouts(result_path: Path, out: Path, *, episode: int | None = None, fish: Sequence[str] | None = None,
                   task: str | None = None, codec: str = "av1") -> str:
    """Write the roll-outs of ``result_path`` (narrowed to ``episode``, ``fish`` and ``task``) to ``out``;
    the line that says what was written and how to open it."""
    from v2sf_eval.rollout import Rollout
    from v2sf_eval.runner import rollouts_of
    from v2sf_eval.viz import log_rollouts, open_command

    folder = rollouts_of(result_path)
    files = sorted(folder.glob("*.npz")) if folder.is_dir() else []
    if not files:
        raise ValueError(f"{folder}: no roll-outs kept for {result_path}; run 'v2sf-eval submit' again")
    rollouts = []
    for file in files:
        try:
            rollouts.append(Rollout.load(file))
        except Exception as exc:  # noqa: BLE001 - a replaced or damaged file may fail in any way numpy fails
            raise ValueError(f"{file}: not a roll-out written by 'v2sf-eval submit' ({type(exc).__name__}: "
                             f"{' '.join(str(exc).split())[:200]}); run 'v2sf-eval submit' again") from None
    for label, wanted, value_of in (("task", [task] if task else None, lambda r: r.task),
                                    ("fish", fish, lambda r: r.fish_id),
                                    ("episode", None if episode is None else [episode], lambda r: r.episode)):
        if wanted is None:
            continue
        kept = [rollout for rollout in rollouts if value_of(rollout) in wanted]
        if not kept:
            raise ValueError(f"{result_path}: no roll-out of {label} {', '.join(map(str, wanted))} among the ones "
                             f"selected; {label}s there: {', '.join(map(str, sorted({value_of(r) for r in rollouts})))}")
        rollouts = kept
    written = log_rollouts(rollouts, out, video_codec=codec)
    tasks = sorted({r.task for r in rollouts})
    fish_ids = sorted({r.fish_id for r in rollouts})
    return (f"rerun recording: {written}: {len(rollouts)} episode(s), one tab each ({', '.join(tasks)}; "
            f"{len(fish_ids)} fish: {', '.join(fish_ids)}), {written.stat().st_size / 1e6:.1f} MB; "
            f"open it with: {open_command(written)}")


def _baseline(args: argparse.Namespace) -> None:
    from v2sf_eval.baselines import save_cpg_baseline

    print(f"wrote {save_cpg_baseline(args.out)}")


def summary(result: Mapping) -> str:
    """The result's headline table: per task (in the order of ``TASKS``), the fish and episodes the
    numbers come from, why episodes failed (counted by reason), then each aggregated metric in
    :data:`RESULT_ORDER` with its mean, 95% interval, which way is better and what it counts."""
    meta = result["policy"]
    lines = [f"{meta['name']} ({meta['method']}, {meta['action_space']} actions), policy {meta['sha256'][:12]}, "
             f"dataset {result['dataset']['sha256'][:12]}, {result['simulator']['hydrodynamics']['name']} "
             f"hydrodynamics, {result['timing']['wall_time_s']:.0f} s"]
    for task in [task for task in TASKS if task in result["aggregates"]]:
        block = result["aggregates"][task]
        episodes = [e for e in result["episodes"] if e["task"] == task]
        lines += ["", _block_heading(task, episodes, result["evaluation"].get("benchmark", {}).get(task))]
        counts = block["counts"]
        lines.append(f"  {counts['ok']} ok, {counts['failed']} failed, {counts['blowup']} blow-ups")
        reasons = Counter((e["status"], e["reason"]) for e in episodes if e["status"] != "ok")
        for (status, reason), count in reasons.most_common(MAX_REASONS):
            lines.append(f"  {count} {status}: {reason}")
        if len(reasons) > MAX_REASONS:
            lines.append(f"  ... {len(reasons) - MAX_REASONS} more reason(s) in the result file's episodes")
        overall = block["overall"]
        order = [m for m in RESULT_ORDER if m in overall] + sorted(
            m for m in overall if m not in RESULT_ORDER and m not in names.WASSERSTEIN_STATIONS)  # stations: JSON, leaderboard
        for metric in order:
            value = overall[metric]
            if value["mean"] is None:
                numbers = f"{'n/a':>8}  {'':<16}"
            else:
                interval = f"[{value['ci_low']:.3f}, {value['ci_high']:.3f}]"
                numbers = f"{value['mean']:8.3f}  {interval:<16}"
            lines.append(f"  {metric:<24} {numbers}  {_direction(metric):<19} {value['n']} episodes, {value['n_fish']} fish")
    lines += [f"note: {note}" for note in result["notes"]]
    return "\n".join(lines)


def _block_heading(task: str, episodes: Sequence[Mapping], benchmark: Mapping | None) -> str:
    """``task: N episodes of F fish (ids)``, and how much of the benchmark that is when the result records it."""
    fish = sorted({e["fish_id"] for e in episodes})
    line = f"{task}: numbers from {len(episodes)} episodes of {len(fish)} fish ({', '.join(fish)})"
    if benchmark is None:
        return line
    whole = len(fish) >= benchmark["fish"] and len(episodes) >= benchmark["episodes"]
    return line + (", the whole benchmark" if whole else
                   f", of the benchmark's {benchmark['episodes']} episodes of {benchmark['fish']} fish: a partial run, "
                   "which the leaderboard lists apart and never ranks")


def _direction(metric: str) -> str:
    """Which way is better for ``metric``, as the summary prints it."""
    better = names.BETTER.get(metric)
    return f"{better} is better" if better else "target: real fish's"


def next_steps(result: Mapping, path: Path) -> str:
    """The commands to run after ``submit``: the summary again, one episode in rerun, the leaderboard."""
    first = min(result["episodes"], key=lambda e: (TASKS.index(e["task"]), e["fish_id"], e["episode"]))
    quoted = shlex.quote(str(path))
    view = (f"v2sf-eval view {quoted} --task {first['task']} --fish {first['fish_id']} --episode {first['episode']} "
            f"--out episode{first['episode']}.rrd")
    return "\n".join([
        "\nnext:",
        f"  v2sf-eval show {quoted}",
        "      this summary again",
        f"  {view}",
        f"      one episode in rerun, beside the real fish (then: rerun episode{first['episode']}.rrd)",
        f"  v2sf-leaderboard build {shlex.quote(str(path.parent))} --out site",
        "      the leaderboard of every result there (site/index.html); it ranks only runs of the whole benchmark",
    ])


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


def _train(args: argparse.Namespace) -> None:
    from loaders import list_fish
    from v2sf_data.executors.local import LocalExecutor
    from v2sf_eval.training.fan_out import fish_policy, train_runs
    from v2sf_eval.training.methods import TrainingRequest, merge_policies, method

    if args.task is None:
        chosen = method(args.method)
        if chosen.environments is None:
            args.executor_parser.error(f"--task is required for {args.method}")
        args.task = chosen.paper_task
    fish = list(dict.fromkeys(args.fish))
    if fish == ["all"]:
        fish = [record.fish_id for record in list_fish(source=args.source, task=args.task)]
    elif "all" in fish:
        args.executor_parser.error("--fish all stands alone (it means every benchmark fish of the task)")
    several = len(fish) > 1
    outs = {fish_id: fish_policy(args.out, fish_id) if several else args.out for fish_id in fish}
    if several and not args.resume:
        earlier = [fish_id for fish_id, out in outs.items() if out.exists() or out.with_suffix(".run").exists()]
        if earlier:
            raise ValueError(f"{outs[earlier[0]].parent} holds earlier runs ({', '.join(earlier)}); pass --resume "
                             "to continue them (finished fish are kept), or choose another --out")
    with executor_from_arguments(args) as executor:
        in_process = isinstance(executor, LocalExecutor) and executor.processes(len(fish)) == 1
        threads = args.threads or (None if in_process else 1)  # a spread run: one simulator thread per job's CPU
        requests = [TrainingRequest(args.method, args.task, fish_id, out, source=args.source,
                                    hydrodynamics=args.hydrodynamics, reward=args.reward, steps=args.steps,
                                    seed=args.seed, threads=threads, progress=not args.quiet and in_process and not several,
                                    prey=args.prey)
                    for fish_id, out in outs.items()]
        runs = train_runs(requests, executor, resume=args.resume or several, progress=not args.quiet)
    for fish_run in runs:
        print(f"{fish_run.method} {fish_run.fish_id}: {fish_run.out}"
              + (f" ({fish_run.wall_seconds:.0f} s)" if fish_run.trained else " (there already)"))
    path = merge_policies([fish_run.out for fish_run in runs], args.out, name=args.out.stem) if several else runs[0].out
    logs = ", ".join(str(log) for log in sorted(requests[0].run_dir.glob("*.csv")))
    print(f"wrote {path}" + (f" ({len(runs)} fish)" if several else f" (log: {logs})")
          + (f"\nnext:\n  v2sf-eval capture {shlex.quote(str(path))} --fish {fish[0]}"
             + (f" --prey {shlex.quote(str(args.prey))}" if args.prey else "") if args.task == ROV_CAPTURE else
             f"\nnext:\n  v2sf-eval submit {shlex.quote(str(path))} --task {args.task}")
          + (f" --source {shlex.quote(args.source)}" if args.source else "")
          + (f" --hydrodynamics {args.hydrodynamics}" if args.hydrodynamics != "panel" else ""))


def _capture(args: argparse.Namespace) -> None:
    from v2sf_data.files import write_text_atomic
    from v2sf_eval.capture_eval import capture_figure, epochs_to_convergence, evaluate_capture, record_capture
    from v2sf_eval.training.methods import RUN_SUFFIX
    from v2sf_eval.viz import open_command

    result, runs, fish = evaluate_capture(args.policy, args.fish, args.prey, args.source, args.episodes, args.seed,
                                          keep=bool(args.record or args.figure), variant=args.reward)
    report = result.to_json()
    log = args.policy.with_name(args.policy.stem + RUN_SUFFIX) / "log.csv"
    if log.is_file():
        report["convergence"] = epochs_to_convergence(log)
    print(json.dumps(report, indent=2))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        write_text_atomic(args.json, json.dumps(report, indent=2) + "\n")
    shown = runs[result.shown_episode]
    if args.record:
        print(f"recorded prey episode {shown.prey_episode}: {open_command(record_capture(shown, fish.model, fish.bone_body_ids, args.record))}")
    if args.figure:
        print(f"figure: {capture_figure(shown, fish.model, fish.bone_body_ids, args.figure)}")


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
    submit.add_argument("--workers", type=positive_int, help="fish evaluated at a time (default: 1 process; with "
                        "--executor ray: every CPU of the cluster)")
    add_executor_arguments(submit)
    submit.add_argument("--seed", type=int, default=0, help="evaluation seed (default: 0)")
    submit.add_argument("--hydrodynamics", default="panel", help="fluid model: panel (default), reactive (elongated-body "
                        "thrust, experimental) or inertia_box; see docs/simulation.md")
    submit.add_argument("--trust-code", action="store_true", help="allow TorchScript and torch.export programs (runs the "
                        "file's code in a bubblewrap sandbox: no network, no files of yours, time and memory limits)")
    submit.add_argument("--no-sandbox", action="store_true", help="with --trust-code, run a program WITHOUT the sandbox "
                        "where bubblewrap is missing (it can then read and write whatever you can)")
    submit.add_argument("--quiet", action="store_true", help="no progress bar")

    show = add_command(commands, "show", _show, "Print the summary of a result file.")
    show.add_argument("result", type=Path, help="a result JSON from 'v2sf-eval submit'")

    validate = add_command(commands, "validate", _validate, "Check a policy file without running it.")
    validate.add_argument("policy", type=Path, help="policy file; a program (TorchScript) is described from its "
                          "sidecar <file>.json, never run")

    view = add_command(commands, "view", _view, "Write a rerun recording of a result's roll-outs against the real fish "
                       "(of a capture result, 'v2sf-eval capture --json': its capture, run again).")
    view.add_argument("result", type=Path)
    view.add_argument("--task", choices=TASKS, help="only this task (default: every task evaluated)")
    view.add_argument("--fish", nargs="+", metavar="ID", help="only these fish (default: every fish evaluated)")
    view.add_argument("--episode", type=int, metavar="K", help="only episode K of each selected fish and task (default: "
                      "every episode); the recording holds one tab per (task, fish, episode) selected")
    view.add_argument("--out", type=Path, default=Path("rollouts.rrd"), help="recording to write (default: rollouts.rrd)")
    view.add_argument("--video", choices=("av1", "h264"), default="av1",
                      help="top-view video: av1 (default) re-encodes the frames shown, which rerun's native viewer "
                      "plays by itself; h264 embeds the original file, which it plays only with FFmpeg installed")

    train = add_command(commands, "train", _train, "Train a baseline for one fish or several (one run each) and "
                        "write its policy file (docs/baselines.md).")
    train.add_argument("method", help="joint_rl, joint_rl_amp, cpg_rl, blm_rl, blm_rl_20, bco_rl (PPO), bco, blm_il "
                       "(behaviour cloning); the table in docs/baselines.md; rov_capture: the ROV case study "
                       "(docs/case_study.md)")
    train.add_argument("--task", choices=TASKS + (ROV_CAPTURE,), help="the task to train on (required but for "
                       "rov_capture, which trains on its own)")
    train.add_argument("--prey", type=Path, metavar="POLICY.safetensors", help="rov_capture: the prey's own Task 2 "
                       "policy (e.g. baselines/blm_il/fish/<fish>.safetensors; default: its open-loop CPG, flagged)")
    train.add_argument("--fish", nargs="+", required=True, metavar="ID",
                       help="the fish (one network per fish, as the paper trains); several, or 'all' (the task's "
                       "benchmark fish): one run each, as jobs on --executor")
    train.add_argument("--out", type=Path, required=True, metavar="POLICY.safetensors",
                       help="policy file to write; its run folder (log.csv, checkpoint) is POLICY.run/ beside it; "
                       "with several fish the file of them all, each fish's own in POLICY.fish/<fish>.safetensors "
                       "(and <fish>.run/)")
    train.add_argument("--steps", type=positive_int, help="control steps of PPO (default: the method's, 1,000,000)")
    train.add_argument("--seed", type=int, default=0, help="training seed (default: 0)")
    train.add_argument("--reward", help="the task's named reward (Task 1: published (default for the reproductions) "
                       "or v2sf, the environment's own; rov_capture: basket, its only one)")
    train.add_argument("--workers", type=positive_int, help="runs at a time, as in submit (default: local: one per "
                       "core; ray: every CPU of the cluster)")
    train.add_argument("--threads", type=positive_int, help="simulator threads of each run (default: every core for "
                       "one run in this process, 1 per run when they are spread over processes or Ray)")
    add_executor_arguments(train)
    train.add_argument("--source", help="dataset folder or hub id (default: the embedded synthetic set)")
    train.add_argument("--hydrodynamics", default="panel", help="fluid model to train in (default: panel, the "
                       "environments' default); see docs/simulation.md")
    train.add_argument("--resume", action="store_true", help="continue the run in POLICY.run/ from its last checkpoint "
                       "(several fish: keep the finished ones, continue the others)")
    train.add_argument("--quiet", action="store_true", help="no progress bar")

    capture = add_command(commands, "capture", _capture, "Evaluate a rov_capture policy deterministically on the prey's "
                          "held-out (benchmark) starts; optionally record a capture for rerun and draw it "
                          "(docs/case_study.md).")
    capture.add_argument("policy", type=Path, help="rov_capture policy file (from v2sf-eval train rov_capture)")
    capture.add_argument("--fish", required=True, metavar="ID", help="the prey fish")
    capture.add_argument("--prey", type=Path, metavar="POLICY.safetensors", help="the prey's own Task 2 policy "
                         "(default: its open-loop CPG, flagged)")
    capture.add_argument("--episodes", type=positive_int, default=50, help="evaluation episodes (default: 50)")
    capture.add_argument("--seed", type=int, default=1000, help="seed of the vehicle's starts (default: 1000)")
    capture.add_argument("--source", help="dataset folder or hub id (default: the embedded synthetic set)")
    capture.add_argument("--reward", help="the task's named preset to score under (basket, the only one)")
    capture.add_argument("--json", type=Path, metavar="FILE", help="also write the result here")
    capture.add_argument("--record", type=Path, metavar="OUT.rrd", help="rerun recording of the first capture")
    capture.add_argument("--figure", type=Path, metavar="OUT.png", help="PNG of the same episode")

    baseline = add_command(commands, "baseline", _baseline, "Write a scripted baseline policy file.")
    baseline.add_argument("name", choices=("cpg",), help="cpg: the open-loop generator at each fish's own gait")
    baseline.add_argument("--out", type=Path, required=True, metavar="POLICY.safetensors", help="policy file to write")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    return run(build_parser(), argv)


if __name__ == "__main__":
    raise SystemExit(main())
