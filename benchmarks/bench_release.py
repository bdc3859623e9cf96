"""A release-shaped pair (full resolution, one keyframe) through extraction: speed, memory, accuracy, seeking.

    taskset -c 0 python benchmarks/bench_release.py RELEASE_ROOT --fish catfish_001 [--loop-to 150] [--work DIR]

Times are wall-clock and CPU (user + system) of each child; on a shared machine the CPU times
and their ratios are the cost, the wall-clock ones also carry the others' load.

RELEASE_ROOT is a release-shaped synthetic set (``v2sf-data synth --layout release --scale 1``),
whose truth lies in ``RELEASE_ROOT/synthetic_truth/``. Run it pinned to one core. In one run,
each measurement in its own child process (so each peak RSS is its own), ``--repeats``
rounds interleaved (frames/s: the fastest round; ratios: the median of each round's own):

- decode-only: both views decoded to grey planes, nothing else;
- tracking: ``track_fish`` on both views (the per-frame work, with the streaming background);
- extraction: ``extract_recording`` of the staged pair (tracking with the streaming
  background, body length, profiles, canonical frame), frames/s of both views and the ratio
  to decode-only; then the same with the seekable copies written in the same decode (what
  ``v2sf-data build`` does);
- peak RSS of each;
- accuracy against the truth (``benchmarks/extraction_accuracy.py``'s measures) on the pair;
- ``open_video`` random access on the re-encoded copy (median, p95) and on the raw
  single-keyframe video (a few reads);
- ``--loop-to T``: the pair repeated (re-encoded with one keyframe) to ``T`` seconds, and
  decode, tracking and extraction speed and peak RSS measured again on it: memory must not
  grow with the length;
- the full release's projected cost: the original pair's extraction with seekable copies (what
  the build does per fish), scaled to 150 s, x 120, per core and on N cores (N fish at a time);
- ``--compare-with SRC``: tracking and extraction also from another source tree (``SRC/src``, e.g.
  a checkout of the code before a change), in the same rounds: the speed-up of this code over it;
- ``--lag-s S [S ...]``: the extraction also with these streaming lags (a change of the results), in
  the same rounds, with its own ratio, memory and accuracy;
- ``--skip-copies``: no extraction with copies (a long pair: x264 costs about 20 ms a full frame,
  linear in the length), so no random access on the copy and no projection.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
import numpy as np  # noqa: E402

RELEASE_FISH = 120
KINDS = ("decode", "track", "extract", "extract+copies")
LAG_KIND = "extract lag="
"""``extract lag=S``: the extraction with a streaming lag of ``S`` seconds instead of the default (``--lag-s``)."""
LONG_KINDS = KINDS[:3]
"""On the looped (longer) pair: its speed and memory; the copies' cost is linear in the length."""


def _peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def _cpu_seconds() -> float:
    """User + system CPU time of this process so far (s): its cost whatever else the machine runs."""
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def child(kind: str, recording: Path, out: Path) -> dict:
    """One measurement in this process: ``decode``, ``track`` (both views' tracking alone), ``extract``
    or ``extract+copies``."""
    import cv2

    from v2sf_data.behavior.extract import DEFAULT_EXTRACTION, extract_recording
    from v2sf_data.behavior.tracking import track_fish
    from v2sf_data.recording import FRONT_VIDEO, TOP_VIDEO, RecordingInfo
    from v2sf_data.video import FrameReader

    cv2.setNumThreads(1)
    start, cpu_start = time.perf_counter(), _cpu_seconds()
    if kind == "decode":
        frames = sum(1 for name in (TOP_VIDEO, FRONT_VIDEO) for _ in FrameReader(recording / name, luma=True))
    elif kind == "track":
        info = RecordingInfo.load(recording)
        frames = sum(len(track_fish(recording / name, info.cameras[view], info.tank).t_s)
                     for view, name in (("top", TOP_VIDEO), ("front", FRONT_VIDEO)))
    else:
        copies = {"top": out / "top.mp4", "front": out / "front.mp4"} if kind == "extract+copies" else None
        preset = DEFAULT_EXTRACTION
        if kind.startswith(LAG_KIND):  # "extract lag=S": another streaming lag (a change of the results)
            preset = replace(preset, streaming=replace(preset.streaming, lag_s=float(kind[len(LAG_KIND):])))
        extraction = extract_recording(recording, preset, copies=copies)
        frames = 2 * extraction.summary.video["frames_decoded"]
        if kind == "extract" or kind.startswith(LAG_KIND):  # kept for the accuracy measures (no extraction of their own)
            from v2sf_data.behavior.extract import save_extraction

            save_extraction(extraction, out / _extraction_folder(kind))
    return {"kind": kind, "seconds": time.perf_counter() - start, "cpu_seconds": _cpu_seconds() - cpu_start,
            "frames": frames, "peak_rss_mb": _peak_rss_mb()}


