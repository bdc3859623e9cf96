"""From a folder of result files to the submissions the leaderboard shows.

:func:`collect` is pure (parsed files in, decisions out): a file is **rejected** with its
reasons when it does not follow the result schema, when its stored aggregates differ
from those recomputed from its episodes, when its dataset hash differs from the
majority's, or when it was evaluated under other physics (hydrodynamics name and version)
than the board ranks: results of different simulators are never ranked together. Of
several accepted results of one policy hash one is shown, the others are listed as
**superseded**: the one that covers the whole benchmark (:mod:`leaderboard.coverage`) of
the most tasks, then the latest (by ``timing.finished_utc``), so a partial run never
supersedes a complete one.
:func:`read_folder` is the I/O edge.
"""

from __future__ import annotations

import json
import math
from collections import Counter
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import Any

from leaderboard.coverage import Coverage, benchmark_sizes, complete_tasks, coverage_of
from v2sf_eval.results import aggregate_episodes, list_results, migrate_result, result_file_name, validate_result
from v2sf_eval.results.store import read_result_json

SUBMISSION_ID_CHARS = 12
"""Hex digits of the policy hash that name a submission (its page, its rows)."""
AGGREGATE_RTOL = 1e-9
"""Relative tolerance between stored and recomputed aggregates."""
VERIFIED = "verified"


@dataclass(frozen=True)
class Unreadable:
    """A file refused before its content is judged (not JSON, too large, misnamed), with why."""

    reason: str


@dataclass(frozen=True)
class Verdict:
    """What re-running a sample of a result's episodes from its policy file gave (:mod:`v2sf_eval.verify`)."""

    verified: bool
    """True: the re-run records equal the stored ones."""
    detail: str
    """What was re-run, or why nothing could be (no policy file of that sha256, another code version, ...)."""
    differs: bool = False
    """True: the re-run gave other records (the result is rejected)."""


@dataclass(frozen=True)
class Submission:
    """One accepted result: its id (policy hash prefix), file name, content and its coverage of each task."""

    id: str
    file: str
    result: Mapping[str, Any]
    coverage: Mapping[str, Coverage] = field(default_factory=dict)
    verification: str = "not verified"
    """``verified: ...`` when a re-run of its episodes matched, else ``not verified`` and why."""

    @property
    def verified(self) -> bool:
        return self.verification.startswith(VERIFIED)

    @property
    def name(self) -> str:
        return self.result["policy"]["name"]

    @property
    def method(self) -> str:
        return self.result["policy"]["method"]

    @property
    def aggregates(self) -> Mapping[str, Any]:
        return self.result["aggregates"]


@dataclass(frozen=True)
class Rejected:
    """A file left out, with every reason."""

    file: str
    reasons: tuple[str, ...]


@dataclass(frozen=True)
class Superseded:
    """An accepted result hidden by another result of the same policy hash (more complete, or as complete and later)."""

    file: str
    by: str


@dataclass(frozen=True)
class Collection:
    """What a results folder yields: shown submissions (sorted by id), rejected and superseded files."""

    submissions: tuple[Submission, ...]
    rejected: tuple[Rejected, ...]
    superseded: tuple[Superseded, ...]
    dataset_sha256: str | None
    physics: str | None = None
    """The hydrodynamics (``name version``) every shown result was evaluated under."""
    benchmark: Mapping[str, tuple[int, int]] = field(default_factory=dict)
    """``task -> (fish, episodes)`` of the whole benchmark (:func:`leaderboard.coverage.benchmark_sizes`)."""


def physics_of(result: Mapping[str, Any]) -> str:
    """``name version`` of the hydrodynamics a result was evaluated under, e.g. ``panel 1.0``."""
    hydrodynamics = result["simulator"]["hydrodynamics"]
    return f"{hydrodynamics['name']} {hydrodynamics['version']}"


def read_folder(results_dir: str | Path) -> dict[str, Any]:
    """Every ``*.json`` in ``results_dir`` parsed, keyed by file name (:class:`Unreadable` if it is not a file, too
    large, not JSON, or not named by its content as ``v2sf-eval submit`` names results)."""
    parsed: dict[str, Any] = {}
    for path in list_results(results_dir):
        try:
            content = read_result_json(path)
        except ValueError as exc:
            parsed[path.name] = Unreadable(str(exc).removeprefix(f"{path}: "))
            continue
        parsed[path.name] = content
        try:
            expected = result_file_name(content)
        except Exception:  # noqa: BLE001 - not shaped like a result: collect says why
            continue
        if expected != path.name:
            parsed[path.name] = Unreadable(f"its content gives the name {expected}: the file was changed after "
                                           "'v2sf-eval submit' wrote it, or renamed")
    return parsed


