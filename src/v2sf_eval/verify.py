"""Verifying a result file by re-running a sample of its episodes from its policy file.

Evaluation is deterministic (the same policy file, dataset, simulator, code and seed give the
same episode records), so a result can be checked: :func:`verify_result` finds the policy file
whose sha256 the result names, re-runs every episode of a few of its fish (chosen at random, so
a forger cannot know which) exactly as the runner did (one batch per fish), and compares the
records with the stored ones. ``v2sf-leaderboard build --verify POLICY_DIR`` uses it.
"""

from __future__ import annotations

import hashlib
import math
import random
from collections.abc import Mapping
from dataclasses import dataclass
from importlib.metadata import version
from pathlib import Path
from typing import Any

import mujoco

from v2sf_eval.policy import LIMITS, PROGRAM_FORMATS, PolicyError, load
from v2sf_eval.results.store import to_json_value

RELATIVE_TOLERANCE = 1e-9
"""Between a stored metric and its re-run (the evaluation repeats bit for bit on one machine)."""


@dataclass(frozen=True)
class Verification:
    """The outcome for one result."""

    verified: bool
    """True: the re-run records equal the stored ones."""
    detail: str
    """What was re-run, or why nothing could be (no policy file, other code version, ...)."""
    differs: bool = False
    """True: the re-run gave other records."""


def policy_files(folder: str | Path) -> dict[str, Path]:
    """sha256 -> path of every file in ``folder`` (not its subfolders) small enough to be a policy file."""
    folder = Path(folder)
    if not folder.is_dir():
        raise ValueError(f"{folder}: no such folder of policy files; pass the folder holding the submitted files")
    found = {}
    for path in sorted(folder.iterdir()):
        if path.is_file() and not path.is_symlink() and 0 < path.stat().st_size <= LIMITS.max_file_bytes:
            found.setdefault(hashlib.sha256(path.read_bytes()).hexdigest(), path)
    return found


def verify_results(results: Mapping[str, Mapping[str, Any]], policy_dir: str | Path, source: str | Path | None = None,
                   fish_per_task: int = 1, seed: int | None = None) -> dict[str, Verification]:
    """:func:`verify_result` of each valid result (name -> result, current layout) with the policy files in
    ``policy_dir`` on the dataset ``source`` (default: the embedded set); ``seed`` fixes which fish are re-run
    (default: drawn afresh, so nobody can know them in advance)."""
    from loaders import dataset_root
    from v2sf_eval.runner import dataset_identity

    policies = policy_files(policy_dir)
    root = dataset_root(source)
    _, dataset_sha = dataset_identity(root)
    rng = random.Random(seed)
    return {name: verify_result(results[name], policies, root, dataset_sha, fish_per_task, rng) for name in sorted(results)}


def verify_result(result: Mapping[str, Any], policies: Mapping[str, Path], source: str | Path,
                  dataset_sha256: str, fish_per_task: int = 1, rng: random.Random | None = None) -> Verification:
    """Re-run every episode of ``fish_per_task`` fish of each task of a valid ``result`` (current layout) on the
    dataset ``source`` (whose tables hash to ``dataset_sha256``) with the policy file of its sha256 in ``policies``."""
    from v2sf_eval.runner import run_fish
    from v2sf_sim.hydrodynamics import HYDRODYNAMICS

    sha = result["policy"]["sha256"]
    if sha not in policies:
        return Verification(False, f"no policy file of sha256 {sha[:16]}... among the policy files given")
    hydrodynamics = result["simulator"]["hydrodynamics"]
    here = {"code": version("video2swimfish"), "MuJoCo": mujoco.__version__,
            "hydrodynamics": getattr(HYDRODYNAMICS.get(hydrodynamics["name"]), "version", None), "dataset": dataset_sha256}
    there = {"code": result["code"]["version"], "MuJoCo": result["simulator"]["version"],
             "hydrodynamics": hydrodynamics["version"], "dataset": result["dataset"]["sha256"]}
    other = [f"{what} {there[what][:16]} (here {str(here[what])[:16]})" for what in here if here[what] != there[what]]
    if other:
        return Verification(False, "evaluated with other " + ", ".join(other) + ": cannot be re-run the same")
    path = policies[sha]
    try:
        policy = load(path)
    except PolicyError as exc:
        return Verification(False, f"its policy file is refused: {exc}")
    if policy.format in PROGRAM_FORMATS:
        return Verification(False, "a program policy: not re-run by the leaderboard")
    rng = rng or random.Random()
    by_fish: dict[tuple[str, str], list[Mapping[str, Any]]] = {}
    for record in result["episodes"]:
        by_fish.setdefault((record["task"], record["fish_id"]), []).append(record)
    chosen = []
    for task in sorted({task for task, _ in by_fish}):
        fish = sorted(fish_id for key, fish_id in by_fish if key == task)
        chosen += [(task, fish_id) for fish_id in rng.sample(fish, min(fish_per_task, len(fish)))]
    episodes = 0
    for task, fish_id in chosen:
        stored = sorted(by_fish[(task, fish_id)], key=lambda record: record["episode"])
        again = run_fish(str(path), sha, False, task, fish_id, [record["episode"] for record in stored], str(source),
                         hydrodynamics["name"], result["evaluation"]["seed"], None)
        for old, new in zip(stored, to_json_value(again)):
            difference = record_difference(old, new)
            if difference:
                return Verification(False, f"{task} {fish_id} episode {old['episode']}: {difference}", differs=True)
        episodes += len(stored)
    names = ", ".join(f"{fish_id} ({task})" for task, fish_id in chosen)
    return Verification(True, f"{episodes} episode(s) of {len(chosen)} fish re-run from the policy file matched: {names}")


def record_difference(stored: Mapping[str, Any], rerun: Mapping[str, Any]) -> str | None:
    """How a re-run episode record differs from the stored one (None when they agree)."""
    for key in ("status", "reason"):
        if stored[key] != rerun[key]:
            return f"{key} stored {stored[key]!r:.80}, re-run {rerun[key]!r:.80}"
    if set(stored["metrics"]) != set(rerun["metrics"]):
        return f"metrics stored {sorted(stored['metrics'])}, re-run {sorted(rerun['metrics'])}"
    for metric, value in stored["metrics"].items():
        again = rerun["metrics"][metric]
        if (value is None) != (again is None) or (
                value is not None and not math.isclose(value, again, rel_tol=RELATIVE_TOLERANCE, abs_tol=1e-12)):
            return f"{metric} stored {value!r}, re-run {again!r}"
    return None