def _extraction_folder(kind: str) -> str:
    """Where the child of ``kind`` saves its extraction, inside its output folder."""
    return "extraction" if kind == "extract" else f"extraction-{kind.replace(' ', '-')}"


def _run_child(kind: str, recording: Path, out: Path, source: Path | None = None, round_: str = "") -> dict:
    """One child measurement; ``source``: import the toolkit from ``source/src`` instead of this one.
    Prints a line of progress as it starts and one with its figures as it ends (to stderr, flushed:
    a long pair's rounds take minutes, and the summary comes only after all of them)."""
    env = {**os.environ, "PYTHONPATH": str(source / "src")} if source else None
    label = f"{kind}{f' ({source})' if source else ''}"
    print(f"{round_}{label} on {recording} ...", file=sys.stderr, flush=True)
    result = subprocess.run([sys.executable, __file__, "--child", kind, str(recording), str(out)],
                            capture_output=True, text=True, env=env)
    if result.returncode != 0:
        raise SystemExit(f"{label} on {recording} failed (exit {result.returncode}):\n{result.stderr.strip()}")
    row = json.loads(result.stdout.strip().splitlines()[-1])
    print(f"{round_}{label}: {row['seconds']:.1f} s, CPU {row['cpu_seconds']:.1f} s, {row['frames']} frames, "
          f"peak RSS {row['peak_rss_mb']:.0f} MB", file=sys.stderr, flush=True)
    return row


def _stage(root: Path, fish_id: str, work: Path) -> Path:
    from v2sf_data.release import scan_release, stage_fish

    (fish,) = [f for f in scan_release(root, fish=[fish_id]).fish]
    return stage_fish(fish, root, work / "staged" / fish.fish_id)


def _with_truth(recording: Path, truth_folder: Path, work: Path) -> Path:
    """A copy of the staged recording that names the synthetic truth (for the accuracy measures)."""
    from v2sf_data.recording import RecordingInfo

    folder = work / "with-truth" / recording.name
    if folder.exists():
        shutil.rmtree(folder)
    shutil.copytree(recording, folder, symlinks=True)
    shutil.copyfile(truth_folder / "truth.npz", folder / "truth.npz")
    replace(RecordingInfo.load(recording), truth="truth.npz").save(folder)
    return folder


def _looped(root: Path, fish_id: str, seconds: float, work: Path) -> Path:
    """A release root holding ``fish_id``'s pair repeated to ``seconds``, re-encoded with one keyframe."""
    from v2sf_data.contracts import parse_fish_id
    from v2sf_data.release import RAW_VIDEO_DIR, release_video_name
    from v2sf_data.video import SINGLE_KEYFRAME, FrameReader, seekable_writer, video_info

    species, number = parse_fish_id(fish_id)
    looped = work / f"looped-{seconds:g}s"
    for view in ("top", "front"):
        source = root / RAW_VIDEO_DIR / species / release_video_name(view, number)
        target = looped / RAW_VIDEO_DIR / species / release_video_name(view, number)
        if target.is_file():
            continue
        info = video_info(source)
        wanted = int(round(seconds * info.fps))
        with seekable_writer(source, target, 1.0, SINGLE_KEYFRAME) as writer:
            while writer.frames_written < wanted:
                for _ in FrameReader(source, luma=True, on_decoded=writer.write_frame):
                    if writer.frames_written >= wanted:
                        break
    return looped