def aggregate_mismatches(result: Mapping[str, Any]) -> list[str]:
    """Where the stored ``aggregates`` differ from :func:`aggregate_episodes` of the episodes."""
    settings = result["evaluation"]
    recomputed = aggregate_episodes(
        result["episodes"], confidence=settings["confidence"], n_resamples=settings["n_resamples"], seed=settings["bootstrap_seed"]
    )
    return list(_differences(result["aggregates"], recomputed, "aggregates"))[:5]


def _differences(stored: Any, expected: Any, path: str) -> Iterator[str]:
    if isinstance(expected, dict) and isinstance(stored, dict):
        for key in sorted(stored.keys() | expected.keys()):
            if key not in stored or key not in expected:
                where = "the file" if key not in stored else "the recomputation"
                yield f"{path}.{key}: missing from {where}"
            else:
                yield from _differences(stored[key], expected[key], f"{path}.{key}")
    elif isinstance(expected, float) and isinstance(stored, (int, float)) and not isinstance(stored, bool):
        if not math.isclose(stored, expected, rel_tol=AGGREGATE_RTOL, abs_tol=1e-12):
            yield f"{path}: stored {stored!r} differs from {expected!r} recomputed from the episodes"
    elif stored != expected:
        yield f"{path}: stored {stored!r} differs from {expected!r} recomputed from the episodes"


def collect(files: Mapping[str, Any], physics: str | None = None, verdicts: Mapping[str, Verdict] | None = None,
            dataset: str | None = None) -> Collection:
    """Decide which of ``files`` (file name -> parsed JSON or :class:`Unreadable`) are shown. ``physics``
    (``name version``): the hydrodynamics the board ranks (default: that of most files, ties by name).
    ``verdicts``: file name -> the re-run of its episodes (``--verify``); ``dataset``: the dataset sha256 the
    board ranks (default: the one verified against, else that of the most distinct policies)."""
    verdicts = verdicts or {}
    rejected: list[Rejected] = []
    valid: dict[str, Mapping[str, Any]] = {}
    for name in sorted(files):
        content = files[name]
        if isinstance(content, Unreadable):
            rejected.append(Rejected(name, (content.reason,)))
            continue
        try:
            content = migrate_result(content)  # an older layout is shown in the current one
            reasons = validate_result(content) or aggregate_mismatches(content)
        except ValueError as exc:  # the episodes cannot be aggregated
            reasons = [f"aggregates: cannot be recomputed from the episodes ({exc})"]
        except Exception as exc:  # noqa: BLE001 - one bad file is one rejected file, never a failed build
            reasons = [f"cannot be checked ({type(exc).__name__}: {' '.join(str(exc).split())[:200]})"]
        verdict = verdicts.get(name)
        if not reasons and verdict is not None and verdict.differs:
            reasons = [f"a re-run of its episodes from the policy file differs: {verdict.detail}"]
        if reasons:
            rejected.append(Rejected(name, tuple(reasons)))
        else:
            valid[name] = content
    majority, why = _board_dataset(valid, verdicts, dataset)
    for name, result in list(valid.items()):
        sha = result["dataset"]["sha256"]
        if sha != majority:
            rejected.append(Rejected(name, (f"dataset.sha256 {sha[:12]}... is not the board's: {why}; re-run the "
                                            "evaluation on that dataset",)))
            del valid[name]
    under = Counter(physics_of(result) for result in valid.values())
    if physics is None:
        physics = min(under, key=lambda label: (-under[label], label)) if under else None
    for name, result in list(valid.items()):
        if physics_of(result) != physics:
            rejected.append(Rejected(name, (
                f"evaluated under hydrodynamics {physics_of(result)}; this board ranks {physics}: results of "
                f"different physics are never ranked together (build its own board with --physics "
                f"'{physics_of(result)}')",
            )))
            del valid[name]
    for name, reason in _conflicts(valid, verdicts).items():
        rejected.append(Rejected(name, (reason,)))
        del valid[name]
    sizes = benchmark_sizes(valid.values())
    latest: dict[str, str] = {}
    for name, result in valid.items():
        sha = result["policy"]["sha256"]
        if sha not in latest or _order(name, result, sizes) > _order(latest[sha], valid[latest[sha]], sizes):
            latest[sha] = name
    superseded = tuple(
        Superseded(name, latest[result["policy"]["sha256"]])
        for name, result in valid.items() if latest[result["policy"]["sha256"]] != name
    )
    submissions = tuple(sorted(
        (Submission(sha[:SUBMISSION_ID_CHARS], name, valid[name],
                    {task: coverage_of(valid[name], task, sizes) for task in valid[name]["aggregates"]},
                    _verification(verdicts.get(name)))
         for sha, name in latest.items()), key=lambda s: s.id
    ))
    return Collection(submissions, tuple(sorted(rejected, key=lambda r: r.file)), superseded, majority, physics, sizes)


def _verification(verdict: Verdict | None) -> str:
    if verdict is None:
        return "not verified (build with --verify POLICY_DIR to re-run its episodes)"
    return f"{VERIFIED}: {verdict.detail}" if verdict.verified else f"not verified: {verdict.detail}"


def _board_dataset(valid: Mapping[str, Mapping[str, Any]], verdicts: Mapping[str, Verdict],
                   chosen: str | None) -> tuple[str | None, str]:
    """The dataset sha256 the board ranks and why: ``chosen``, else that of the verified results, else the one
    the most distinct policy hashes were evaluated on; a tie is no majority (None)."""
    if chosen is not None:
        return chosen, f"the board ranks {chosen[:12]}... (--dataset)"
    verified = {valid[name]["dataset"]["sha256"] for name, verdict in verdicts.items() if name in valid and verdict.verified}
    if len(verified) == 1:
        sha = next(iter(verified))
        return sha, f"the board ranks {sha[:12]}..., the dataset the results were verified on"
    policies: dict[str, set[str]] = {}
    for result in valid.values():
        policies.setdefault(result["dataset"]["sha256"], set()).add(result["policy"]["sha256"])
    counts = Counter({sha: len(owners) for sha, owners in policies.items()})
    ranked = counts.most_common()
    if not ranked:
        return None, "no valid results"
    if len(ranked) > 1 and ranked[0][1] == ranked[1][1]:
        tied = ", ".join(f"{sha[:12]}... ({count})" for sha, count in ranked if count == ranked[0][1])
        return None, (f"no dataset has a majority of policies (a tie: {tied}); choose one with --dataset SHA256 "
                      "or --verify")
    sha, count = ranked[0]
    return sha, f"the board ranks {sha[:12]}..., the dataset of most policies ({count} of {len(set().union(*policies.values()))})"


def _run_settings(result: Mapping[str, Any]) -> str:
    """What fixes a result's episode records besides the policy: data, simulator, code and seed."""
    return json.dumps([result["dataset"]["sha256"], result["simulator"], result["code"], result["evaluation"]["seed"]],
                      sort_keys=True)


def _conflicts(valid: Mapping[str, Mapping[str, Any]], verdicts: Mapping[str, Verdict]) -> dict[str, str]:
    """Results of one policy hash and the same settings whose records of the same episode differ: evaluation is
    deterministic, so one was altered. File name -> reason; a verified result never conflicts with unverified ones."""
    groups: dict[tuple[str, str], list[str]] = {}
    for name, result in valid.items():
        groups.setdefault((result["policy"]["sha256"], _run_settings(result)), []).append(name)
    reasons: dict[str, str] = {}
    for names in groups.values():
        records = {name: {(e["task"], e["fish_id"], e["episode"]): e for e in valid[name]["episodes"]} for name in names}
        for index, first in enumerate(names):
            for second in names[index + 1:]:
                shared = records[first].keys() & records[second].keys()
                if all(records[first][key] == records[second][key] for key in shared):
                    continue
                trusted = [name for name in (first, second) if verdicts.get(name) and verdicts[name].verified]
                for name in (first, second):
                    other = second if name == first else first
                    if name in trusted:
                        continue
                    reasons[name] = (f"the same policy and settings as {other} with other episode records; evaluation "
                                     "is deterministic, so one of them was altered" +
                                     (f" ({other} was verified)" if other in trusted else
                                      ": build with --verify POLICY_DIR to tell which"))
    return reasons


def _order(name: str, result: Mapping[str, Any], sizes: Mapping[str, tuple[int, int]]) -> tuple[int, datetime, str]:
    return complete_tasks(result, sizes), datetime.fromisoformat(result["timing"]["finished_utc"]), name