def _random_access(path: Path, n_reads: int, seed: int = 0) -> dict:
    from loaders import open_video

    rng = np.random.default_rng(seed)
    with open_video(path) as video:
        indices = rng.integers(0, len(video), n_reads)
        times, cpu_times = [], []
        for index in indices:
            start, cpu_start = time.perf_counter(), time.process_time()
            video.frame(int(index))
            times.append(time.perf_counter() - start)
            cpu_times.append(time.process_time() - cpu_start)
        return {"n_reads": n_reads, "median_ms": 1e3 * float(np.median(times)),
                "p95_ms": 1e3 * float(np.percentile(times, 95)), "cpu_median_ms": 1e3 * float(np.median(cpu_times)),
                "cpu_p95_ms": 1e3 * float(np.percentile(cpu_times, 95)), "frames": len(video)}


def _accuracy(recording: Path, extracted: Path) -> dict:
    """The accuracy measures of ``recording`` (with its truth), from the extraction saved in ``extracted``."""
    sys.path.insert(0, str(Path(__file__).parent))
    from extraction_accuracy import evaluate

    from v2sf_data.behavior.extract import Extraction
    from v2sf_data.behavior.table import BEHAVIOR_FILE, SUMMARY_FILE, Behavior, Summary

    return evaluate(recording, Extraction(Behavior.load(extracted / BEHAVIOR_FILE), Summary.load(extracted / SUMMARY_FILE)))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("root", type=Path)
    parser.add_argument("--fish", default="catfish_001")
    parser.add_argument("--loop-to", type=float, default=None, metavar="T")
    parser.add_argument("--work", type=Path, default=Path("data/bench/release-work"))
    parser.add_argument("--reads", type=int, default=200)
    parser.add_argument("--repeats", type=int, default=1, help="interleaved rounds of the measurements (fastest of each "
                        "kind shown; ratios: median of the rounds' own)")
    parser.add_argument("--cores", type=int, nargs="+", default=[2, 16])
    parser.add_argument("--skip-accuracy", action="store_true")
    parser.add_argument("--only-looped", action="store_true", help="measure the looped pair alone (no projection)")
    parser.add_argument("--compare-with", type=Path, metavar="SRC", help="a source tree (with src/) whose tracking and "
                        "extraction run in the same rounds, for the speed-up of this code over it")
    parser.add_argument("--skip-copies", action="store_true", help="no extraction with seekable copies (nor random "
                        "access on them, nor the projection)")
    parser.add_argument("--skip-tracking", action="store_true", help="no tracking-alone measurement")
    parser.add_argument("--lag-s", type=float, nargs="+", default=[], metavar="S", help="also the extraction with these "
                        "streaming lags (s; a change of the results: StreamingPreset.lag_s), in the same rounds")
    parser.add_argument("--json", type=Path)
    args = parser.parse_args(argv)
    args.work.mkdir(parents=True, exist_ok=True)

    report: dict = {"fish": args.fish}
    lengths = [] if args.only_looped else [("original", args.root)]
    if args.loop_to:
        lengths.append((f"looped to {args.loop_to:g} s", _looped(args.root, args.fish, args.loop_to, args.work)))
    for label, root in lengths:
        recording = _stage(root, args.fish, args.work / label.replace(" ", "-"))
        out = args.work / label.replace(" ", "-") / "copies"
        out.mkdir(parents=True, exist_ok=True)
        kinds = KINDS if label == "original" and not args.skip_copies else LONG_KINDS
        kinds = tuple(kind for kind in kinds if kind != "track" or not args.skip_tracking)
        kinds += tuple(f"{LAG_KIND}{lag:g}" for lag in args.lag_s)
        compared = tuple(kind for kind in ("track", "extract") if kind in kinds) if args.compare_with else ()
        rounds = [{**{kind: _run_child(kind, recording, out, round_=f"[{label}, round {r + 1}/{args.repeats}] ")
                      for kind in kinds},
                   **{f"{kind} (compared)": _run_child(kind, recording, out / "compared", args.compare_with,
                                                       f"[{label}, round {r + 1}/{args.repeats}] ")
                      for kind in compared}} for r in range(args.repeats)]
        kinds = (*kinds, *(f"{kind} (compared)" for kind in compared))
        rows = {kind: min((r[kind] for r in rounds), key=lambda row: row["seconds"]) for kind in kinds}
        from v2sf_data.video import video_info

        info = video_info(recording / "top.mp4")
        rows["video"] = {"seconds": info.n_frames / info.fps, "width": info.width, "height": info.height,
                         "n_keyframes": info.n_keyframes, "codec": info.codec}
        for kind in kinds[1:]:  # the median of the per-round ratios (each round's children run back to back)
            for clock in ("seconds", "cpu_seconds"):
                rows[kind][f"ratio_to_decode{'_cpu' if clock == 'cpu_seconds' else ''}"] = float(
                    np.median([r["decode"][clock] / r[kind][clock] for r in rounds]))
        report[label] = rows
        print(f"{label}: {info.width}x{info.height}, {rows['video']['seconds']:.0f} s, {info.n_keyframes} keyframe(s), {info.codec}")
        for kind in compared:  # median over the rounds of (compared time / this code's time)
            for clock in ("seconds", "cpu_seconds"):
                rows[kind][f"speedup_over_compared{'_cpu' if clock == 'cpu_seconds' else ''}"] = float(np.median(
                    [r[f"{kind} (compared)"][clock] / r[kind][clock] for r in rounds]))
        for kind in kinds:
            row = rows[kind]
            ratio = (f", {row['ratio_to_decode']:.2f}x decode-only (CPU time: {row['ratio_to_decode_cpu']:.2f}x)"
                     if "ratio_to_decode" in row else "")
            ratio += (f", {row['speedup_over_compared']:.2f}x as fast as {args.compare_with} (CPU time: "
                      f"{row['speedup_over_compared_cpu']:.2f}x)" if "speedup_over_compared" in row else "")
            print(f"  {kind:20s} {row['frames'] / row['seconds']:7.1f} frames/s ({row['seconds']:.1f} s, CPU "
                  f"{row['cpu_seconds']:.1f} s){ratio}, peak RSS {row['peak_rss_mb']:.0f} MB")
        if label == "original" and not args.skip_copies:
            report["open_video"] = {"reencoded": _random_access(out / "top.mp4", args.reads),
                                    "raw": _random_access(recording / "top.mp4", 5)}
            for name, row in report["open_video"].items():
                print(f"  open_video random frame ({name}): median {row['median_ms']:.1f} ms, p95 {row['p95_ms']:.1f} ms; CPU "
                      f"median {row['cpu_median_ms']:.1f} ms, p95 {row['cpu_p95_ms']:.1f} ms ({row['n_reads']} reads of "
                      f"{row['frames']} frames)")
        if label == "original" and not args.skip_accuracy:
            from v2sf_data.contracts import parse_fish_id
            from v2sf_data.synth.release import TRUTH_DIR

            species, _ = parse_fish_id(args.fish)
            with_truth = _with_truth(recording, root / TRUTH_DIR / species / args.fish, args.work)
            for kind in ("extract", *(kind for kind in kinds if kind.startswith(LAG_KIND))):
                accuracy = _accuracy(with_truth, out / _extraction_folder(kind))
                report["accuracy" if kind == "extract" else f"accuracy ({kind})"] = accuracy
                print(f"  accuracy{'' if kind == 'extract' else f' ({kind})'}: "
                      + json.dumps({k: v for k, v in accuracy.items() if not isinstance(v, dict)}))
    if args.only_looped or args.skip_copies:
        if args.json:
            args.json.write_text(json.dumps(report, indent=2))
        return 0
    original = report["original"]
    per_fish_s = original["extract+copies"]["cpu_seconds"] * (150.0 / original["video"]["seconds"])  # a core's work
    report["projection"] = {"per_fish_s_at_150s": per_fish_s, "per_core_h": per_fish_s * RELEASE_FISH / 3600,
                            **{f"on_{n}_cores_h": per_fish_s * RELEASE_FISH / 3600 / n for n in args.cores}}
    print(f"projected: {per_fish_s:.0f} CPU s per 150 s fish (extraction + seekable copies, one core) x {RELEASE_FISH} = "
          f"{report['projection']['per_core_h']:.1f} core-hours; "
          + ", ".join(f"{report['projection'][f'on_{n}_cores_h']:.1f} h on {n} cores" for n in args.cores))
    if args.json:
        args.json.write_text(json.dumps(report, indent=2))
    return 0


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "--child":
        print(json.dumps(child(sys.argv[2], Path(sys.argv[3]), Path(sys.argv[4]))))
        raise SystemExit(0)
    raise SystemExit(main())
